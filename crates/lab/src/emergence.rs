//! `glance experiment emergence` (issue 12, item 5): when does Table 2's
//! anticipatory attention emerge from consequences alone? A grid over
//! learner × step size × episodes (and, optionally, `stop_reward`,
//! `light_flip_p` and `attention_reward`) × seeds under the traffic critic,
//! each run's greedy policy checked rule by rule against Table 2 and against
//! the exact solver's best memoryless policy, and evaluated exactly
//! ([`glance_core::solve`]) as a fraction of the solver's memoryless value.
//!
//! The solver runs once per setting of the extra axes (the learner, step size
//! and budget do not change the model); every run keeps its folder
//! (`runs/LEARNER/alpha=A/episodes=E[/KEY=V…]/seed-NNN`: `config.toml`,
//! `metrics.csv`, `qtable.json` with the decision statistics,
//! `evaluation.csv`), so `--resume` reads finished runs back and continues the
//! others, to the same bytes.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use glance_core::config::{AlphaSchedule, AttentionChoice, Config, CriticKind, LearnerKind};
use glance_core::critic::{Rule, table2};
use glance_core::readout::check_rules;
use glance_core::setup::Setup;
use glance_core::solve::{Model, Solution, greedy_policy, solve};
use glance_core::trainer::RunResult;
use glance_world::Action;
use rayon::prelude::*;

use crate::experiment::Options;
use crate::files::RunFiles;
use crate::folder::write_file;
use crate::pool::{Ended, pool};
use crate::session::{Finished, Outcome, SessionOptions, run_in_dir};
use crate::stats::final_reward;
use crate::{Context, LabError, Result, bail};

/// The learners of the grid, in the order tables list them.
pub const LEARNERS: [LearnerKind; 5] = [
    LearnerKind::QLearning,
    LearnerKind::DoubleQ,
    LearnerKind::QLambda,
    LearnerKind::DynaQ,
    LearnerKind::PrioritizedSweeping,
];

/// The default step sizes (constant α).
pub const DEFAULT_ALPHAS: [&str; 4] = ["0.3", "0.1", "0.03", "0.01"];

/// The default budgets (learning episodes of 100 steps).
pub const DEFAULT_EPISODES: [usize; 2] = [2000, 5000];

/// The default seeds per cell of the grid.
pub const DEFAULT_SEEDS: usize = 10;

/// A share of the solver's memoryless value that counts as reaching it (issue 12, item 6).
pub const VALUE_TARGET: f64 = 0.95;

/// A share of seeds that counts as "on nearly every seed" (item 6: ≥ 9 of 10).
pub const SEED_TARGET: f64 = 0.9;

/// The settings `emergence` records: its grid.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Settings {
    /// Learner names (`q-learning`, `double-q`, `q-lambda`, `dyna-q`, `prioritized-sweeping`, `monte-carlo`, `asymmetric`, …).
    pub learners: Vec<String>,
    /// Step sizes: a number is a constant α; `1/n^W` is the per-pair schedule with ω = W.
    pub alphas: Vec<String>,
    /// Learning episodes.
    pub episodes: Vec<usize>,
    /// Extra axis: `stop_reward` values (none: the configuration's).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stop_rewards: Vec<f64>,
    /// Extra axis: `light_flip_p` values.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub light_flip_ps: Vec<f64>,
    /// Extra axis: `attention_reward` values.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub attention_rewards: Vec<f64>,
}

impl Default for Settings {
    fn default() -> Settings {
        Settings {
            learners: LEARNERS.iter().map(|l| l.name().to_string()).collect(),
            alphas: DEFAULT_ALPHAS.iter().map(|a| a.to_string()).collect(),
            episodes: DEFAULT_EPISODES.to_vec(),
            stop_rewards: Vec::new(),
            light_flip_ps: Vec::new(),
            attention_rewards: Vec::new(),
        }
    }
}

