//! The bottleneck as a variable (SPEC §9), and the oracle baseline.
//!
//! The paper's agent may attend one of the six cells it sees. A [`Sight`] says
//! how much it may attend instead: any set of at most k locations per step
//! (k = 0…6), its state the six occupancy digits and the sign digits of the
//! attended cells in field-of-view order, padded with 9 to k digits, each
//! attended cell costing `attention_reward`; or the oracle, which reads every
//! sign in view each step without choosing or paying (no bottleneck).
//!
//! This is a path beside the paper's [`crate::episode::Env`] (which stays fixed
//! to 28 actions and the seven-digit state, for speed), not a generalisation of
//! it: its own state encoding, attention-set decoding and per-cell attention
//! cost, on the same world, learner and random streams. With k = 1 it gives the
//! paper's 192 states × 28 actions and the same numbers for the same seed as
//! [`crate::run::train`] (tested). The critic is the traffic critic: the rule
//! critic's Table 2 names seven-digit states, so it applies only at k = 1.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result, bail};
use glance_learn::{Agent, Learner, QTable};
use glance_world::{Attention, Location, Motor, StepOutcome, World, WorldState};
use rayon::prelude::*;

use crate::config::{Config, CriticKind, PolicyKind};
use crate::episode::{EpisodeMetrics, Mode};
use crate::experiment::{CurveStats, Estimate, Options, band_series, text_table};
use crate::output::{self, MA_WINDOW};
use crate::plot::{self, PALETTE, Panel, PointPanel, PointSeries};
use crate::readout::{RowMatch, check_table2};
use crate::reproduce::{Band, Ended, paper_shaped};
use crate::run::{
    Diverged, Evaluation, Rng, STREAM_AGENT, STREAM_EVAL, STREAM_WORLD, Setup, stream,
};
use crate::state::{self, SignDigit};

/// The most locations an agent can attend: the whole field of view.
pub const MAX_K: usize = 6;

/// The attention set of every location, as the bits of a set (`FL` bit 0 … `R` bit 5).
const ALL_CELLS: u8 = 0b11_1111;

/// How much of its field of view an agent may process each step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SightKind {
    /// Any set of at most k locations, chosen with the motor action.
    Bounded(usize),
    /// Every sign in view, every step, at no cost; attention is not chosen.
    Oracle,
}

/// A sight: its states, its actions (motor × attention set) and their names.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Sight {
    kind: SightKind,
    /// The attention sets in action order: by size 1…k, each size in
    /// field-of-view order (`FL` first), then the empty set, so that k = 1
    /// is the paper's `FL FF FR L F R N`.
    choices: Vec<u8>,
    /// Motor and set of every action index.
    decode: Vec<(Motor, u8)>,
}

/// A sight that cannot be: the message says which k and what is allowed.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct SightError(pub String);

impl Sight {
    /// At most `k` attended locations per step; k > 6 is refused.
    pub fn bounded(k: usize) -> Result<Sight, SightError> {
        if k > MAX_K {
            return Err(SightError(format!(
                "k = {k}: an agent can attend at most the {MAX_K} cells of its field of view; give k from 0 to {MAX_K}"
            )));
        }
        let mut choices: Vec<u8> = Vec::new();
        for size in 1..=k as u32 {
            let mut sets: Vec<u8> = (1..=ALL_CELLS).filter(|s| s.count_ones() == size).collect();
            // Field-of-view order: compare the sets' locations, first location first.
            sets.sort_by_key(|s| locations(*s).collect::<Vec<_>>());
            choices.extend(sets);
        }
        choices.push(0);
        Ok(Sight::with(SightKind::Bounded(k), choices))
    }

    /// The oracle: every sign in view, no choice, no cost.
    pub fn oracle() -> Sight {
        Sight::with(SightKind::Oracle, vec![ALL_CELLS])
    }

    fn with(kind: SightKind, choices: Vec<u8>) -> Sight {
        let decode = Motor::ALL
            .iter()
            .flat_map(|&m| choices.iter().map(move |&c| (m, c)))
            .collect();
        Sight {
            kind,
            choices,
            decode,
        }
    }

    /// Which sight this is.
    pub fn kind(&self) -> SightKind {
        self.kind
    }

    /// Its name in files and tables: `k=3`, `oracle`.
    pub fn name(&self) -> String {
        match self.kind {
            SightKind::Bounded(k) => format!("k={k}"),
            SightKind::Oracle => "oracle".into(),
        }
    }

    /// Parse [`Sight::name`].
    pub fn parse(name: &str) -> Result<Sight, SightError> {
        if name == "oracle" {
            return Ok(Sight::oracle());
        }
        let k = name
            .strip_prefix("k=")
            .and_then(|k| k.parse().ok())
            .ok_or_else(|| {
                SightError(format!(
                    "{name:?} is not a sight: write k=0 … k={MAX_K}, or oracle"
                ))
            })?;
        Sight::bounded(k)
    }

    /// Sign digits in a state: k, or all six for the oracle.
    pub fn digits(&self) -> usize {
        match self.kind {
            SightKind::Bounded(k) => k,
            SightKind::Oracle => MAX_K,
        }
    }

    /// Attention choices per motor action: C(6, ≤ k) (1, 7, 22, 42, 57, 63, 64), or 1 for the oracle.
    pub fn n_choices(&self) -> usize {
        self.choices.len()
    }

    /// 64 occupancy patterns × 3 ^ digits.
    pub fn n_states(&self) -> usize {
        64 * 3usize.pow(self.digits() as u32)
    }

    /// 4 motor actions × attention choices.
    pub fn n_actions(&self) -> usize {
        self.decode.len()
    }

    /// Whether attention is chosen (and paid for): not for the oracle.
    pub fn chooses(&self) -> bool {
        self.kind != SightKind::Oracle
    }

    /// The motor action and attention set (bits of `Location` indices) of an action index.
    #[inline]
    pub fn decode(&self, action: usize) -> (Motor, u8) {
        self.decode[action]
    }

