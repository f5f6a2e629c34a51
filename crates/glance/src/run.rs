//! A training run: resolve a configuration into a world, a critic and a learner,
//! learn for the configured episodes, then evaluate the greedy policy.

use std::path::Path;

use glance_learn::{Agent, AgentParams, Learner, QTable, StepSize};
use glance_world::{Action, Map, MapErrors, World, builtin, builtin_names};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::checkpoint::{Checkpoint, CheckpointError};
use crate::config::{Config, ConfigError, CriticKind};
use crate::critic::{Critic, Rule, RulesError, TABLE2_RULES, parse_rules};
use crate::episode::{Env, EpisodeMetrics, Mode, run_episode};
use crate::perception::{Perception, Symbolic};

/// The random generator of every stream.
pub type Rng = Xoshiro256PlusPlus;

/// The random stream for the world while learning.
pub const STREAM_WORLD: u64 = 1;
/// The random stream for the agent's exploration.
pub const STREAM_AGENT: u64 = 2;
/// The random stream for the world during evaluation, apart from training's.
pub const STREAM_EVAL: u64 = 3;

/// Light flip probability when neither the command line, the configuration nor the map sets one.
pub const DEFAULT_LIGHT_FLIP_P: f64 = 0.1;

/// The generator for one stream of a seeded run.
pub fn stream(seed: u64, stream: u64) -> Rng {
    Rng::seed_from_u64(seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// Anything that stops a run from being set up.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Map(#[from] MapErrors),
    #[error(transparent)]
    Rules(#[from] RulesError),
    #[error("map {0:?} is neither a built-in map ({names}) nor a readable file: {1}", names = builtin_names().collect::<Vec<_>>().join(", "))]
    MapFile(String, std::io::Error),
    #[error("{0}: cannot read the rules file: {1}")]
    RulesFile(String, std::io::Error),
}

/// A built-in map by name, or a map file by path.
pub fn load_map(name: &str) -> Result<Map, SetupError> {
    if let Some(map) = builtin(name) {
        return Ok(map?);
    }
    let src = crate::io::read_text(Path::new(name))
        .map_err(|e| SetupError::MapFile(name.to_string(), e))?;
    Ok(Map::parse(name, &src)?)
}

/// The rules of a configuration: its file, or the built-in Table 2.
pub fn load_rules(path: &str) -> Result<Vec<Rule>, SetupError> {
    if path.is_empty() {
        return Ok(parse_rules("<built-in Table 2 rules>", TABLE2_RULES)?);
    }
    let src = crate::io::read_text(Path::new(path))
        .map_err(|e| SetupError::RulesFile(path.to_string(), e))?;
    Ok(parse_rules(path, &src)?)
}

/// A run ready to go: the resolved configuration and what it names.
#[derive(Clone, Debug)]
pub struct Setup {
    /// The configuration with every value resolved (written as `config.toml`).
    pub config: Config,
    /// The compiled world.
    pub world: World,
    /// The critic.
    pub critic: Critic,
    /// Values to start learning from instead of `q_init` (knowledge transfer).
    pub initial: Option<QTable>,
}

impl Setup {
    /// Check the configuration, load its map and rules, and resolve `light_flip_p`.
    pub fn new(mut config: Config) -> Result<Setup, SetupError> {
        config.validate()?;
        agent_params(&config)
            .validate()
            .map_err(|e| ConfigError(e.to_string()))?;
        let map = load_map(&config.map)?;
        let p = config
            .light_flip_p
            .or(map.light_flip_p)
            .unwrap_or(DEFAULT_LIGHT_FLIP_P);
        config.light_flip_p = Some(p);
        let critic = match config.critic {
            CriticKind::Rules => Critic::rules(&load_rules(&config.rules)?, &config),
            CriticKind::Traffic => Critic::traffic(&config),
        };
        Ok(Setup {
            world: World::new(map, p),
            critic,
            config,
            initial: None,
        })
    }

    /// An environment on this run's world whose randomness comes from `stream_id` of the seed.
    pub fn env(&self, stream_id: u64) -> Env<'_, Symbolic, Rng> {
        Env::new(
            &self.world,
            Symbolic,
            &self.critic,
            stream(self.config.seed, stream_id),
        )
    }

    /// A fresh learner for this configuration.
    pub fn learner(&self) -> Agent {
        let mut agent = self.agent(Symbolic.n_states(), Action::COUNT);
        if let Some(q) = &self.initial {
            agent.seed_values(q);
        }
        // A baseline's groups were checked with the configuration; a refusal leaves the agent free.
        match self.config.forced_groups() {
            Some(groups) => agent.clone().with_forced(groups).unwrap_or(agent),
            None => agent,
        }
    }

    /// A fresh agent of this configuration's method, rates, exploration and
    /// `q_init` over `n_states × n_actions` (no baseline, no carried values).
    ///
    /// # Panics
    ///
    /// When `n_states` or `n_actions` is 0: [`Setup::new`] checked the
    /// parameters, so nothing else can be refused.
    pub fn agent(&self, n_states: usize, n_actions: usize) -> Agent {
        Agent::new(&agent_params(&self.config), n_states, n_actions)
            .unwrap_or_else(|e| panic!("the agent of a checked configuration: {e}"))
    }
}

/// The learner's parameters of a configuration.
fn agent_params(config: &Config) -> AgentParams {
    AgentParams {
        method: config.method(),
        step_size: StepSize::Constant(config.alpha),
        gamma: config.gamma,
        policy: config.exploration(),
        q_init: config.q_init,
        ..AgentParams::default()
    }
}

/// The greedy policy's behaviour after learning (SPEC §6).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Evaluation {
    /// Evaluation episodes run.
    pub episodes: usize,
    /// Mean over episodes of the average reward per step.
    pub avg_reward: f64,
    /// Off-road moves in all evaluation episodes.
    pub off_road: u64,
    /// Red-light violations in all evaluation episodes.
    pub red_lights: u64,
    /// Entries into signalised intersections in all evaluation episodes: how
    /// often the agent met a light at all.
    pub signal_entries: u64,
}