/// The experiment's defaults under any configuration file and flags: map
/// `c`, the traffic critic, and decision statistics on (so that every run
/// says whether its greedy choices are decided).
pub fn defaults() -> Config {
    Config {
        map: "c".into(),
        critic: CriticKind::Traffic,
        decision_stats: true,
        ..Config::default()
    }
}

/// One step size of the grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StepSize {
    /// `alpha_schedule = "constant"`, `alpha` = this.
    Constant(f64),
    /// `alpha_schedule = "per-pair"`, `omega` = this.
    PerPair(f64),
}

impl StepSize {
    /// Read `0.1` (constant) or `1/n^0.8` (per pair).
    pub fn parse(text: &str) -> Result<StepSize> {
        let t = text.trim();
        let bad = || {
            LabError::Refused(format!(
                "--alphas: `{text}` is not a step size; give a number in (0, 1] (a constant α) or 1/n^W with W in (0.5, 1] (the per-pair schedule α = 1/n^ω)"
            ))
        };
        if let Some(w) = t.strip_prefix("1/n^") {
            let w: f64 = w.parse().map_err(|_| bad())?;
            if !(w > 0.5 && w <= 1.0) {
                return Err(bad());
            }
            return Ok(StepSize::PerPair(w));
        }
        let a: f64 = t.parse().map_err(|_| bad())?;
        if !(a > 0.0 && a <= 1.0) {
            return Err(bad());
        }
        Ok(StepSize::Constant(a))
    }

    /// How tables and files name it: `0.1` or `1/n^0.8`.
    pub fn name(self) -> String {
        match self {
            StepSize::Constant(a) => format!("{a}"),
            StepSize::PerPair(w) => format!("1/n^{w}"),
        }
    }

    /// Its folder name (no slash).
    fn dir(self) -> String {
        match self {
            StepSize::Constant(a) => format!("alpha={a}"),
            StepSize::PerPair(w) => format!("alpha=per-pair-{w}"),
        }
    }

    /// `config` with this step size.
    pub fn apply(self, config: &mut Config) {
        match self {
            StepSize::Constant(a) => {
                config.alpha_schedule = AlphaSchedule::Constant;
                config.alpha = a;
            }
            StepSize::PerPair(w) => {
                config.alpha_schedule = AlphaSchedule::PerPair;
                config.omega = w;
            }
        }
    }
}

/// One setting of the extra axes (`None`: the configuration's value; the axis is not swept).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Extra {
    pub stop_reward: Option<f64>,
    pub light_flip_p: Option<f64>,
    pub attention_reward: Option<f64>,
}

impl Extra {
    /// `config` with this setting.
    pub fn apply(self, config: &mut Config) {
        if let Some(v) = self.stop_reward {
            config.stop_reward = v;
        }
        if let Some(v) = self.light_flip_p {
            config.light_flip_p = Some(v);
        }
        if let Some(v) = self.attention_reward {
            config.attention_reward = v;
        }
    }

    /// The swept keys with their values, in column order.
    pub fn pairs(self) -> Vec<(&'static str, f64)> {
        [
            ("stop_reward", self.stop_reward),
            ("light_flip_p", self.light_flip_p),
            ("attention_reward", self.attention_reward),
        ]
        .into_iter()
        .filter_map(|(k, v)| v.map(|v| (k, v)))
        .collect()
    }

    /// `key=value, …` (empty without extra axes).
    pub fn label(self) -> String {
        self.pairs()
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// One cell of the grid (run on every seed).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cell {
    pub learner: LearnerKind,
    pub step: StepSize,
    pub episodes: usize,
    /// Index into [`Plan::extras`].
    pub extra: usize,
}

/// The grid, checked.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    pub learners: Vec<LearnerKind>,
    pub steps: Vec<StepSize>,
    pub episodes: Vec<usize>,
    /// Every setting of the extra axes (one, all `None`, when none is swept).
    pub extras: Vec<Extra>,
    /// Which extra axes are swept: stop_reward, light_flip_p, attention_reward.
    pub swept: [bool; 3],
}