    /// The attention set perceived at the start of an episode: nothing attended
    /// yet (sign digits 9), except for the oracle, which always sees every sign.
    pub fn first_set(&self) -> u8 {
        match self.kind {
            SightKind::Bounded(_) => 0,
            SightKind::Oracle => ALL_CELLS,
        }
    }

    /// The state perceived now with attention set `set` chosen at the previous
    /// step: the occupancy, then the sign digits of the attended cells in
    /// field-of-view order (the first one least significant, so that k = 1 is
    /// the paper's index), the rest 9.
    #[inline]
    pub fn perceive(&self, world: &World, ws: &WorldState, set: u8) -> usize {
        let mut signs = 0usize;
        let mut place = 1usize;
        for loc in locations(set) {
            signs += place * SignDigit::of(world.sign(ws, loc)) as usize;
            place *= 3;
        }
        world.occupancy(ws.pose) as usize + 64 * signs
    }

    /// A state as a person reads it: six occupancy digits and `digits()` sign
    /// digits, e.g. `101000` `29` for k = 2 (red at the first attended cell).
    pub fn format_state(&self, s: usize) -> String {
        let mut out = state::occupancy_digits((s % 64) as u8);
        let mut signs = s / 64;
        for _ in 0..self.digits() {
            out.push(SignDigit::from_packed(signs % 3).digit());
            signs /= 3;
        }
        out
    }

    /// Parse [`Sight::format_state`].
    pub fn parse_state(&self, code: &str) -> Option<usize> {
        let b = code.as_bytes();
        if b.len() != 6 + self.digits() {
            return None;
        }
        let occ = state::parse_occupancy(&b[..6])? as usize;
        let mut signs = 0usize;
        for &d in b[6..].iter().rev() {
            signs = signs * 3 + SignDigit::parse(d)? as usize;
        }
        Some(occ + 64 * signs)
    }

    /// An action as a person reads it: `F+FR+F` (motor, then the attended
    /// locations in field-of-view order), `N+N` for nothing attended (k = 1
    /// gives the paper's names), or the motor alone for the oracle.
    pub fn format_action(&self, a: usize) -> String {
        let (motor, set) = self.decode(a);
        if !self.chooses() {
            return motor.name().into();
        }
        format!("{motor}+{}", set_name(set))
    }

    /// Parse [`Sight::format_action`]; locations may come in any order.
    pub fn parse_action(&self, name: &str) -> Option<usize> {
        let mut parts = name.split('+');
        let motor = Motor::parse(parts.next()?)?;
        let set = if self.chooses() {
            parse_set(parts)?
        } else if parts.next().is_none() {
            ALL_CELLS
        } else {
            return None;
        };
        let choice = self.choices.iter().position(|&c| c == set)?;
        Some(motor as usize * self.n_choices() + choice)
    }
}

/// The locations of a set, in field-of-view order.
fn locations(set: u8) -> impl Iterator<Item = Location> {
    Location::ALL
        .into_iter()
        .filter(move |l| set >> (*l as usize) & 1 == 1)
}

/// `FR+F`, or `N` for the empty set.
pub fn set_name(set: u8) -> String {
    if set == 0 {
        return Attention::NULL.name().into();
    }
    locations(set)
        .map(Location::name)
        .collect::<Vec<_>>()
        .join("+")
}

/// A set from location names (`N` alone for the empty set); `None` on an
/// unknown or repeated name.
fn parse_set<'a>(names: impl Iterator<Item = &'a str>) -> Option<u8> {
    let names: Vec<&str> = names.collect();
    if names == ["N"] {
        return Some(0);
    }
    let mut set = 0u8;
    for n in names {
        let bit = 1u8 << Attention::parse(n)?.0? as u8;
        if set & bit != 0 {
            return None;
        }
        set |= bit;
    }
    (set != 0).then_some(set)
}

/// The traffic critic (SPEC §5) with the attention cost paid per attended cell.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rewards {
    pub move_reward: f64,
    pub stop: f64,
    pub red_light: f64,
    /// Added once per attended cell (0 for the oracle: it does not choose).
    pub per_cell: f64,
    pub off_road: f64,
}

impl Rewards {
    /// The rewards of `config` for an agent with `sight`.
    pub fn of(config: &Config, sight: &Sight) -> Rewards {
        Rewards {
            move_reward: config.move_reward,
            stop: config.stop_reward,
            red_light: config.red_light_reward,
            per_cell: if sight.chooses() {
                config.attention_reward
            } else {
                0.0
            },
            off_road: config.off_road_reward,
        }
    }

    /// The reward of motor action `motor`, having attended `cells` cells, with outcome `out`.
    #[inline]
    pub fn reward(&self, motor: Motor, cells: u32, out: StepOutcome) -> f64 {
        if out.off_road {
            return self.off_road;
        }
        let mut r = if motor == Motor::N {
            self.stop
        } else {
            self.move_reward
        };
        if out.red_light {
            r += self.red_light;
        }
        if cells > 0 {
            r += self.per_cell * f64::from(cells);
        }
        r
    }
}

/// The world as an agent with a [`Sight`] meets it.
pub struct SightEnv<'a> {
    world: &'a World,
    sight: &'a Sight,
    rewards: Rewards,
    rng: Rng,
    ws: WorldState,
}

