//! The configuration of a run: every key, its default (the paper's values where
//! the paper gives one, SPEC §6 otherwise), and the checks that keep a run sane.
//!
//! Precedence: command line > configuration file > map file (`light_flip_p`) > default.

use std::fmt;
use std::path::Path;

use glance_world::Attention;
use serde::{Deserialize, Serialize};

/// Which critic pays the agent (SPEC §5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CriticKind {
    /// The paper's designer rules (Table 2 by default).
    Rules,
    /// Consequences only: moving, stopping, red lights, attention cost.
    Traffic,
}

impl CriticKind {
    /// The name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            CriticKind::Rules => "rules",
            CriticKind::Traffic => "traffic",
        }
    }
}

/// The action-selection policy used while learning.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PolicyKind {
    EpsilonGreedy,
    Softmax,
}

/// The learning method (SPEC §9: other learners beside the paper's Q-learning).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LearnerKind {
    QLearning,
    Sarsa,
    ExpectedSarsa,
    DoubleQ,
    /// Watkins's Q(λ), with `lambda`.
    QLambda,
    /// Dyna-Q: Q-learning plus `planning_steps` updates drawn from a learned model per step.
    DynaQ,
    /// Prioritized sweeping: Q-learning plus up to `planning_steps` expected
    /// updates of the pairs whose model-backed error exceeds `sweep_threshold`.
    PrioritizedSweeping,
    /// Every-visit on-policy Monte-Carlo control: each step's pair moves toward
    /// the discounted return that followed it, at the end of the episode.
    MonteCarlo,
    /// Asymmetric learning: a critic over the world's full state, which the
    /// agent does not perceive, gives every step's target; the agent's own
    /// table, which it acts on, averages those targets (a privileged critic).
    Asymmetric,
    /// `asymmetric`, and every step it also learns from the looks it did not
    /// take: what each other look with the same motor would have shown and
    /// cost in the same step (the simulator knows it; the agent never acts on
    /// it), and its critic learns that motor from the percepts the agent
    /// could have had at this step, had it looked elsewhere one step before.
    AsymmetricLooks,
}

impl LearnerKind {
    /// The model-free learners of the learners experiment, in the order reports list them.
    pub const ALL: [LearnerKind; 5] = [
        LearnerKind::QLearning,
        LearnerKind::Sarsa,
        LearnerKind::ExpectedSarsa,
        LearnerKind::DoubleQ,
        LearnerKind::QLambda,
    ];

    /// The model-based learners (they learn a model of the agent's own states and plan with it).
    pub const MODEL_BASED: [LearnerKind; 2] =
        [LearnerKind::DynaQ, LearnerKind::PrioritizedSweeping];

    /// The learners that learn from whole episodes (not in the learners experiment's arms).
    pub const EPISODIC: [LearnerKind; 1] = [LearnerKind::MonteCarlo];

    /// The learners whose critic sees the world's hidden state while training
    /// (not in the learners experiment's arms: they are told more than the agent sees).
    pub const PRIVILEGED: [LearnerKind; 2] =
        [LearnerKind::Asymmetric, LearnerKind::AsymmetricLooks];

    /// The name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            LearnerKind::QLearning => "q-learning",
            LearnerKind::Sarsa => "sarsa",
            LearnerKind::ExpectedSarsa => "expected-sarsa",
            LearnerKind::DoubleQ => "double-q",
            LearnerKind::QLambda => "q-lambda",
            LearnerKind::DynaQ => "dyna-q",
            LearnerKind::PrioritizedSweeping => "prioritized-sweeping",
            LearnerKind::MonteCarlo => "monte-carlo",
            LearnerKind::Asymmetric => "asymmetric",
            LearnerKind::AsymmetricLooks => "asymmetric-looks",
        }
    }
}

/// How an exploration parameter changes over a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ScheduleKind {
    /// `*_start` in every episode.
    Constant,
    /// From `*_start` to `*_end` over the first `*_decay` fraction of the episodes.
    Linear,
}