fn learner_of(name: &str) -> Result<LearnerKind> {
    let all: Vec<LearnerKind> = LearnerKind::ALL
        .into_iter()
        .chain(LearnerKind::MODEL_BASED)
        .chain(LearnerKind::EPISODIC)
        .chain(LearnerKind::PRIVILEGED)
        .collect();
    all.iter()
        .copied()
        .find(|l| l.name() == name.trim())
        .ok_or_else(|| {
            let names: Vec<&str> = all.iter().map(|l| l.name()).collect();
            LabError::Refused(format!(
                "--learners: unknown learner `{name}`; give some of {}",
                names.join(", ")
            ))
        })
}

fn distinct<T: PartialEq + Copy>(xs: &[T]) -> Vec<T> {
    let mut out: Vec<T> = Vec::new();
    for &x in xs {
        if !out.contains(&x) {
            out.push(x);
        }
    }
    out
}

impl Settings {
    /// The grid these settings name, checked against `base` (every run's
    /// configuration validated, the map solvable) before anything is written.
    pub fn plan(&self, base: &Config) -> Result<Plan> {
        if self.learners.is_empty() {
            bail!("--learners: give at least one learner");
        }
        if self.alphas.is_empty() {
            bail!("--alphas: give at least one step size");
        }
        if self.episodes.is_empty() {
            bail!("--episodes: give at least one budget");
        }
        let learners = distinct(
            &self
                .learners
                .iter()
                .map(|l| learner_of(l))
                .collect::<Result<Vec<_>>>()?,
        );
        let steps = distinct(
            &self
                .alphas
                .iter()
                .map(|a| StepSize::parse(a))
                .collect::<Result<Vec<_>>>()?,
        );
        let episodes = distinct(&self.episodes);
        for &e in &episodes {
            if e == 0 {
                bail!("--episodes: 0; every budget needs at least one episode");
            }
            glance_core::limits::count("--episodes", e, glance_core::limits::MAX_EPISODES)?;
        }
        for (flag, xs) in [
            ("--stop-rewards", &self.stop_rewards),
            ("--light-flip-ps", &self.light_flip_ps),
            ("--attention-rewards", &self.attention_rewards),
        ] {
            if let Some(v) = xs.iter().find(|v| !v.is_finite()) {
                bail!("{flag}: {v} is not a finite number");
            }
        }
        if let Some(p) = self
            .light_flip_ps
            .iter()
            .find(|p| !(0.0..=1.0).contains(*p))
        {
            bail!("--light-flip-ps: {p} is outside [0, 1]");
        }
        if base.critic != CriticKind::Traffic || base.attention != AttentionChoice::Learned {
            bail!(
                "critic = \"{}\", attention = \"{}\": the emergence grid asks what emerges from consequences alone, with the agent's own attention; set critic = \"traffic\" and attention = \"learned\"",
                base.critic.name(),
                base.attention
            );
        }
        let axis = |xs: &[f64]| -> Vec<Option<f64>> {
            if xs.is_empty() {
                vec![None]
            } else {
                distinct(xs).into_iter().map(Some).collect()
            }
        };
        let mut extras = Vec::new();
        for s in axis(&self.stop_rewards) {
            for p in axis(&self.light_flip_ps) {
                for r in axis(&self.attention_rewards) {
                    extras.push(Extra {
                        stop_reward: s,
                        light_flip_p: p,
                        attention_reward: r,
                    });
                }
            }
        }
        let plan = Plan {
            learners,
            steps,
            episodes,
            extras,
            swept: [
                !self.stop_rewards.is_empty(),
                !self.light_flip_ps.is_empty(),
                !self.attention_rewards.is_empty(),
            ],
        };
        for cell in plan.cells() {
            plan.config(base, cell, base.seed).validate()?;
        }
        Ok(plan)
    }
}