impl<'a> SightEnv<'a> {
    /// An environment whose world draws from `rng` (starts, lights).
    pub fn new(world: &'a World, sight: &'a Sight, rewards: Rewards, rng: Rng) -> SightEnv<'a> {
        SightEnv {
            world,
            sight,
            rewards,
            rng,
            ws: world.initial_state(),
        }
    }

    /// Start an episode; its first state.
    pub fn reset(&mut self) -> usize {
        self.ws = self.world.reset(&mut self.rng);
        self.sight
            .perceive(self.world, &self.ws, self.sight.first_set())
    }

    /// Take `action`: the motor action moves the agent and the lights may
    /// flip, the attention set chosen with it filters the new percept, the
    /// critic pays. Returns (next state, reward, outcome, attended set).
    #[inline]
    pub fn step(&mut self, action: usize) -> (usize, f64, StepOutcome, u8) {
        let (motor, set) = self.sight.decode(action);
        let outcome = self.world.step(&mut self.ws, motor, &mut self.rng);
        let next = self.sight.perceive(self.world, &self.ws, set);
        let reward = self.rewards.reward(motor, set.count_ones(), outcome);
        (next, reward, outcome, set)
    }
}

/// One episode: the loop of [`crate::episode::run_episode`] with a sight.
/// Attention counts are per attended location (`att_N`: steps attending
/// nothing); `seen`, when given, marks every state acted in.
fn episode(
    env: &mut SightEnv<'_>,
    learner: &mut Agent,
    mode: Mode,
    steps: usize,
    agent_rng: &mut Rng,
    mut seen: Option<&mut [bool]>,
) -> EpisodeMetrics {
    let mut m = EpisodeMetrics::default();
    let mut s = env.reset();
    for _ in 0..steps {
        if let Some(seen) = seen.as_deref_mut() {
            seen[s] = true;
        }
        let a = match mode {
            Mode::Learn => learner.act(s, agent_rng),
            Mode::Evaluate => learner.greedy(s, agent_rng),
        };
        let (next, reward, outcome, set) = env.step(a);
        if mode == Mode::Learn {
            learner.learn(s, a, reward, next, agent_rng);
        }
        m.total_reward += reward;
        m.steps += 1;
        m.off_road += outcome.off_road as u32;
        m.red_lights += outcome.red_light as u32;
        m.signal_entries += outcome.signal_entry as u32;
        if set == 0 {
            m.attention[Attention::NULL.index()] += 1;
        }
        for loc in locations(set) {
            m.attention[loc as usize] += 1;
        }
        s = next;
    }
    m
}

/// What a run with a sight produced, as its folder keeps it.
#[derive(Clone, Debug, PartialEq)]
pub struct SightRun {
    pub sight: Sight,
    /// The resolved configuration.
    pub config: Config,
    /// Per learning episode.
    pub episodes: Vec<EpisodeMetrics>,
    /// The greedy policy in evaluation.
    pub eval: Evaluation,
    /// Distinct states the agent acted in while learning.
    pub states_visited: usize,
    /// Distinct states the greedy policy acted in during evaluation.
    pub eval_states: usize,
    /// At k = 1 (the paper's states) only: the Table 2 rows its greedy policy matches.
    pub table2: Option<[RowMatch; 4]>,
}

/// A run just trained, with its Q-table.
#[derive(Clone, Debug)]
pub struct Trained {
    pub run: SightRun,
    pub q: QTable,
}

/// Check that `config` can run with a sight, before anything is written.
pub fn check(config: &Config, sight: &Sight) -> Result<(), SightError> {
    if config.critic != CriticKind::Traffic {
        return Err(SightError(format!(
            "{}: critic = \"{}\": sights other than the paper's are judged by the traffic critic only (the rule critic's Table 2 names seven-digit states); set critic = \"traffic\"",
            sight.name(),
            config.critic.name()
        )));
    }
    if config.attention != "learned" {
        return Err(SightError(format!(
            "{}: attention = {:?}: the attention set is the agent's own here; set attention = \"learned\"",
            sight.name(),
            config.attention
        )));
    }
    if config.policy == PolicyKind::Softmax && sight.n_actions() > 64 {
        return Err(SightError(format!(
            "{}: policy = \"softmax\" chooses among at most 64 actions and this sight has {}; use policy = \"epsilon-greedy\" or k ≤ 2",
            sight.name(),
            sight.n_actions()
        )));
    }
    Ok(())
}