/// Who chooses the attention (SPEC §9's baselines).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AttentionChoice {
    /// The agent learns it (the paper's).
    Learned,
    /// Drawn uniformly each step among the seven attentions.
    Random,
    /// Always the same attention (`N`: never look).
    Fixed(Attention),
    /// No bottleneck: every sign in view is seen, at no cost, and nothing is chosen.
    Oracle,
}

impl AttentionChoice {
    /// The name in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            AttentionChoice::Learned => "learned",
            AttentionChoice::Random => "random",
            AttentionChoice::Fixed(a) => a.name(),
            AttentionChoice::Oracle => "oracle",
        }
    }

    /// Parse [`AttentionChoice::name`].
    pub fn parse(name: &str) -> Option<AttentionChoice> {
        match name {
            "learned" => Some(AttentionChoice::Learned),
            "random" => Some(AttentionChoice::Random),
            "oracle" => Some(AttentionChoice::Oracle),
            other => Attention::parse(other).map(AttentionChoice::Fixed),
        }
    }

    /// A baseline that chooses the attention for a Q-learning agent (random or fixed).
    pub fn is_forced(self) -> bool {
        matches!(self, AttentionChoice::Random | AttentionChoice::Fixed(_))
    }
}

impl fmt::Display for AttentionChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl Serialize for AttentionChoice {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for AttentionChoice {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        AttentionChoice::parse(&name).ok_or_else(|| {
            serde::de::Error::custom(format!(
                "attention = {name:?} is not one of learned, random, oracle, FL, FF, FR, L, F, R, N"
            ))
        })
    }
}

/// What the agent perceives: the paper's symbols, or rendered pixels (SPEC §8).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PerceptionKind {
    /// The six cells and the attended sign, as digits (the paper's).
    Symbolic,
    /// Pixels through saliency biased by the learned top-down attention, GIST and recognition.
    Visual,
    /// Pixels, with the AOI at the winner of the unbiased saliency map (the baseline).
    VisualBottomUp,
}

impl PerceptionKind {
    /// The name in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            PerceptionKind::Symbolic => "symbolic",
            PerceptionKind::Visual => "visual",
            PerceptionKind::VisualBottomUp => "visual-bottom-up",
        }
    }

    /// Pixels rather than symbols.
    pub fn is_visual(self) -> bool {
        self != PerceptionKind::Symbolic
    }
}

/// How the step size α changes over a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AlphaSchedule {
    /// `alpha` in every update (the paper's).
    Constant,
    /// Per (state, action): the n-th update of a pair has α = 1 / n^`omega`.
    PerPair,
    /// Per episode, linearly from `alpha` to `alpha_end`.
    Linear,
    /// Per episode, geometrically from `alpha` to `alpha_end`.
    Exponential,
}