impl Plan {
    /// Every cell, learner first, then step size, budget, extra setting.
    pub fn cells(&self) -> Vec<Cell> {
        let mut out = Vec::new();
        for &learner in &self.learners {
            for &step in &self.steps {
                for &episodes in &self.episodes {
                    for extra in 0..self.extras.len() {
                        out.push(Cell {
                            learner,
                            step,
                            episodes,
                            extra,
                        });
                    }
                }
            }
        }
        out
    }

    /// The configuration of one run.
    pub fn config(&self, base: &Config, cell: Cell, seed: u64) -> Config {
        let mut c = base.clone();
        c.learner = cell.learner;
        cell.step.apply(&mut c);
        c.episodes = cell.episodes;
        self.extras[cell.extra].apply(&mut c);
        c.seed = seed;
        c
    }

    /// The folder of one run, below the experiment's.
    pub fn dir(&self, cell: Cell, seed: u64) -> PathBuf {
        let mut d = PathBuf::from("runs")
            .join(cell.learner.name())
            .join(cell.step.dir())
            .join(format!("episodes={}", cell.episodes));
        for (k, v) in self.extras[cell.extra].pairs() {
            d = d.join(format!("{k}={v}"));
        }
        d.join(format!("seed-{seed:03}"))
    }

    /// Learning episodes of the whole grid over `seeds` seeds.
    pub fn total_episodes(&self, seeds: usize) -> u64 {
        let per_seed: usize = self.cells().iter().map(|c| c.episodes).sum();
        (per_seed * seeds) as u64
    }

    /// The names of the swept extra axes, in column order.
    pub fn extra_columns(&self) -> Vec<&'static str> {
        ["stop_reward", "light_flip_p", "attention_reward"]
            .into_iter()
            .zip(self.swept)
            .filter_map(|(k, s)| s.then_some(k))
            .collect()
    }
}

/// The solver's answer for one setting of the extra axes.
#[derive(Clone, Debug)]
pub struct Truth {
    pub extra: Extra,
    pub solution: Solution,
    model: Model,
}

/// What one rule state of one run shows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RuleCheck {
    /// Greedy motor = Table 2's.
    pub motor: bool,
    /// Greedy attention = Table 2's.
    pub attention: bool,
    /// Greedy action (motor and attention) = the solver's memoryless action.
    pub solver: bool,
    /// The greedy choice is decided (`None`: the learner kept no statistics).
    pub decided: Option<bool>,
}

/// One run of the grid, as `emergence.csv` has it.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub cell: Cell,
    pub seed: u64,
    /// Per Table 2 row.
    pub rules: Vec<RuleCheck>,
    pub eval_episodes: usize,
    pub eval_red_lights: u64,
    pub eval_reward: f64,
    /// Average reward per step over the last tenth of learning.
    pub final_reward: f64,
    /// The greedy policy's exact discounted value and reward per step.
    pub exact_discounted: f64,
    pub exact_reward_per_step: f64,
    /// Exact expected red lights per episode.
    pub exact_red_lights: f64,
    /// `exact_discounted` / the solver's memoryless value.
    pub fraction_of_memoryless: f64,
}

impl Row {
    /// Every Table 2 state's greedy action is the solver's and is decided.
    pub fn all_rules_solved(&self) -> bool {
        self.rules
            .iter()
            .all(|r| r.solver && r.decided == Some(true))
    }

    /// No red light in the greedy evaluation.
    pub fn no_red(&self) -> bool {
        self.eval_red_lights == 0
    }

    /// At least [`VALUE_TARGET`] of the memoryless value.
    pub fn reaches_value(&self) -> bool {
        self.fraction_of_memoryless >= VALUE_TARGET
    }

    /// All three of item 6's conditions on this seed.
    pub fn target(&self) -> bool {
        self.all_rules_solved() && self.no_red() && self.reaches_value()
    }
}

/// One cell of the grid over its seeds.
#[derive(Clone, Debug, PartialEq)]
pub struct CellSummary {
    pub cell: Cell,
    pub seeds: usize,
    /// Per Table 2 row: fractions of seeds with motor, attention, solver's action, decided.
    pub rules: Vec<[f64; 4]>,
    pub no_red: f64,
    pub reaches_value: f64,
    pub all_rules_solved: f64,
    pub target: f64,
    pub fraction_mean: f64,
    pub fraction_min: f64,
    pub eval_reward_mean: f64,
}