impl Evaluation {
    /// The evaluation made of greedy episodes' metrics, in order.
    pub fn of(metrics: impl IntoIterator<Item = EpisodeMetrics>) -> Evaluation {
        let mut eval = Evaluation::default();
        let mut sum = 0.0;
        for m in metrics {
            eval.episodes += 1;
            sum += m.avg_reward();
            eval.off_road += m.off_road as u64;
            eval.red_lights += m.red_lights as u64;
            eval.signal_entries += m.signal_entries as u64;
        }
        if eval.episodes > 0 {
            eval.avg_reward = sum / eval.episodes as f64;
        }
        eval
    }
}

/// Everything a run produced.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// The resolved configuration.
    pub config: Config,
    /// Per learning episode.
    pub episodes: Vec<EpisodeMetrics>,
    /// The learned Q-table.
    pub q: QTable,
    /// The greedy policy in evaluation.
    pub eval: Evaluation,
}

/// Q-values or rewards became NaN or infinite: the run cannot go on.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error(
    "{what} (episode {episode}): the rewards or the learning rate are too large for 64-bit numbers; lower them"
)]
pub struct Diverged {
    /// What became non-finite, and where.
    pub what: String,
    /// 1-based episode.
    pub episode: usize,
}

/// A run in progress: the learner, its environment, its random streams and the
/// metrics so far. It can be checkpointed after any episode and resumed from
/// the checkpoint to the same end.
pub struct Trainer<'a> {
    setup: &'a Setup,
    learner: Agent,
    env: Env<'a, Symbolic, Rng>,
    agent_rng: Rng,
    episodes: Vec<EpisodeMetrics>,
}