/// Every key of a run. A configuration file is TOML with any subset of these
/// keys; unknown keys are refused.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// A built-in map name (`a`–`d`) or a map file path.
    pub map: String,
    /// `rules` or `traffic`.
    pub critic: CriticKind,
    /// Rules file for the rule critic; empty for the built-in Table 2.
    pub rules: String,
    /// Learning episodes.
    pub episodes: usize,
    /// Steps per episode (a time limit, not a terminal state).
    pub episode_steps: usize,
    /// Seed of every random stream of the run.
    pub seed: u64,
    /// Probability that each light phase flips after each motor action; unset:
    /// the map's value, else 0.1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub light_flip_p: Option<f64>,
    /// Other cars on the map (road users, docs/road-users.md); unset: the
    /// map's `cars`, else 0. At most the map's free lanes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cars: Option<u32>,
    /// Probability that a car meeting a red light runs it; unset: the map's
    /// `car_red_run_p`, else 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub car_red_run_p: Option<f64>,
    /// Probability per step that a pedestrian steps onto a free crossing cell
    /// (`=`); unset: the map's `pedestrian_p`, else 0. Above 0 only on a map
    /// with crossing cells.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pedestrian_p: Option<f64>,
    /// `q-learning` (the paper's), `sarsa`, `expected-sarsa`, `double-q`, `q-lambda`,
    /// `dyna-q`, `prioritized-sweeping`, `monte-carlo` (every-visit, learns at
    /// each episode's end), `asymmetric` (a critic over the world's hidden
    /// state gives the targets; the agent acts on its own table) or
    /// `asymmetric-looks` (`asymmetric`, also learning from the looks it did
    /// not take; symbolic perception only).
    pub learner: LearnerKind,
    /// Trace decay λ of `q-lambda`, in [0, 1].
    pub lambda: f64,
    /// Who chooses the attention: `learned` (the agent, the paper's), or a
    /// baseline: `random` (drawn uniformly each step), one location always
    /// (`FL`, `FF`, `FR`, `L`, `F`, `R`, or `N` for none), or `oracle` (every
    /// sign in view seen at no cost; traffic critic). Random and fixed
    /// baselines need Q-learning and ε-greedy.
    pub attention: AttentionChoice,
    /// The bottleneck: at most this many cells attended per step (0–6; the
    /// paper's 1). Other values than 1 need the traffic critic, learned
    /// attention and symbolic perception.
    pub attention_cells: usize,
    /// `symbolic` (the paper's), `visual` (pixels, learned top-down attention)
    /// or `visual-bottom-up` (pixels, the AOI where the unbiased saliency peaks).
    pub perception: PerceptionKind,
    /// Visual perception: rendered scenes the recogniser and the layout reader are trained on.
    pub train_images: usize,
    /// Visual perception: probability that a plain building carries a distractor (billboard or car).
    pub distractor_p: f64,
    /// Visual perception: the seed of the classifiers' training scenes; unset: the run's seed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub classifier_seed: Option<u64>,
    /// Initial value of every Q(s, a); above what can be earned, it is optimistic.
    pub q_init: f64,
    /// Learning rate α, in (0, 1] (the first episode's, for a decaying schedule).
    pub alpha: f64,
    /// `constant` (the paper's), `per-pair` (1/n^ω per state and action),
    /// `linear` or `exponential` (per episode, from `alpha` to `alpha_end`).
    pub alpha_schedule: AlphaSchedule,
    /// The step size of the last episode of a `linear` or `exponential` schedule, in (0, 1].
    pub alpha_end: f64,
    /// The exponent ω of the `per-pair` schedule, in (0.5, 1].
    pub omega: f64,
    /// `dyna-q` and `prioritized-sweeping`: model updates per real step.
    pub planning_steps: u32,
    /// `prioritized-sweeping`: the smallest model-backed error that queues a pair, ≥ 0.
    pub sweep_threshold: f64,
    /// `asymmetric` and `asymmetric-looks`: the critic reads the phases of
    /// the signalised intersections within this many cells of the agent
    /// (Manhattan distance); unset: of every one (exact, but a city's many
    /// lights make more world states than a run can visit).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hidden_radius: Option<u32>,
    /// `asymmetric` and `asymmetric-looks`: take each critic target's
    /// expectation over the phases the lights it reads after the step could
    /// have come to (at most 8 in a pose), instead of the phases they came
    /// to: a light it read before flipped with the probability it has
    /// measured from the flips it read so far, one it starts reading is
    /// either phase with probability ½; symbolic perception only.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub expected_flips: bool,
    /// Keep, per state and action, the mean and variance of the TD targets,
    /// so that the read-out can say whether a greedy choice is decided or noise
    /// (model-based learners can always say). Costs about 5% of the loop's speed.
    pub decision_stats: bool,
    /// Discount factor γ, in [0, 1).
    pub gamma: f64,
    /// `epsilon-greedy` or `softmax`.
    pub policy: PolicyKind,
    /// `linear` or `constant`.
    pub epsilon_schedule: ScheduleKind,
    /// ε in the first episode, in [0, 1].
    pub epsilon_start: f64,
    /// ε at the end of the decay, in [0, 1].
    pub epsilon_end: f64,
    /// Fraction of the episodes over which ε decays, in [0, 1].
    pub epsilon_decay: f64,
    /// `constant` or `linear`.
    pub tau_schedule: ScheduleKind,
    /// Softmax temperature τ in the first episode, > 0.
    pub tau_start: f64,
    /// τ at the end of the decay, > 0.
    pub tau_end: f64,
    /// Fraction of the episodes over which τ decays, in [0, 1].
    pub tau_decay: f64,
    /// Greedy evaluation episodes after learning.
    pub eval_episodes: usize,
    /// An illegal move (replaces every other reward of the step).
    pub off_road_reward: f64,
    /// Rule critic: an action other than the rule's in a state a rule names.
    pub wrong_rule_reward: f64,
    /// Rule critic: any action in a state no rule names.
    pub default_reward: f64,
    /// Traffic critic: a legal F, TR or TL.
    pub move_reward: f64,
    /// Traffic critic: the Null motor action (waiting costs time).
    pub stop_reward: f64,
    /// Traffic critic: added when a move runs a red light.
    pub red_light_reward: f64,
    /// Traffic critic: added for a non-Null attention.
    pub attention_reward: f64,
    /// Both critics, on maps with road users: a collision with a car or a
    /// pedestrian (replaces every other reward of the step, like `off_road_reward`).
    pub collision_reward: f64,
}