impl CellSummary {
    /// Item 6's target: on ≥ 90% of seeds every Table 2 state matches the
    /// solver and is decided, no red light, and ≥ 95% of the memoryless value.
    pub fn meets_target(&self) -> bool {
        self.all_rules_solved >= SEED_TARGET - 1e-12
            && self.no_red >= SEED_TARGET - 1e-12
            && self.reaches_value >= SEED_TARGET - 1e-12
    }

    fn of(cell: Cell, rows: &[&Row]) -> CellSummary {
        let n = rows.len().max(1) as f64;
        let frac = |f: &dyn Fn(&Row) -> bool| rows.iter().filter(|r| f(r)).count() as f64 / n;
        let n_rules = rows.first().map_or(0, |r| r.rules.len());
        let rules = (0..n_rules)
            .map(|i| {
                [
                    frac(&|r| r.rules[i].motor),
                    frac(&|r| r.rules[i].attention),
                    frac(&|r| r.rules[i].solver),
                    frac(&|r| r.rules[i].decided == Some(true)),
                ]
            })
            .collect();
        let fractions: Vec<f64> = rows.iter().map(|r| r.fraction_of_memoryless).collect();
        CellSummary {
            cell,
            seeds: rows.len(),
            rules,
            no_red: frac(&Row::no_red),
            reaches_value: frac(&Row::reaches_value),
            all_rules_solved: frac(&Row::all_rules_solved),
            target: frac(&Row::target),
            fraction_mean: fractions.iter().sum::<f64>() / n,
            fraction_min: fractions.iter().copied().fold(f64::INFINITY, f64::min),
            eval_reward_mean: rows.iter().map(|r| r.eval_reward).sum::<f64>() / n,
        }
    }
}

/// The whole experiment.
#[derive(Clone, Debug)]
pub struct Emergence {
    pub options: Options,
    pub plan: Plan,
    /// Table 2's rows (the rule columns, in order).
    pub rules: Vec<Rule>,
    /// The solver's answer per extra setting (in [`Plan::extras`] order).
    pub truths: Vec<Truth>,
    /// Every run, cell by cell (in [`Plan::cells`] order), seed by seed.
    pub rows: Vec<Row>,
    /// Every cell over its seeds, in [`Plan::cells`] order.
    pub cells: Vec<CellSummary>,
}

/// Solve the model of every extra setting (in parallel on `jobs` threads).
pub fn truths(base: &Config, plan: &Plan, jobs: Option<usize>) -> Result<Vec<Truth>> {
    let made: Vec<Result<Truth>> = pool(jobs)?.install(|| {
        plan.extras
            .par_iter()
            .map(|&extra| {
                let mut c = base.clone();
                extra.apply(&mut c);
                let setup = Setup::new(c)?;
                let model =
                    Model::of_setup(&setup).map_err(|e| LabError::Refused(e.to_string()))?;
                let solution = solve(&model);
                Ok(Truth {
                    extra,
                    solution,
                    model,
                })
            })
            .collect()
    });
    made.into_iter().collect()
}

