//! Sights: how much of its field of view an agent may process (SPEC §9).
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
//!
//! [`crate::bottleneck`] varies k; `glance experiment learners` runs the oracle.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result, bail};
use glance_learn::{Agent, Learner, QTable};
use glance_world::{Attention, Location, Motor, StepOutcome, World, WorldState};
use rayon::prelude::*;

use crate::config::{Config, CriticKind};
use crate::episode::{EpisodeMetrics, Mode};
use crate::output;
use crate::readout::{RowMatch, check_table2};
use crate::reproduce::{Ended, paper_shaped};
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
    Evaluation::of((0..cfg.eval_episodes).map(|_| {
        episode(
            &mut env,
            &mut learner,
            Mode::Evaluate,
            cfg.episode_steps,
            &mut unused,
            Some(&mut *seen),
        )
    }))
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