/// Learn with `sight` for the configured episodes, then evaluate greedily, on
/// the same random streams as [`crate::run::train`]. `None` when `stop` was set
/// (checked after every episode); `progress` counts episodes.
pub fn train(
    setup: &Setup,
    sight: &Sight,
    stop: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Option<Trained>> {
    let cfg = &setup.config;
    check(cfg, sight)?;
    let rewards = Rewards::of(cfg, sight);
    let mut learner = setup.agent(sight.n_states(), sight.n_actions());
    let mut env = SightEnv::new(&setup.world, sight, rewards, stream(cfg.seed, STREAM_WORLD));
    let mut agent_rng = stream(cfg.seed, STREAM_AGENT);
    let mut episodes = Vec::with_capacity(cfg.episodes);
    for ep in 0..cfg.episodes {
        if stop.load(Ordering::Relaxed) {
            return Ok(None);
        }
        learner.begin_episode(ep, cfg.episodes);
        let m = episode(
            &mut env,
            &mut learner,
            Mode::Learn,
            cfg.episode_steps,
            &mut agent_rng,
            None,
        );
        let diverged = |what: String| Diverged {
            what,
            episode: ep + 1,
        };
        if let Some(d) = learner.divergence() {
            return Err(diverged(format!(
                "Q({}, {}) became {} at step {}",
                sight.format_state(d.state),
                sight.format_action(d.action),
                d.value,
                d.update + 1
            ))
            .into());
        }
        if !m.total_reward.is_finite() {
            return Err(diverged(format!(
                "the rewards of the episode add up to {}",
                m.total_reward
            ))
            .into());
        }
        episodes.push(m);
        progress(1);
    }
    let q = learner.q();
    let mut seen = vec![false; sight.n_states()];
    let eval = evaluate(setup, sight, &learner, &mut seen);
    let run = SightRun {
        sight: sight.clone(),
        config: cfg.clone(),
        episodes,
        eval,
        states_visited: (0..q.n_states()).filter(|&s| q.state_visits(s) > 0).count(),
        eval_states: seen.iter().filter(|&&v| v).count(),
        table2: paper_shaped(q).then(|| check_table2(q)),
    };
    Ok(Some(Trained {
        run,
        q: learner.q().clone(),
    }))
}

/// The greedy policy for `eval_episodes` episodes on the evaluation stream
/// (as [`crate::run::evaluate`]); marks the states acted in in `seen`.
fn evaluate(setup: &Setup, sight: &Sight, learner: &Agent, seen: &mut [bool]) -> Evaluation {
    let cfg = &setup.config;
    let mut learner = learner.clone();
    let mut env = SightEnv::new(
        &setup.world,
        sight,
        Rewards::of(cfg, sight),
        stream(cfg.seed, STREAM_EVAL),
    );
    let mut unused = stream(cfg.seed, STREAM_EVAL + 1);
    let mut eval = Evaluation {
        episodes: cfg.eval_episodes,
        ..Evaluation::default()
    };
    let mut sum = 0.0;
    for _ in 0..cfg.eval_episodes {
        let m = episode(
            &mut env,
            &mut learner,
            Mode::Evaluate,
            cfg.episode_steps,
            &mut unused,
            Some(seen),
        );
        sum += m.avg_reward();
        eval.off_road += m.off_road as u64;
        eval.red_lights += m.red_lights as u64;
        eval.signal_entries += m.signal_entries as u64;
    }
    if cfg.eval_episodes > 0 {
        eval.avg_reward = sum / cfg.eval_episodes as f64;
    }
    eval
}

/// The file that marks a finished sight run (written last).
pub const SIGHT_FILE: &str = "sight.csv";

const SIGHT_HEADER: &str = "sight,digits,states,actions,states_visited,eval_states,rule1_motor,rule1_attention,rule2_motor,rule2_attention,rule3_motor,rule3_attention,rule4-5_motor,rule4-5_attention";

/// `policy.csv`: the greedy action of every state visited in learning (lowest index on ties).
pub fn policy_csv(sight: &Sight, q: &QTable) -> String {
    let mut rows: Vec<(String, String)> = (0..q.n_states())
        .filter(|&s| q.state_visits(s) > 0)
        .map(|s| {
            let a = q.greedy(s);
            (
                sight.format_state(s),
                format!(
                    "{},{},{}",
                    q.state_visits(s),
                    sight.format_action(a),
                    q.get(s, a)
                ),
            )
        })
        .collect();
    rows.sort();
    let mut out = String::from("state,visits,greedy_action,q\n");
    for (s, rest) in rows {
        let _ = writeln!(out, "{s},{rest}");
    }
    out
}

fn sight_csv(run: &SightRun) -> String {
    let s = &run.sight;
    let mut out = format!(
        "{SIGHT_HEADER}\n{},{},{},{},{},{}",
        s.name(),
        s.digits(),
        s.n_states(),
        s.n_actions(),
        run.states_visited,
        run.eval_states
    );
    match run.table2 {
        Some(t) => {
            for m in t {
                let _ = write!(out, ",{},{}", m.motor as u8, m.attention as u8);
            }
        }
        None => out.push_str(",,,,,,,,"),
    }
    out.push('\n');
    out
}

/// Write a trained run's files into `dir`; `sight.csv` comes last and marks it finished.
pub fn write_run(dir: &Path, t: &Trained) -> Result<()> {
    output::write_file(dir, "config.toml", t.run.config.to_toml().as_bytes())?;
    output::write_file(
        dir,
        "metrics.csv",
        output::episodes_csv(&t.run.episodes).as_bytes(),
    )?;
    output::write_file(dir, "policy.csv", policy_csv(&t.run.sight, &t.q).as_bytes())?;
    output::write_file(
        dir,
        output::EVALUATION_FILE,
        output::evaluation_csv(&t.run.eval).as_bytes(),
    )?;
    output::write_file(dir, SIGHT_FILE, sight_csv(&t.run).as_bytes())?;
    Ok(())
}

/// Read a finished run folder back, checking it holds `config`'s run with `sight`.
pub fn read_run(dir: &Path, config: &Config, sight: &Sight) -> Result<SightRun> {
    let episodes = output::read_metrics(dir, config)?;
    let eval = output::read_evaluation(dir)?;
    let path = dir.join(SIGHT_FILE);
    let rows = output::csv_rows(&path, "sight,digits")?;
    let row = rows
        .first()
        .ok_or_else(|| anyhow::anyhow!("{}: no data row", path.display()))?;
    if row.first().map(String::as_str) != Some(sight.name().as_str()) {
        bail!(
            "{}: holds a run with sight {:?}, not {}; use another --out, or --force to replace it",
            dir.display(),
            row.first().cloned().unwrap_or_default(),
            sight.name()
        );
    }
    let table2 = if row.get(6).is_some_and(|v| !v.is_empty()) {
        let mut t = [RowMatch::default(); 4];
        for (i, m) in t.iter_mut().enumerate() {
            let motor: u8 = output::field(&path, row, 6 + 2 * i, 2)?;
            let attention: u8 = output::field(&path, row, 7 + 2 * i, 2)?;
            *m = RowMatch {
                visited: true,
                motor: motor == 1,
                attention: attention == 1,
            };
        }
        Some(t)
    } else {
        None
    };
    Ok(SightRun {
        sight: sight.clone(),
        config: config.clone(),
        episodes,
        eval,
        states_visited: output::field(&path, row, 4, 2)?,
        eval_states: output::field(&path, row, 5, 2)?,
        table2,
    })
}

/// One run to do: a configuration, a sight, a folder.
#[derive(Clone, Debug)]
pub struct Job {
    pub config: Config,
    pub sight: Sight,
    pub dir: PathBuf,
}

/// Run every job in parallel on `jobs` threads (all cores when `None`), each
/// in its folder. With `resume`, finished runs are read back; a run stopped
/// part-way starts again (sight runs keep no checkpoints: each takes well
/// under a second). Stops at the end of the current episodes once `stop` is
/// set. `progress` counts episodes.
pub fn run_jobs(
    todo: &[Job],
    jobs: Option<usize>,
    resume: bool,
    stop: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Ended<Vec<SightRun>>> {
    let mut setups = Vec::with_capacity(todo.len());
    for job in todo {
        let setup = Setup::new(job.config.clone())?;
        check(&setup.config, &job.sight)?;
        setups.push(setup);
    }
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(j) = jobs {
        builder = builder.num_threads(j);
    }
    let pool = builder.build().context("cannot start the worker threads")?;
    let outcomes: Vec<Result<Option<SightRun>>> = pool.install(|| {
        todo.par_iter()
            .zip(&setups)
            .map(|(job, setup)| -> Result<Option<SightRun>> {
                let dir = &job.dir;
                if resume && dir.join(SIGHT_FILE).exists() {
                    let run = read_run(dir, &setup.config, &job.sight)?;
                    progress(setup.config.episodes as u64);
                    return Ok(Some(run));
                }
                if stop.load(Ordering::Relaxed) {
                    return Ok(None);
                }
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("{}: cannot create the folder", dir.display()))?;
                let _ = std::fs::remove_file(dir.join(SIGHT_FILE));
                output::write_file(dir, "config.toml", setup.config.to_toml().as_bytes())?;
                let Some(t) = train(setup, &job.sight, stop, progress)
                    .with_context(|| format!("{}", dir.display()))?
                else {
                    return Ok(None);
                };
                write_run(dir, &t)?;
                Ok(Some(t.run))
            })
            .collect()
    });
    let total = outcomes.len();
    let mut done = Vec::with_capacity(total);
    for o in outcomes {
        if let Some(run) = o? {
            done.push(run);
        }
    }
    if done.len() < total {
        return Ok(Ended::Interrupted {
            finished: done.len(),
            total,
        });
    }
    Ok(Ended::Done(done))
}

/// What `glance experiment bottleneck` varies.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// k of the main arms, each under the configuration's `attention_reward`.
    pub ks: Vec<usize>,
    /// k at which `attention_reward` is swept.
    pub sweep_ks: Vec<usize>,
    /// The values of the sweep.
    pub attention_rewards: Vec<f64>,
}