/// What one finished run shows against the solver.
fn row_of(
    run: &RunResult,
    cell: Cell,
    truth: &Truth,
    rules: &[Rule],
    dir: &std::path::Path,
) -> Result<Row> {
    let policy = greedy_policy(&run.q).with_context(|| {
        format!(
            "{}: the Q-table is not over the paper's states and actions",
            dir.display()
        )
    })?;
    let matches = check_rules(rules, &run.q).map_err(|e| LabError::Refused(e.to_string()))?;
    let best = &truth.solution.memoryless;
    let checks = rules
        .iter()
        .zip(matches)
        .map(|(rule, m)| RuleCheck {
            motor: m.motor,
            attention: m.attention,
            solver: m.visited && policy[rule.state] == best.policy[rule.state],
            decided: if run.decisions.is_empty() {
                None
            } else {
                Some(
                    run.decisions
                        .get(rule.state)
                        .copied()
                        .flatten()
                        .is_some_and(|d| d.decided),
                )
            },
        })
        .collect();
    let value = truth.model.evaluate(&policy);
    Ok(Row {
        cell,
        seed: run.config.seed,
        rules: checks,
        eval_episodes: run.eval.episodes,
        eval_red_lights: run.eval.red_lights,
        eval_reward: run.eval.avg_reward,
        final_reward: final_reward(run),
        exact_discounted: value.discounted,
        exact_reward_per_step: value.reward_per_step,
        exact_red_lights: value.red_lights,
        fraction_of_memoryless: value.discounted / best.value.discounted,
    })
}