impl Default for Config {
    fn default() -> Config {
        Config {
            map: "c".into(),
            critic: CriticKind::Rules,
            rules: String::new(),
            episodes: 2000,
            episode_steps: 100,
            seed: 1,
            light_flip_p: None,
            cars: None,
            car_red_run_p: None,
            pedestrian_p: None,
            learner: LearnerKind::QLearning,
            lambda: 0.9,
            attention: AttentionChoice::Learned,
            attention_cells: 1,
            perception: PerceptionKind::Symbolic,
            train_images: 1500,
            distractor_p: 0.5,
            classifier_seed: None,
            q_init: 0.0,
            alpha: 0.3,
            alpha_schedule: AlphaSchedule::Constant,
            alpha_end: 0.01,
            omega: 0.8,
            planning_steps: 10,
            sweep_threshold: 1e-4,
            hidden_radius: None,
            expected_flips: false,
            decision_stats: false,
            gamma: 0.9,
            policy: PolicyKind::EpsilonGreedy,
            epsilon_schedule: ScheduleKind::Linear,
            epsilon_start: 1.0,
            epsilon_end: 0.02,
            epsilon_decay: 0.8,
            tau_schedule: ScheduleKind::Constant,
            tau_start: 1.0,
            tau_end: 0.05,
            tau_decay: 0.8,
            eval_episodes: 100,
            off_road_reward: -2.0,
            wrong_rule_reward: -1.0,
            default_reward: 0.0,
            move_reward: 1.0,
            stop_reward: -0.5,
            red_light_reward: -10.0,
            attention_reward: -0.05,
            collision_reward: -20.0,
        }
    }
}

/// A configuration that could not be used: the message names the file, line and key.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct ConfigError(pub String);

/// The largest number of steps a run may take, so that counters cannot overflow.
pub const MAX_TOTAL_STEPS: u64 = 1 << 40;

/// The most scenes the visual classifiers may be trained on (each takes a
/// render and an analysis; the recogniser keeps six feature rows per scene).
pub const MAX_TRAIN_IMAGES: usize = 1_000_000;

pub use glance_world::line_col;

fn toml_message(e: &toml::de::Error) -> String {
    let m = e.message().trim().replace('\n', " ");
    if m.starts_with("unknown field") {
        let key = m.split('`').nth(1).unwrap_or("");
        format!("unknown key `{key}`; see `glance config` or docs/config-reference.md for the keys")
    } else {
        m.replace("field", "key")
    }
}

impl Config {
    /// Read a configuration file: keys it does not set keep their defaults.
    pub fn from_file(path: &Path) -> Result<Config, ConfigError> {
        let src = crate::io::read_text(path).map_err(|e| {
            ConfigError(format!(
                "{}: cannot read the configuration file: {e}",
                path.display()
            ))
        })?;
        Config::from_toml(&path.display().to_string(), &src)
    }