/// One arm of the experiment: a sight and an attention cost, over seeds.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmSpec {
    pub sight: Sight,
    pub attention_reward: f64,
    /// Its folder below the experiment's.
    pub dir: PathBuf,
}

impl Plan {
    /// Check every k and value, and that `base` can run with sights, before anything is written.
    pub fn check(&self, base: &Config) -> Result<()> {
        if self.ks.is_empty() {
            bail!("--ks: give at least one k (0 to {MAX_K})");
        }
        for &k in self.ks.iter().chain(&self.sweep_ks) {
            check(base, &Sight::bounded(k)?)?;
        }
        check(base, &Sight::oracle())?;
        if let Some(r) = self.attention_rewards.iter().find(|r| !r.is_finite()) {
            bail!("--attention-rewards: {r} is not a finite number");
        }
        if !self.sweep_ks.is_empty() && self.attention_rewards.is_empty() {
            bail!("--sweep-k needs --attention-rewards: give the values to sweep");
        }
        Ok(())
    }

    /// The arms: every k of `ks` at `base.attention_reward`, the oracle, then
    /// the sweep (each k of `sweep_ks` × each value), without repeating an arm.
    pub fn arms(&self, base: &Config) -> Result<Vec<ArmSpec>> {
        let mut arms: Vec<ArmSpec> = Vec::new();
        let mut add = |sight: Sight, attention_reward: f64| {
            let dir = match sight.kind() {
                SightKind::Bounded(k) => PathBuf::from(format!("k-{k}"))
                    .join(format!("attention_reward={attention_reward}")),
                SightKind::Oracle => PathBuf::from("oracle"),
            };
            if !arms.iter().any(|a| a.dir == dir) {
                arms.push(ArmSpec {
                    sight,
                    attention_reward,
                    dir,
                });
            }
        };
        for &k in &self.ks {
            add(Sight::bounded(k)?, base.attention_reward);
        }
        add(Sight::oracle(), base.attention_reward);
        for &k in &self.sweep_ks {
            for &r in &self.attention_rewards {
                add(Sight::bounded(k)?, r);
            }
        }
        Ok(arms)
    }
}

/// One arm's runs and what they measure, each with a 95% interval over seeds.
#[derive(Clone, Debug)]
pub struct ArmSummary {
    pub spec: ArmSpec,
    pub runs: Vec<SightRun>,
    /// Average reward per step over the last tenth of the episodes.
    pub final_reward: Estimate,
    /// Average reward per step of the greedy policy in evaluation.
    pub eval_reward: Estimate,
    /// Red lights run in evaluation (all its episodes).
    pub red_lights: Estimate,
    /// Entries into signalised intersections in evaluation.
    pub signal_entries: Estimate,
    /// Distinct states acted in while learning.
    pub states_visited: Estimate,
    /// Distinct states the greedy policy acted in.
    pub eval_states: Estimate,
    /// Mean reward per step over all episodes (area under the curve).
    pub auc: Estimate,
    /// Episodes until the 50-episode average first reaches the criterion
    /// (the run's length when it never does).
    pub to_criterion: Estimate,
    /// Seeds that reached the criterion.
    pub reached: usize,
    /// Attended cells per step while learning, over the last tenth.
    pub cells_per_step: Estimate,
}

/// The whole experiment.
#[derive(Clone, Debug)]
pub struct Bottleneck {
    pub options: Options,
    pub plan: Plan,
    pub arms: Vec<ArmSummary>,
    /// The learning-speed criterion: 90% of the best main arm's mean final reward.
    pub criterion: f64,
}

/// Fraction of the best final reward that counts as learned.
pub const CRITERION_FRACTION: f64 = 0.9;