/// Run `glance experiment emergence`: solve every extra setting, then every
/// cell × seed in parallel (resumed when `options.resume`), each run checked
/// against the solver as soon as it ends.
pub fn emergence(
    options: Options,
    plan: Plan,
    stop: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Ended<Emergence>> {
    let truths = truths(&options.base, &plan, options.jobs)?;
    let rules = table2();
    let mut todo = Vec::new();
    for cell in plan.cells() {
        for i in 0..options.seeds as u64 {
            let seed = options.base.seed.wrapping_add(i);
            let setup = Setup::new(plan.config(&options.base, cell, seed))?;
            todo.push((cell, setup, options.out.join(plan.dir(cell, seed))));
        }
    }
    let session = SessionOptions {
        resume: options.resume,
        files: RunFiles::Table,
        ..SessionOptions::default()
    };
    let outcomes: Vec<Result<Option<Row>>> = pool(options.jobs)?.install(|| {
        todo.par_iter()
            .map(
                |(cell, setup, dir)| match run_in_dir(setup, dir, session, stop, progress)? {
                    Outcome::Finished(f) => {
                        let run = match f {
                            Finished::Trained(r) | Finished::Read(r) => r,
                            Finished::ReadSight(_) => {
                                bail!("{}: holds a sight run, not a Q-table run", dir.display())
                            }
                        };
                        row_of(&run, *cell, &truths[cell.extra], &rules, dir).map(Some)
                    }
                    Outcome::Interrupted { .. } => Ok(None),
                },
            )
            .collect()
    });
    let total = outcomes.len();
    let mut rows = Vec::with_capacity(total);
    for o in outcomes {
        if let Some(r) = o? {
            rows.push(r);
        }
    }
    if rows.len() < total {
        return Ok(Ended::Interrupted {
            finished: rows.len(),
            total,
        });
    }
    let cells = plan
        .cells()
        .into_iter()
        .enumerate()
        .map(|(i, cell)| {
            let of: Vec<&Row> = rows[i * options.seeds..(i + 1) * options.seeds]
                .iter()
                .collect();
            CellSummary::of(cell, &of)
        })
        .collect();
    Ok(Ended::Done(Emergence {
        options,
        plan,
        rules,
        truths,
        rows,
        cells,
    }))
}

/// A rule's label as a column name: ASCII (`4–5` → `4-5`).
pub fn column_label(rule: &Rule) -> String {
    rule.label.replace('–', "-")
}

fn bit(b: bool) -> u8 {
    u8::from(b)
}

impl Emergence {
    fn cell_columns(&self) -> String {
        let mut out = String::from("learner,alpha,episodes");
        for k in self.plan.extra_columns() {
            let _ = write!(out, ",{k}");
        }
        out
    }

    fn cell_fields(&self, cell: Cell) -> String {
        let mut out = format!(
            "{},{},{}",
            cell.learner.name(),
            cell.step.name(),
            cell.episodes
        );
        let e = self.plan.extras[cell.extra];
        for (on, v) in
            self.plan
                .swept
                .iter()
                .zip([e.stop_reward, e.light_flip_p, e.attention_reward])
        {
            if *on {
                let _ = write!(out, ",{}", v.unwrap_or_default());
            }
        }
        out
    }

    /// The four columns of each Table 2 rule, as both CSV files name them.
    fn rule_columns(&self) -> String {
        let mut out = String::new();
        for r in &self.rules {
            let l = column_label(r);
            let _ = write!(
                out,
                ",rule{l}_motor,rule{l}_attention,rule{l}_solver,rule{l}_decided"
            );
        }
        out
    }

    /// `emergence.csv`: one row per cell and seed.
    pub fn csv(&self) -> String {
        let mut out = self.cell_columns();
        out.push_str(",seed");
        out.push_str(&self.rule_columns());
        out.push_str(",all_rules_solver_decided,eval_episodes,eval_red_lights,no_red_light,eval_reward,final_reward,exact_discounted,exact_reward_per_step,exact_red_lights,memoryless_discounted,fraction_of_memoryless,reaches_95\n");
        for row in &self.rows {
            out.push_str(&self.cell_fields(row.cell));
            let _ = write!(out, ",{}", row.seed);
            for c in &row.rules {
                let _ = write!(
                    out,
                    ",{},{},{},{}",
                    bit(c.motor),
                    bit(c.attention),
                    bit(c.solver),
                    c.decided.map_or(String::new(), |d| bit(d).to_string())
                );
            }
            let _ = writeln!(
                out,
                ",{},{},{},{},{},{},{},{},{},{},{},{}",
                bit(row.all_rules_solved()),
                row.eval_episodes,
                row.eval_red_lights,
                bit(row.no_red()),
                row.eval_reward,
                row.final_reward,
                row.exact_discounted,
                row.exact_reward_per_step,
                row.exact_red_lights,
                self.truths[row.cell.extra]
                    .solution
                    .memoryless
                    .value
                    .discounted,
                row.fraction_of_memoryless,
                bit(row.reaches_value()),
            );
        }
        out
    }

    /// `summary.csv`: one row per cell, fractions of its seeds.
    pub fn summary_csv(&self) -> String {
        let mut out = self.cell_columns();
        out.push_str(",seeds");
        out.push_str(&self.rule_columns());
        out.push_str(",all_rules_solver_decided,no_red_light,reaches_95,target,fraction_of_memoryless_mean,fraction_of_memoryless_min,eval_reward_mean,meets_item6\n");
        for c in &self.cells {
            out.push_str(&self.cell_fields(c.cell));
            let _ = write!(out, ",{}", c.seeds);
            for r in &c.rules {
                let _ = write!(out, ",{},{},{},{}", r[0], r[1], r[2], r[3]);
            }
            let _ = writeln!(
                out,
                ",{},{},{},{},{},{},{},{}",
                c.all_rules_solved,
                c.no_red,
                c.reaches_value,
                c.target,
                c.fraction_mean,
                c.fraction_min,
                c.eval_reward_mean,
                bit(c.meets_target())
            );
        }
        out
    }

    /// `solver.csv`: the solver's values per extra setting, and its memoryless
    /// action in each Table 2 state.
    pub fn solver_csv(&self) -> String {
        let mut out = String::new();
        for k in self.plan.extra_columns() {
            let _ = write!(out, "{k},");
        }
        out.push_str("chain_states,full_information_discounted,memoryless_discounted,memoryless_reward_per_step,memoryless_red_lights,table2_discounted,table2_reward_per_step");
        for r in &self.rules {
            let _ = write!(out, ",memoryless_rule{}", column_label(r));
        }
        out.push('\n');
        for t in &self.truths {
            for (on, v) in self.plan.swept.iter().zip([
                t.extra.stop_reward,
                t.extra.light_flip_p,
                t.extra.attention_reward,
            ]) {
                if *on {
                    let _ = write!(out, "{},", v.unwrap_or_default());
                }
            }
            let s = &t.solution;
            let _ = write!(
                out,
                "{},{},{},{},{},{},{}",
                s.chain_states,
                s.full_information.discounted,
                s.memoryless.value.discounted,
                s.memoryless.value.reward_per_step,
                s.memoryless.value.red_lights,
                s.table2.value.discounted,
                s.table2.value.reward_per_step
            );
            for r in &self.rules {
                let a = Action::from_index(s.memoryless.policy[r.state] as usize)
                    .map_or("?".to_string(), |a| a.to_string());
                let _ = write!(out, ",{a}");
            }
            out.push('\n');
        }
        out
    }

    /// The cell of `learner`, `step`, `episodes`, `extra`.
    pub fn cell(
        &self,
        learner: LearnerKind,
        step: StepSize,
        episodes: usize,
        extra: usize,
    ) -> Option<&CellSummary> {
        self.cells.iter().find(|c| {
            c.cell.learner == learner
                && c.cell.step == step
                && c.cell.episodes == episodes
                && c.cell.extra == extra
        })
    }

    /// The first finished run's folder, relative to the experiment's.
    pub fn first_run(&self) -> Option<PathBuf> {
        let cell = *self.plan.cells().first()?;
        Some(self.plan.dir(cell, self.options.base.seed))
    }

    /// Write `emergence.csv`, `summary.csv` and `solver.csv` (the run folders are written).
    pub fn write(&self) -> Result<()> {
        let out = &self.options.out;
        write_file(out, "emergence.csv", self.csv().as_bytes())?;
        write_file(out, "summary.csv", self.summary_csv().as_bytes())?;
        write_file(out, "solver.csv", self.solver_csv().as_bytes())?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_sizes_parse_and_refuse() {
        assert_eq!(StepSize::parse("0.1").unwrap(), StepSize::Constant(0.1));
        assert_eq!(StepSize::parse("1/n^0.8").unwrap(), StepSize::PerPair(0.8));
        assert_eq!(StepSize::parse("1/n^0.8").unwrap().name(), "1/n^0.8");
        for bad in ["0", "1.5", "x", "1/n^0.4", "1/n^2", "-0.1"] {
            let e = StepSize::parse(bad).unwrap_err().to_string();
            assert!(e.contains("--alphas") && e.contains(bad), "{e}");
        }
    }

    #[test]
    fn the_plan_names_every_cell_once_and_refuses_bad_axes() {
        let base = defaults();
        let s = Settings {
            learners: vec!["q-learning".into(), "dyna-q".into(), "q-learning".into()],
            alphas: vec!["0.1".into(), "1/n^0.8".into()],
            episodes: vec![10, 20],
            light_flip_ps: vec![0.1, 0.2],
            ..Settings::default()
        };
        let plan = s.plan(&base).unwrap();
        assert_eq!(plan.cells().len(), 2 * 2 * 2 * 2);
        assert_eq!(plan.extra_columns(), ["light_flip_p"]);
        assert_eq!(plan.total_episodes(3), 3 * 2 * 2 * 2 * 30);
        let c = plan.cells()[1];
        assert_eq!(
            plan.dir(c, 7),
            PathBuf::from("runs/q-learning/alpha=0.1/episodes=10/light_flip_p=0.2/seed-007")
        );
        let cfg = plan.config(&base, plan.cells()[4], 3);
        assert_eq!(cfg.alpha_schedule, AlphaSchedule::PerPair);
        assert_eq!(cfg.light_flip_p, Some(0.1));
        let bad = Settings {
            learners: vec!["sarsa-max".into()],
            ..Settings::default()
        };
        assert!(
            bad.plan(&base)
                .unwrap_err()
                .to_string()
                .contains("unknown learner `sarsa-max`")
        );
        let rules = Config {
            critic: CriticKind::Rules,
            ..base.clone()
        };
        assert!(
            Settings::default()
                .plan(&rules)
                .unwrap_err()
                .to_string()
                .contains("critic = \"rules\"")
        );
        let p = Settings {
            light_flip_ps: vec![1.5],
            ..Settings::default()
        };
        assert!(p.plan(&base).unwrap_err().to_string().contains("1.5"));
    }
}