    /// Read a configuration file whose keys override `defaults` (rather than
    /// the built-in defaults): an experiment's own defaults stay under the file.
    pub fn from_file_over(path: &Path, defaults: &Config) -> Result<Config, ConfigError> {
        let file = path.display().to_string();
        let src = crate::io::read_text(path)
            .map_err(|e| ConfigError(format!("{file}: cannot read the configuration file: {e}")))?;
        Config::from_toml(&file, &src)?;
        let mut table = toml::Table::try_from(defaults).map_err(|e| ConfigError(e.to_string()))?;
        let given: toml::Table =
            toml::from_str(&src).map_err(|e| ConfigError(format!("{file}: {}", e.message())))?;
        table.extend(given);
        let config: Config = table
            .try_into()
            .map_err(|e: toml::de::Error| ConfigError(format!("{file}: {}", e.message())))?;
        config
            .validate()
            .map_err(|e| ConfigError(format!("{file}: {}", e.0)))?;
        Ok(config)
    }

    /// Parse configuration text; `file` names it in error messages.
    pub fn from_toml(file: &str, src: &str) -> Result<Config, ConfigError> {
        let config: Config = toml::from_str(src).map_err(|e| {
            let (line, col) = line_col(src, e.span().map_or(0, |s| s.start));
            ConfigError(format!("{file}:{line}:{col}: {}", toml_message(&e)))
        })?;
        config
            .validate()
            .map_err(|e| ConfigError(format!("{file}: {}", e.0)))?;
        Ok(config)
    }