/// Run `glance experiment bottleneck`: every arm of `plan` × seeds, in parallel.
pub fn bottleneck(
    options: Options,
    plan: Plan,
    stop: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Ended<Bottleneck>> {
    plan.check(&options.base)?;
    let specs = plan.arms(&options.base)?;
    let mut todo = Vec::new();
    for spec in &specs {
        for i in 0..options.seeds as u64 {
            let seed = options.base.seed.wrapping_add(i);
            todo.push(Job {
                config: Config {
                    seed,
                    attention_reward: spec.attention_reward,
                    ..options.base.clone()
                },
                sight: spec.sight.clone(),
                dir: options.out.join(&spec.dir).join(format!("seed-{seed:03}")),
            });
        }
    }
    let ended = run_jobs(&todo, options.jobs, options.resume, stop, progress)?;
    Ok(ended.map(|runs| Bottleneck::of(options, plan, specs, runs)))
}

fn curve(run: &SightRun) -> Vec<f64> {
    run.episodes.iter().map(|m| m.avg_reward()).collect()
}

/// The first episode (1-based) whose 50-episode average reaches `level`.
fn episodes_to(run: &SightRun, level: f64) -> Option<usize> {
    plot::moving_average(&curve(run), MA_WINDOW)
        .iter()
        .position(|&v| v >= level)
        .map(|i| i + 1)
}

impl Bottleneck {
    fn of(options: Options, plan: Plan, specs: Vec<ArmSpec>, runs: Vec<SightRun>) -> Bottleneck {
        let mut it = runs.into_iter();
        let grouped: Vec<(ArmSpec, Vec<SightRun>)> = specs
            .into_iter()
            .map(|spec| (spec, it.by_ref().take(options.seeds).collect()))
            .collect();
        let est = |runs: &[SightRun], f: &dyn Fn(&SightRun) -> f64| {
            Estimate::of(&runs.iter().map(f).collect::<Vec<_>>())
        };
        let stats = |r: &SightRun| CurveStats::of(&curve(r));
        let base_reward = options.base.attention_reward;
        let best = grouped
            .iter()
            .filter(|(s, _)| s.sight.chooses() && s.attention_reward == base_reward)
            .map(|(_, runs)| est(runs, &|r| stats(r).final_reward).mean)
            .fold(f64::NEG_INFINITY, f64::max);
        let criterion = CRITERION_FRACTION * best;
        let arms = grouped
            .into_iter()
            .map(|(spec, runs)| {
                let n = |r: &SightRun| r.episodes.len() as f64;
                let tail = |r: &SightRun| {
                    let tenth = (r.episodes.len() / 10).max(1);
                    let last = &r.episodes[r.episodes.len().saturating_sub(tenth)..];
                    let cells: u64 = last
                        .iter()
                        .map(|m| m.attention[..MAX_K].iter().map(|&c| c as u64).sum::<u64>())
                        .sum();
                    let steps: u64 = last.iter().map(|m| m.steps as u64).sum();
                    cells as f64 / steps.max(1) as f64
                };
                ArmSummary {
                    final_reward: est(&runs, &|r| stats(r).final_reward),
                    eval_reward: est(&runs, &|r| r.eval.avg_reward),
                    red_lights: est(&runs, &|r| r.eval.red_lights as f64),
                    signal_entries: est(&runs, &|r| r.eval.signal_entries as f64),
                    states_visited: est(&runs, &|r| r.states_visited as f64),
                    eval_states: est(&runs, &|r| r.eval_states as f64),
                    auc: est(&runs, &|r| stats(r).auc),
                    to_criterion: est(&runs, &|r| {
                        episodes_to(r, criterion).map_or(n(r), |e| e as f64)
                    }),
                    reached: runs
                        .iter()
                        .filter(|r| episodes_to(r, criterion).is_some())
                        .count(),
                    cells_per_step: est(&runs, &tail),
                    spec,
                    runs,
                }
            })
            .collect();
        Bottleneck {
            options,
            plan,
            arms,
            criterion,
        }
    }

    /// The main arms (every k of the plan at the configuration's attention reward), by k.
    fn main_arms(&self) -> Vec<(usize, &ArmSummary)> {
        let mut out: Vec<(usize, &ArmSummary)> = self
            .arms
            .iter()
            .filter(|a| a.spec.attention_reward == self.options.base.attention_reward)
            .filter_map(|a| match a.spec.sight.kind() {
                SightKind::Bounded(k) if self.plan.ks.contains(&k) => Some((k, a)),
                _ => None,
            })
            .collect();
        out.sort_by_key(|(k, _)| *k);
        out
    }

    fn oracle(&self) -> Option<&ArmSummary> {
        self.arms.iter().find(|a| !a.spec.sight.chooses())
    }

    fn head() -> Vec<String> {
        [
            "sight",
            "attention reward",
            "seeds",
            "final reward",
            "eval reward",
            "eval red lights",
            "light entries",
            "states visited",
            "eval states",
            "cells/step",
            "episodes to criterion",
            "reached",
            "mean reward (AUC)",
        ]
        .map(String::from)
        .to_vec()
    }

    /// One row per arm, intervals as `mean ± half-width`.
    pub fn rows(&self) -> Vec<Vec<String>> {
        self.arms
            .iter()
            .map(|a| {
                let cost = if a.spec.sight.chooses() {
                    format!("{}", a.spec.attention_reward)
                } else {
                    "–".into()
                };
                vec![
                    a.spec.sight.name(),
                    cost,
                    a.runs.len().to_string(),
                    a.final_reward.to_string(),
                    a.eval_reward.to_string(),
                    whole(a.red_lights),
                    whole(a.signal_entries),
                    whole(a.states_visited),
                    whole(a.eval_states),
                    format!("{:.2}", a.cells_per_step.mean),
                    whole(a.to_criterion),
                    format!("{}/{}", a.reached, a.runs.len()),
                    a.auc.to_string(),
                ]
            })
            .collect()
    }

    /// The table for the terminal, and the criterion it uses.
    pub fn terminal(&self) -> String {
        format!(
            "{}\ncriterion: the first episode whose {MA_WINDOW}-episode average reward reaches {:.3} ({}% of the best k's final reward); runs that never do count their {} episodes\n",
            text_table(&Bottleneck::head(), &self.rows()),
            self.criterion,
            CRITERION_FRACTION * 100.0,
            self.options.base.episodes
        )
    }

    /// `bottleneck.csv`: one row per arm, every measure's mean and 95% half-width.
    pub fn csv(&self) -> String {
        let measures = [
            "final_reward",
            "eval_reward",
            "eval_red_lights",
            "eval_signal_entries",
            "states_visited",
            "eval_states",
            "cells_per_step",
            "episodes_to_criterion",
            "auc",
        ];
        let mut out = String::from("sight,k,attention_reward,seeds");
        for m in measures {
            let _ = write!(out, ",{m}_mean,{m}_ci95");
        }
        out.push_str(",reached_criterion,criterion");
        for r in ["1", "2", "3", "4-5"] {
            let _ = write!(out, ",rule{r}_motor,rule{r}_attention");
        }
        out.push('\n');
        for a in &self.arms {
            let s = &a.spec.sight;
            let _ = write!(
                out,
                "{},{},{},{}",
                s.name(),
                s.digits(),
                a.spec.attention_reward,
                a.runs.len()
            );
            for e in [
                a.final_reward,
                a.eval_reward,
                a.red_lights,
                a.signal_entries,
                a.states_visited,
                a.eval_states,
                a.cells_per_step,
                a.to_criterion,
                a.auc,
            ] {
                let _ = write!(out, ",{},{}", e.mean, e.ci95);
            }
            let _ = write!(out, ",{},{}", a.reached, self.criterion);
            // Table 2 is compared only at k = 1: fractions of seeds matching.
            let matches: Vec<[RowMatch; 4]> = a.runs.iter().filter_map(|r| r.table2).collect();
            for row in 0..4 {
                if matches.is_empty() {
                    out.push_str(",,");
                } else {
                    let frac = |f: fn(&RowMatch) -> bool| {
                        matches.iter().filter(|m| f(&m[row])).count() as f64 / matches.len() as f64
                    };
                    let _ = write!(out, ",{},{}", frac(|m| m.motor), frac(|m| m.attention));
                }
            }
            out.push('\n');
        }
        out
    }

    /// `runs.csv`: one row per run.
    pub fn runs_csv(&self) -> String {
        let mut out = String::from(
            "sight,k,attention_reward,seed,final_reward,eval_reward,eval_red_lights,eval_signal_entries,eval_off_road,states_visited,eval_states,episodes_to_criterion,auc\n",
        );
        for a in &self.arms {
            for r in &a.runs {
                let st = CurveStats::of(&curve(r));
                let _ = writeln!(
                    out,
                    "{},{},{},{},{},{},{},{},{},{},{},{},{}",
                    r.sight.name(),
                    r.sight.digits(),
                    a.spec.attention_reward,
                    r.config.seed,
                    st.final_reward,
                    r.eval.avg_reward,
                    r.eval.red_lights,
                    r.eval.signal_entries,
                    r.eval.off_road,
                    r.states_visited,
                    r.eval_states,
                    episodes_to(r, self.criterion).map_or(String::new(), |e| e.to_string()),
                    st.auc
                );
            }
        }
        out
    }

    /// The intervals of the main arms as points against k.
    fn against_k(&self, f: fn(&ArmSummary) -> Estimate) -> Vec<(f64, f64, f64)> {
        self.main_arms()
            .iter()
            .map(|(k, a)| (*k as f64, f(a).mean, f(a).ci95))
            .collect()
    }

    fn point_panels(&self) -> (Vec<PointPanel>, Vec<PointPanel>) {
        let oracle = |f: fn(&ArmSummary) -> Estimate| {
            self.oracle()
                .map(|o| vec![("oracle (every sign, no cost)".to_string(), f(o).mean)])
                .unwrap_or_default()
        };
        let series = |label: &str, points, i: usize| PointSeries {
            label: label.into(),
            points,
            color: PALETTE[i % PALETTE.len()],
        };
        let reward = vec![
            PointPanel {
                title: "reward per step against k, mean ± 95% interval over seeds".into(),
                x_label: "k (locations attended at most)".into(),
                y_label: "avg reward".into(),
                series: vec![
                    series(
                        "final (last tenth of learning)",
                        self.against_k(|a| a.final_reward),
                        0,
                    ),
                    series("greedy evaluation", self.against_k(|a| a.eval_reward), 1),
                ],
                references: oracle(|a| a.eval_reward),
            },
            PointPanel {
                title: "red lights run in greedy evaluation".into(),
                x_label: "k".into(),
                y_label: "red lights".into(),
                series: vec![series("red lights", self.against_k(|a| a.red_lights), 2)],
                references: oracle(|a| a.red_lights),
            },
        ];
        let speed = vec![
            PointPanel {
                title: format!(
                    "episodes until the {MA_WINDOW}-episode average reaches {:.3}",
                    self.criterion
                ),
                x_label: "k".into(),
                y_label: "episodes".into(),
                series: vec![series(
                    "episodes to criterion",
                    self.against_k(|a| a.to_criterion),
                    0,
                )],
                references: oracle(|a| a.to_criterion),
            },
            PointPanel {
                title: "distinct states visited while learning".into(),
                x_label: "k".into(),
                y_label: "states".into(),
                series: vec![series("states", self.against_k(|a| a.states_visited), 3)],
                references: oracle(|a| a.states_visited),
            },
        ];
        (reward, speed)
    }

    /// The sweep: eval reward and red lights against the attention reward, one series per k.
    fn sweep_panels(&self) -> Vec<PointPanel> {
        let per_k = |f: fn(&ArmSummary) -> Estimate| {
            self.plan
                .sweep_ks
                .iter()
                .enumerate()
                .map(|(i, &k)| {
                    let mut points: Vec<(f64, f64, f64)> = self
                        .arms
                        .iter()
                        .filter(|a| a.spec.sight.kind() == SightKind::Bounded(k))
                        .filter(|a| {
                            self.plan
                                .attention_rewards
                                .contains(&a.spec.attention_reward)
                        })
                        .map(|a| (a.spec.attention_reward, f(a).mean, f(a).ci95))
                        .collect();
                    points.sort_by(|a, b| a.0.total_cmp(&b.0));
                    PointSeries {
                        label: format!("k = {k}"),
                        points,
                        color: PALETTE[i % PALETTE.len()],
                    }
                })
                .collect()
        };
        vec![
            PointPanel {
                title: "greedy evaluation reward against the attention reward (per attended cell)"
                    .into(),
                x_label: "attention_reward".into(),
                y_label: "avg reward".into(),
                series: per_k(|a| a.eval_reward),
                references: vec![],
            },
            PointPanel {
                title: "red lights run in greedy evaluation".into(),
                x_label: "attention_reward".into(),
                y_label: "red lights".into(),
                series: per_k(|a| a.red_lights),
                references: vec![],
            },
            PointPanel {
                title: "cells attended per step (last tenth of learning)".into(),
                x_label: "attention_reward".into(),
                y_label: "cells/step".into(),
                series: per_k(|a| a.cells_per_step),
                references: vec![],
            },
        ]
    }

    /// Write the CSV files, the plots (PNG and SVG) and `report.md` (run folders are already written).
    pub fn write(&self) -> Result<()> {
        let out = &self.options.out;
        output::write_file(out, "bottleneck.csv", self.csv().as_bytes())?;
        output::write_file(out, "runs.csv", self.runs_csv().as_bytes())?;
        let drawn = |name: &str, r: Result<(), Box<dyn std::error::Error>>| {
            r.map_err(|e| anyhow::anyhow!("{}: cannot draw {name}: {e}", out.display()))
        };
        let (reward, speed) = self.point_panels();
        let seeds = self.options.seeds;
        drawn(
            "reward-vs-k",
            plot::write_points(
                &out.join("reward-vs-k.png"),
                &out.join("reward-vs-k.svg"),
                &format!("the bottleneck: reward against k, {seeds} seeds"),
                &reward,
            ),
        )?;
        drawn(
            "speed-vs-k",
            plot::write_points(
                &out.join("speed-vs-k.png"),
                &out.join("speed-vs-k.svg"),
                &format!("the bottleneck: learning speed against k, {seeds} seeds"),
                &speed,
            ),
        )?;
        let sweep = !self.plan.sweep_ks.is_empty();
        if sweep {
            drawn(
                "attention-reward",
                plot::write_points(
                    &out.join("attention-reward.png"),
                    &out.join("attention-reward.svg"),
                    &format!("the attention_reward sweep, {seeds} seeds"),
                    &self.sweep_panels(),
                ),
            )?;
        }
        let panel = Panel {
            title: format!("{MA_WINDOW}-episode average reward, mean ± 1 s.d. over seeds"),
            y_label: "avg reward".into(),
            series: self
                .main_arms()
                .into_iter()
                .map(|(k, a)| (format!("k = {k}"), a))
                .chain(self.oracle().map(|o| ("oracle".to_string(), o)))
                .enumerate()
                .map(|(i, (label, a))| {
                    let ma: Vec<Vec<f64>> = a
                        .runs
                        .iter()
                        .map(|r| plot::moving_average(&curve(r), MA_WINDOW))
                        .collect();
                    let b = Band::of(&ma);
                    band_series(&label, &b.mean, &b.sd, i)
                })
                .collect(),
        };
        drawn(
            "curves",
            plot::write_curves(
                &out.join("curves.png"),
                &out.join("curves.svg"),
                &format!("learning curves by k, {seeds} seeds"),
                &[panel],
            ),
        )?;
        output::write_file(out, "report.md", self.markdown(sweep).as_bytes())?;
        Ok(())
    }

    fn markdown(&self, sweep: bool) -> String {
        let b = &self.options.base;
        let mut md = format!(
            "# The bottleneck: reward and learning speed against k\n\nMap `{}`, traffic critic, {} learner, {} seeds per arm, {} episodes of {} steps, {} greedy evaluation episodes. An agent may attend any set of at most k locations per step; its state is the six occupancy digits and k sign digits (the attended cells' signs in field-of-view order, padded with 9); each attended cell costs `attention_reward`. The oracle reads every sign in view at no cost and does not choose attention. ± is a 95% confidence interval over seeds (Student's t). Red lights and light entries are totals over the evaluation episodes. Criterion: the first episode whose {MA_WINDOW}-episode average reward reaches {:.3} ({}% of the best k's final reward); runs that never do count their {} episodes.\n\n![reward against k](reward-vs-k.png)\n\n![learning speed against k](speed-vs-k.png)\n\n![learning curves](curves.png)\n\n",
            b.map,
            b.learner.name(),
            self.options.seeds,
            b.episodes,
            b.episode_steps,
            b.eval_episodes,
            self.criterion,
            CRITERION_FRACTION * 100.0,
            b.episodes
        );
        if sweep {
            md.push_str("![attention_reward sweep](attention-reward.png)\n\n");
        }
        let head = Bottleneck::head();
        let _ = writeln!(
            md,
            "| {} |\n|{}",
            head.join(" | "),
            "---|".repeat(head.len())
        );
        for r in self.rows() {
            let _ = writeln!(md, "| {} |", r.join(" | "));
        }
        md
    }
}

/// An estimate of a count, to whole numbers.
fn whole(e: Estimate) -> String {
    if e.ci95.is_finite() {
        format!("{:.0} ± {:.0}", e.mean, e.ci95)
    } else {
        format!("{:.0}", e.mean)
    }
}