impl<'a> Trainer<'a> {
    /// A fresh run.
    pub fn new(setup: &'a Setup) -> Trainer<'a> {
        Trainer {
            learner: setup.learner(),
            env: setup.env(STREAM_WORLD),
            agent_rng: stream(setup.config.seed, STREAM_AGENT),
            episodes: Vec::with_capacity(setup.config.episodes),
            setup,
        }
    }

    /// Continue from `ckpt`, which must belong to this setup's configuration.
    pub fn resume(setup: &'a Setup, ckpt: &Checkpoint) -> Result<Trainer<'a>, CheckpointError> {
        if ckpt.config != setup.config {
            return Err(CheckpointError(
                "the checkpoint belongs to another configuration".into(),
            ));
        }
        let learner = setup
            .learner()
            .restore(ckpt.agent.clone())
            .map_err(|e| CheckpointError(format!("its learner does not fit: {e}")))?;
        Ok(Trainer {
            learner,
            env: Env::new(
                &setup.world,
                Symbolic,
                &setup.critic,
                ckpt.world_rng.clone(),
            ),
            agent_rng: ckpt.agent_rng.clone(),
            episodes: ckpt.metrics.clone(),
            setup,
        })
    }

    /// Episodes completed.
    pub fn done(&self) -> usize {
        self.episodes.len()
    }

    /// Every episode of the configuration is done.
    pub fn finished(&self) -> bool {
        self.done() >= self.setup.config.episodes
    }

    /// Learn for one more episode.
    pub fn episode(&mut self) -> Result<&EpisodeMetrics, Diverged> {
        let cfg = &self.setup.config;
        let ep = self.done();
        self.learner.begin_episode(ep, cfg.episodes);
        let m = run_episode(
            &mut self.env,
            &mut self.learner,
            Mode::Learn,
            cfg.episode_steps,
            &mut self.agent_rng,
            None,
        );
        if let Some(d) = self.learner.divergence() {
            let action = Action::from_index(d.action)
                .map_or_else(|| d.action.to_string(), |a| a.to_string());
            return Err(Diverged {
                what: format!(
                    "Q({}, {action}) became {} at step {}",
                    Symbolic.format(d.state),
                    d.value,
                    d.update + 1
                ),
                episode: ep + 1,
            });
        }
        if !m.total_reward.is_finite() {
            return Err(Diverged {
                what: format!("the rewards of the episode add up to {}", m.total_reward),
                episode: ep + 1,
            });
        }
        self.episodes.push(m);
        Ok(&self.episodes[ep])
    }

    /// The whole learning state now.
    pub fn checkpoint(&self) -> Checkpoint {
        Checkpoint {
            config: self.setup.config.clone(),
            episode: self.done(),
            agent: self.learner.state(),
            world_rng: self.env.rng().clone(),
            agent_rng: self.agent_rng.clone(),
            metrics: self.episodes.clone(),
        }
    }

    /// Evaluate the greedy policy and hand over the results.
    pub fn finish(self) -> RunResult {
        let eval = evaluate(self.setup, &self.learner, self.setup.config.eval_episodes);
        RunResult {
            config: self.setup.config.clone(),
            episodes: self.episodes,
            q: self.learner.q().clone(),
            eval,
        }
    }
}

/// Learn for `config.episodes` episodes, then evaluate; `progress` is called after every episode.
pub fn train(setup: &Setup, progress: &(dyn Fn() + Sync)) -> Result<RunResult, Diverged> {
    let mut trainer = Trainer::new(setup);
    while !trainer.finished() {
        trainer.episode()?;
        progress();
    }
    Ok(trainer.finish())
}

/// Run the greedy policy of `learner` for `n` episodes on the evaluation stream.
pub fn evaluate<L: Learner + Clone>(setup: &Setup, learner: &L, n: usize) -> Evaluation {
    let mut learner = learner.clone();
    let mut env = setup.env(STREAM_EVAL);
    // Greedy evaluation draws nothing for the agent; the generator only fills the slot.
    let mut unused = stream(setup.config.seed, STREAM_EVAL + 1);
    Evaluation::of((0..n).map(|_| {
        run_episode(
            &mut env,
            &mut learner,
            Mode::Evaluate,
            setup.config.episode_steps,
            &mut unused,
            None,
        )
    }))
}