    /// Set one key from `KEY=VALUE` text (a TOML value; bare words are strings).
    pub fn set(&mut self, assignment: &str) -> Result<(), ConfigError> {
        let (key, value) = assignment
            .split_once('=')
            .ok_or_else(|| ConfigError(format!("--set {assignment:?}: expected KEY=VALUE")))?;
        let key = key.trim();
        let value = value.trim();
        let parsed: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {value}")) {
            Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(value.into())),
            Err(_) => toml::Value::String(value.into()),
        };
        self.set_value(key, parsed)
            .map_err(|e| ConfigError(format!("--set {}", e.0)))
    }

    /// Set one key to a value (from a program rather than the command line);
    /// the error starts with the key. Values are checked by [`Config::validate`].
    pub fn set_value(&mut self, key: &str, value: toml::Value) -> Result<(), ConfigError> {
        let mut table = toml::Table::try_from(&*self).map_err(|e| ConfigError(e.to_string()))?;
        table.insert(key.to_string(), value);
        let updated: Config = table
            .try_into()
            .map_err(|e: toml::de::Error| ConfigError(format!("{key}: {}", toml_message(&e))))?;
        *self = updated;
        Ok(())
    }

    /// Check every value; the error names the key and its allowed range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |key: &str, v: f64, range: &str| {
            Err(ConfigError(format!("{key} = {v} is outside {range}")))
        };
        if !(self.alpha > 0.0 && self.alpha <= 1.0) {
            return bad("alpha", self.alpha, "(0, 1]");
        }
        if !(self.gamma >= 0.0 && self.gamma < 1.0) {
            return bad("gamma", self.gamma, "[0, 1)");
        }
        for (key, v) in [
            ("epsilon_start", self.epsilon_start),
            ("epsilon_end", self.epsilon_end),
            ("epsilon_decay", self.epsilon_decay),
            ("tau_decay", self.tau_decay),
            ("lambda", self.lambda),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(key, v, "[0, 1]");
            }
        }
        for (key, v) in [("tau_start", self.tau_start), ("tau_end", self.tau_end)] {
            if !(v > 0.0 && v.is_finite()) {
                return bad(key, v, "(0, ∞): a temperature must be positive");
            }
        }
        for (key, p) in [
            ("light_flip_p", self.light_flip_p),
            ("car_red_run_p", self.car_red_run_p),
            ("pedestrian_p", self.pedestrian_p),
        ] {
            if let Some(p) = p
                && !(0.0..=1.0).contains(&p)
            {
                return bad(key, p, "[0, 1]");
            }
        }
        for (key, v) in [
            ("off_road_reward", self.off_road_reward),
            ("wrong_rule_reward", self.wrong_rule_reward),
            ("default_reward", self.default_reward),
            ("move_reward", self.move_reward),
            ("stop_reward", self.stop_reward),
            ("red_light_reward", self.red_light_reward),
            ("attention_reward", self.attention_reward),
            ("collision_reward", self.collision_reward),
            ("q_init", self.q_init),
        ] {
            if !v.is_finite() {
                return bad(key, v, "the finite numbers");
            }
        }
        if self.episodes == 0 {
            return Err(ConfigError(
                "episodes = 0: a run needs at least one episode".into(),
            ));
        }
        use crate::limits::{MAX_EPISODES, MAX_EVAL_EPISODES, SEED_LIMIT};
        if self.episodes > MAX_EPISODES {
            return Err(ConfigError(format!(
                "episodes = {}: more than the {MAX_EPISODES} episodes a run may have (see docs/limits.md)",
                self.episodes
            )));
        }
        if self.eval_episodes > MAX_EVAL_EPISODES {
            return Err(ConfigError(format!(
                "eval_episodes = {}: more than the {MAX_EVAL_EPISODES} a run may have (see docs/limits.md)",
                self.eval_episodes
            )));
        }
        for (key, seed) in [
            ("seed", Some(self.seed)),
            ("classifier_seed", self.classifier_seed),
        ] {
            if let Some(s) = seed
                && s >= SEED_LIMIT
            {
                return Err(ConfigError(format!(
                    "{key} = {s}: seeds are 0 ≤ seed < 2^63 ({SEED_LIMIT})"
                )));
            }
        }
        if self.episode_steps > u32::MAX as usize {
            return Err(ConfigError(format!(
                "episode_steps = {} is more than the {} steps an episode may have",
                self.episode_steps,
                u32::MAX
            )));
        }
        if self.episode_steps == 0 {
            return Err(ConfigError(
                "episode_steps = 0: an episode needs at least one step".into(),
            ));
        }
        let total = (self.episodes as u64).checked_mul(self.episode_steps as u64);
        let eval = (self.eval_episodes as u64).checked_mul(self.episode_steps as u64);
        if total.is_none_or(|t| t > MAX_TOTAL_STEPS) || eval.is_none_or(|t| t > MAX_TOTAL_STEPS) {
            return Err(ConfigError(format!(
                "episodes × episode_steps (or eval_episodes × episode_steps) exceeds {MAX_TOTAL_STEPS} steps; ask for fewer"
            )));
        }
        if self.attention.is_forced()
            && (self.learner != LearnerKind::QLearning || self.policy != PolicyKind::EpsilonGreedy)
        {
            return Err(ConfigError(format!(
                "attention = \"{}\" is a baseline for learner = \"q-learning\" with policy = \"epsilon-greedy\"; set those keys or attention = \"learned\"",
                self.attention
            )));
        }
        if self.attention_cells > crate::action::MAX_K {
            return Err(ConfigError(format!(
                "attention_cells = {}: an agent can attend at most the {} cells of its field of view; give 0 to {}",
                self.attention_cells,
                crate::action::MAX_K,
                crate::action::MAX_K
            )));
        }
        let sight = if self.attention == AttentionChoice::Oracle {
            Some("attention = \"oracle\"".to_string())
        } else if self.attention_cells != 1 {
            Some(format!("attention_cells = {}", self.attention_cells))
        } else {
            None
        };
        if let Some(sight) = sight {
            if self.critic != CriticKind::Traffic {
                return Err(ConfigError(format!(
                    "{sight} needs critic = \"traffic\": the rule critic's rules name the paper's seven-digit states"
                )));
            }
            if self.perception != PerceptionKind::Symbolic {
                return Err(ConfigError(format!(
                    "{sight} needs perception = \"symbolic\": the visual pipeline attends one cell"
                )));
            }
            if self.attention_cells != 1 && self.attention != AttentionChoice::Learned {
                return Err(ConfigError(format!(
                    "{sight} with attention = \"{}\": a set of cells is the agent's own choice; set attention = \"learned\"",
                    self.attention
                )));
            }
        }
        if !(0.0..=1.0).contains(&self.distractor_p) {
            return bad("distractor_p", self.distractor_p, "[0, 1]");
        }
        if self.train_images == 0 || self.train_images > MAX_TRAIN_IMAGES {
            return Err(ConfigError(format!(
                "train_images = {} is outside 1 to {MAX_TRAIN_IMAGES}",
                self.train_images
            )));
        }
        if self.map.trim().is_empty() {
            return Err(ConfigError(
                "map is empty: give a built-in name (a, b, c, d) or a map file".into(),
            ));
        }
        // What only the learner knows how to check: the schedules' and methods' ranges.
        self.agent_params()
            .validate()
            .map_err(|e| ConfigError(e.to_string()))?;
        Ok(())
    }

    /// The fully resolved configuration as TOML (written as `config.toml`).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// For an attention baseline, the groups of actions the agent chooses
    /// among (one group per attention it may be given); `None` when the agent
    /// chooses its attention itself (or nobody does: the oracle).
    pub fn forced_groups(&self) -> Option<Vec<Vec<usize>>> {
        use glance_world::{Action, Motor};
        let group = |att: Attention| {
            Motor::ALL
                .iter()
                .map(|&motor| {
                    Action {
                        motor,
                        attention: att,
                    }
                    .index()
                })
                .collect::<Vec<_>>()
        };
        match self.attention {
            AttentionChoice::Learned | AttentionChoice::Oracle => None,
            AttentionChoice::Random => Some(
                (0..Attention::COUNT)
                    .filter_map(Attention::from_index)
                    .map(group)
                    .collect(),
            ),
            AttentionChoice::Fixed(att) => Some(vec![group(att)]),
        }
    }

    /// How much of its field of view the agent processes per step.
    pub fn sight(&self) -> crate::action::Sight {
        match self.attention {
            AttentionChoice::Oracle => crate::action::Sight::Oracle,
            _ => crate::action::Sight::Cells(self.attention_cells),
        }
    }

    /// The learning method.
    pub fn method(&self) -> glance_learn::Method {
        use glance_learn::Method;
        match self.learner {
            LearnerKind::QLearning => Method::QLearning,
            LearnerKind::Sarsa => Method::Sarsa,
            LearnerKind::ExpectedSarsa => Method::ExpectedSarsa,
            LearnerKind::DoubleQ => Method::DoubleQ,
            LearnerKind::QLambda => Method::QLambda {
                lambda: self.lambda,
            },
            LearnerKind::DynaQ => Method::DynaQ {
                planning_steps: self.planning_steps,
            },
            LearnerKind::PrioritizedSweeping => Method::PrioritizedSweeping {
                planning_steps: self.planning_steps,
                threshold: self.sweep_threshold,
            },
            LearnerKind::MonteCarlo => Method::MonteCarlo,
            LearnerKind::Asymmetric => Method::Asymmetric {
                counterfactual_looks: false,
                expected_flips: self.expected_flips,
            },
            LearnerKind::AsymmetricLooks => Method::Asymmetric {
                counterfactual_looks: true,
                expected_flips: self.expected_flips,
            },
        }
    }

    /// The step-size schedule.
    pub fn step_size(&self) -> glance_learn::StepSize {
        use glance_learn::StepSize;
        match self.alpha_schedule {
            AlphaSchedule::Constant => StepSize::Constant(self.alpha),
            AlphaSchedule::PerPair => StepSize::PerPair { omega: self.omega },
            AlphaSchedule::Linear => StepSize::Linear {
                start: self.alpha,
                end: self.alpha_end,
            },
            AlphaSchedule::Exponential => StepSize::Exponential {
                start: self.alpha,
                end: self.alpha_end,
            },
        }
    }

    /// Everything the learner is made from.
    pub fn agent_params(&self) -> glance_learn::AgentParams {
        glance_learn::AgentParams {
            method: self.method(),
            step_size: self.step_size(),
            gamma: self.gamma,
            policy: self.exploration(),
            q_init: self.q_init,
            track_stats: self.decision_stats,
        }
    }

    /// The learner's exploration policy.
    pub fn exploration(&self) -> glance_learn::Policy {
        use glance_learn::{Policy, Schedule};
        let schedule = |kind, start, end, fraction| match kind {
            ScheduleKind::Constant => Schedule::Constant(start),
            ScheduleKind::Linear => Schedule::Linear {
                start,
                end,
                fraction,
            },
        };
        match self.policy {
            PolicyKind::EpsilonGreedy => Policy::EpsilonGreedy(schedule(
                self.epsilon_schedule,
                self.epsilon_start,
                self.epsilon_end,
                self.epsilon_decay,
            )),
            PolicyKind::Softmax => Policy::Softmax(schedule(
                self.tau_schedule,
                self.tau_start,
                self.tau_end,
                self.tau_decay,
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_papers() {
        let c = Config::default();
        assert_eq!((c.alpha, c.gamma, c.map.as_str()), (0.3, 0.9, "c"));
        c.validate().unwrap();
        // A resolved configuration reads back as itself.
        assert_eq!(Config::from_toml("x", &c.to_toml()).unwrap(), c);
    }

    #[test]
    fn episodes_and_seeds_are_bounded_naming_the_key() {
        let c = Config {
            episodes: 1 << 40,
            episode_steps: 1,
            ..Config::default()
        };
        let e = c.validate().unwrap_err().0;
        assert!(
            e.starts_with("episodes = 1099511627776: more than the 10000000"),
            "{e}"
        );
        let c = Config {
            seed: 1 << 63,
            ..Config::default()
        };
        let e = c.validate().unwrap_err().0;
        assert!(
            e.contains("seed = 9223372036854775808: seeds are 0 ≤ seed < 2^63"),
            "{e}"
        );
        let c = Config {
            seed: (1 << 63) - 1,
            ..Config::default()
        };
        c.validate().unwrap();
        assert_eq!(Config::from_toml("x", &c.to_toml()).unwrap(), c);
    }

    #[test]
    fn out_of_range_values_name_their_key() {
        for (text, key) in [
            ("alpha = 0.0", "alpha = 0 is outside (0, 1]"),
            ("alpha = 1.5", "alpha = 1.5 is outside (0, 1]"),
            ("gamma = 1.0", "gamma = 1 is outside [0, 1)"),
            (
                "epsilon_start = 1.2",
                "epsilon_start = 1.2 is outside [0, 1]",
            ),
            ("epsilon_end = -0.1", "epsilon_end = -0.1 is outside [0, 1]"),
            ("tau_start = 0.0", "tau_start = 0 is outside (0, ∞)"),
            ("tau_end = -1.0", "tau_end = -1 is outside (0, ∞)"),
            ("episodes = 0", "episodes = 0"),
            ("episode_steps = 0", "episode_steps = 0"),
            ("light_flip_p = 2.0", "light_flip_p = 2 is outside [0, 1]"),
            (
                "car_red_run_p = -0.1",
                "car_red_run_p = -0.1 is outside [0, 1]",
            ),
            ("pedestrian_p = nan", "pedestrian_p = NaN is outside [0, 1]"),
        ] {
            let e = Config::from_toml("run.toml", text).unwrap_err().0;
            assert!(e.starts_with(&format!("run.toml: {key}")), "{text}: {e}");
        }
    }

    #[test]
    fn attention_baselines_are_checked() {
        let e = Config::from_toml("run.toml", "attention = \"XX\"")
            .unwrap_err()
            .0;
        assert!(
            e.contains("attention = \"XX\" is not one of learned, random"),
            "{e}"
        );
        let e = Config::from_toml("run.toml", "attention = \"FR\"\nlearner = \"sarsa\"")
            .unwrap_err()
            .0;
        assert!(
            e.contains("is a baseline for learner = \"q-learning\""),
            "{e}"
        );
        let c = Config::from_toml("run.toml", "attention = \"random\"").unwrap();
        assert_eq!(c.forced_groups().unwrap().len(), 7);
        let c = Config::from_toml("run.toml", "attention = \"N\"").unwrap();
        assert_eq!(c.forced_groups().unwrap(), vec![vec![6, 13, 20, 27]]);
    }

    #[test]
    fn unknown_keys_are_refused_with_their_line() {
        let e = Config::from_toml("run.toml", "alpha = 0.3\nalfa = 0.2\n")
            .unwrap_err()
            .0;
        assert!(e.starts_with("run.toml:2:1: unknown key `alfa`"), "{e}");
        let mut c = Config::default();
        let e = c.set("gama=0.5").unwrap_err().0;
        assert!(e.starts_with("--set gama: unknown key `gama`"), "{e}");
        c.set("gamma=0.5").unwrap();
        c.set("map=d").unwrap();
        assert_eq!((c.gamma, c.map.as_str()), (0.5, "d"));
    }
}
