//! `glance reproduce`: the paper's experiment (map `c`, α = 0.3, γ = 0.9,
//! ε-greedy) under both critics and many seeds, summarised as SPEC §7 asks.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result};
use rayon::prelude::*;

use crate::config::{Config, CriticKind};
use crate::output::{self, MA_WINDOW};
use crate::plot::{self, PALETTE, Panel, Series};
use crate::readout::{TABLE2, check_table2};
use crate::run::{RunResult, Setup};

use crate::session::{Outcome, SessionOptions, run_in_dir};
use crate::state;

/// What to run.
#[derive(Clone, Debug)]
pub struct Options {
    /// The configuration every run starts from (its critic and seed are set per run).
    pub base: Config,
    /// Seeds per critic: `base.seed`, `base.seed + 1`, ….
    pub seeds: usize,
    /// Worker threads; `None` for all cores.
    pub jobs: Option<usize>,
    /// Output folder.
    pub out: PathBuf,
    /// Read back the runs already finished in `out` and continue interrupted ones.
    pub resume: bool,
}

/// How an experiment (or a set of runs) ended.
#[derive(Clone, Debug)]
pub enum Ended<T> {
    /// Every run finished.
    Done(T),
    /// Stopped on request: `finished` of `total` runs are done; the others hold checkpoints.
    Interrupted { finished: usize, total: usize },
}

impl<T> Ended<T> {
    /// Transform what a finished experiment holds.
    pub fn map<U>(self, f: impl FnOnce(T) -> U) -> Ended<U> {
        match self {
            Ended::Done(t) => Ended::Done(f(t)),
            Ended::Interrupted { finished, total } => Ended::Interrupted { finished, total },
        }
    }
}

/// Mean and standard deviation over seeds, per episode.
#[derive(Clone, Debug, PartialEq)]
pub struct Band {
    pub mean: Vec<f64>,
    pub sd: Vec<f64>,
}

impl Band {
    /// The band of curves of equal length.
    pub fn of(curves: &[Vec<f64>]) -> Band {
        let n = curves.first().map_or(0, Vec::len);
        let k = curves.len().max(1) as f64;
        let mut mean = vec![0.0; n];
        let mut sd = vec![0.0; n];
        for i in 0..n {
            let m = curves.iter().map(|c| c[i]).sum::<f64>() / k;
            let var = curves.iter().map(|c| (c[i] - m) * (c[i] - m)).sum::<f64>() / k;
            mean[i] = m;
            sd[i] = libm::sqrt(var);
        }
        Band { mean, sd }
    }
}

/// SPEC §7's test that a learning curve rises and levels off.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveCheck {
    /// Mean over seeds and over the first tenth of the episodes.
    pub first_tenth: f64,
    /// Mean over seeds and over the last tenth.
    pub last_tenth: f64,
    /// The band over seeds: the larger standard deviation, over seeds, of the
    /// per-seed means of the first and of the last tenth.
    pub band: f64,
    /// |mean of the ninth tenth − mean of the tenth tenth|.
    pub last_two_gap: f64,
    /// Range (max − min) of the mean curve.
    pub range: f64,
}

impl CurveCheck {
    /// The last tenth is above the first by more than the band.
    pub fn rises(&self) -> bool {
        self.last_tenth - self.first_tenth > self.band
    }

    /// The last two tenths differ by less than 5% of the range.
    pub fn levels_off(&self) -> bool {
        self.last_two_gap < 0.05 * self.range
    }

    fn of(curves: &[Vec<f64>]) -> CurveCheck {
        let n = curves.first().map_or(0, Vec::len);
        let tenth = (n / 10).max(1);
        let part = |c: &[f64], from: usize, to: usize| {
            let to = to.min(c.len()).max(from + 1).min(c.len());
            let from = from.min(to.saturating_sub(1));
            c[from..to].iter().sum::<f64>() / (to - from).max(1) as f64
        };
        let sd = |xs: &[f64]| {
            let m = xs.iter().sum::<f64>() / xs.len().max(1) as f64;
            libm::sqrt(xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / xs.len().max(1) as f64)
        };
        let firsts: Vec<f64> = curves.iter().map(|c| part(c, 0, tenth)).collect();
        let lasts: Vec<f64> = curves.iter().map(|c| part(c, n - tenth, n)).collect();
        let ninths: Vec<f64> = curves
            .iter()
            .map(|c| part(c, n.saturating_sub(2 * tenth), n - tenth))
            .collect();
        let mean = |xs: &[f64]| xs.iter().sum::<f64>() / xs.len().max(1) as f64;
        let band = Band::of(curves);
        let hi = band.mean.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let lo = band.mean.iter().copied().fold(f64::INFINITY, f64::min);
        CurveCheck {
            first_tenth: mean(&firsts),
            last_tenth: mean(&lasts),
            band: sd(&firsts).max(sd(&lasts)),
            last_two_gap: (mean(&ninths) - mean(&lasts)).abs(),
            range: hi - lo,
        }
    }
}

/// Per Table 2 row: how many seeds' greedy policies match it, of how many.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RowRecovery {
    pub motor: usize,
    pub attention: usize,
    pub both: usize,
    pub seeds: usize,
}

impl RowRecovery {
    /// `count` of `seeds` as a fraction.
    pub fn fraction(&self, count: usize) -> f64 {
        count as f64 / self.seeds.max(1) as f64
    }
}

/// At least 90% of `n` (in whole numbers, so that 9 of 10 counts).
pub fn at_least_90_percent(count: usize, n: usize) -> bool {
    count * 10 >= n * 9
}

/// One critic's part of the experiment.
#[derive(Clone, Debug)]
pub struct CriticSummary {
    pub critic: CriticKind,
    pub runs: Vec<RunResult>,
    /// Average reward per step, over seeds.
    pub curve: Band,
    /// Its 50-episode moving average, over seeds.
    pub curve_ma: Band,
    pub check: CurveCheck,
    /// Per Table 2 row.
    pub recovery: [RowRecovery; 4],
    /// Seeds whose greedy policy ran no red light in evaluation.
    pub no_red_seeds: usize,
    /// Mean over seeds of red lights and off-road moves in evaluation.
    pub mean_red_lights: f64,
    pub mean_off_road: f64,
    /// Mean over seeds of entries into signalised intersections in evaluation.
    pub mean_signal_entries: f64,
    /// Mean over seeds of the evaluation's average reward per step.
    pub mean_eval_reward: f64,
}

impl CriticSummary {
    /// Summarise the runs (one per seed) of one critic.
    pub fn of(critic: CriticKind, runs: Vec<RunResult>) -> CriticSummary {
        let avg: Vec<Vec<f64>> = runs
            .iter()
            .map(|r| r.episodes.iter().map(|m| m.avg_reward()).collect())
            .collect();
        let ma: Vec<Vec<f64>> = avg
            .iter()
            .map(|c| plot::moving_average(c, MA_WINDOW))
            .collect();
        let k = runs.len().max(1) as f64;
        // Table 2 names the paper's states: only runs on them are compared.
        let paper: Vec<&RunResult> = runs.iter().filter(|r| paper_shaped(&r.q)).collect();
        let mut recovery = [RowRecovery {
            seeds: paper.len(),
            ..RowRecovery::default()
        }; 4];
        for run in paper {
            for (rec, m) in recovery.iter_mut().zip(check_table2(&run.q)) {
                rec.motor += m.motor as usize;
                rec.attention += m.attention as usize;
                rec.both += m.full() as usize;
            }
        }
        CriticSummary {
            critic,
            curve: Band::of(&avg),
            curve_ma: Band::of(&ma),
            check: CurveCheck::of(&avg),
            recovery,
            no_red_seeds: runs.iter().filter(|r| r.eval.red_lights == 0).count(),
            mean_red_lights: runs.iter().map(|r| r.eval.red_lights as f64).sum::<f64>() / k,
            mean_off_road: runs.iter().map(|r| r.eval.off_road as f64).sum::<f64>() / k,
            mean_signal_entries: runs
                .iter()
                .map(|r| r.eval.signal_entries as f64)
                .sum::<f64>()
                / k,
            mean_eval_reward: runs.iter().map(|r| r.eval.avg_reward).sum::<f64>() / k,
            runs,
        }
    }

    /// The paper's success criterion for this critic (the "done when"):
    /// rules: every row matched in ≥ 90% of seeds; traffic: every row's motor
    /// action matched, and no red light run, each in ≥ 90% of seeds.
    pub fn reproduced(&self) -> bool {
        let n = self.runs.len();
        match self.critic {
            CriticKind::Rules => self.recovery.iter().all(|r| at_least_90_percent(r.both, n)),
            CriticKind::Traffic => {
                self.recovery
                    .iter()
                    .all(|r| at_least_90_percent(r.motor, n))
                    && at_least_90_percent(self.no_red_seeds, n)
            }
        }
    }

    /// The most common greedy action of every state visited by any seed, with
    /// the fraction of seeds that agree: (state, action, agreement, seeds visiting).
    pub fn consensus_rules(&self) -> Vec<(usize, glance_world::Action, f64, usize)> {
        let mut out = Vec::new();
        for s in 0..state::N_STATES {
            let mut counts = [0usize; glance_world::Action::COUNT];
            let mut visiting = 0;
            for run in self.runs.iter().filter(|r| paper_shaped(&r.q)) {
                if run.q.state_visits(s) > 0 {
                    visiting += 1;
                    counts[run.q.greedy(s)] += 1;
                }
            }
            if visiting == 0 {
                continue;
            }
            let (best, n) = counts
                .iter()
                .enumerate()
                .fold((0, 0), |acc, (a, &n)| if n > acc.1 { (a, n) } else { acc });
            if let Some(action) = glance_world::Action::from_index(best) {
                out.push((s, action, n as f64 / visiting as f64, visiting));
            }
        }
        out.sort_by_key(|(s, ..)| state::format(*s));
        out
    }
}

/// A Q-table over the paper's 192 states × 28 actions, the only one Table 2 can be read from.
pub fn paper_shaped(q: &glance_learn::QTable) -> bool {
    q.n_states() == state::N_STATES && q.n_actions() == glance_world::Action::COUNT
}

/// The whole experiment.
#[derive(Clone, Debug)]
pub struct Reproduction {
    pub options: Options,
    pub critics: Vec<CriticSummary>,
    /// The map's own name and description (from its file).
    pub map_name: String,
    pub map_description: String,
}

/// One arm of an experiment: a configuration run over many seeds, in `out/label/seed-NNN`.
#[derive(Clone, Debug)]
pub struct Arm {
    pub label: String,
    pub config: Config,
}

/// Run every (arm, seed) pair in parallel on `jobs` threads (all cores when
/// `None`), each in its own folder under `out` (finished runs are read back and
/// checkpoints continued when `resume`); stop at the end of the current
/// episodes once `stop` is set. Seeds are `arm.config.seed`, `+ 1`, ….
/// `progress` counts episodes.
pub fn run_arms(
    arms: &[Arm],
    seeds: usize,
    jobs: Option<usize>,
    out: &Path,
    resume: bool,
    stop: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Ended<Vec<Vec<RunResult>>>> {
    let mut setups = Vec::new();
    for arm in arms {
        for i in 0..seeds {
            let config = Config {
                seed: arm.config.seed.wrapping_add(i as u64),
                ..arm.config.clone()
            };
            let dir = out
                .join(&arm.label)
                .join(format!("seed-{:03}", config.seed));
            setups.push((Setup::new(config)?, dir));
        }
    }
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(j) = jobs {
        builder = builder.num_threads(j);
    }
    let pool = builder.build().context("cannot start the worker threads")?;
    let session = SessionOptions {
        checkpoint_every: None,
        resume,
    };
    let outcomes: Vec<Result<Outcome>> = pool.install(|| {
        setups
            .par_iter()
            .map(|(setup, dir)| run_in_dir(setup, dir, session, stop, progress))
            .collect()
    });
    let total = outcomes.len();
    let mut results = Vec::new();
    for outcome in outcomes {
        if let Outcome::Finished(run) = outcome? {
            results.push(*run);
        }
    }
    if results.len() < total {
        return Ok(Ended::Interrupted {
            finished: results.len(),
            total,
        });
    }
    let mut it = results.into_iter();
    Ok(Ended::Done(
        arms.iter()
            .map(|_| it.by_ref().take(seeds).collect())
            .collect(),
    ))
}

/// The map's own name and description, for reports.
pub fn map_text(config: &Config) -> (String, String) {
    crate::run::load_map(&config.map)
        .map(|m| (m.name, m.description))
        .unwrap_or_default()
}

/// Run the paper's experiment: both critics × `options.seeds` seeds (see [`run_arms`]).
pub fn run(
    options: Options,
    stop: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Ended<Box<Reproduction>>> {
    let arms: Vec<Arm> = [CriticKind::Rules, CriticKind::Traffic]
        .into_iter()
        .map(|critic| Arm {
            label: critic.name().to_string(),
            config: Config {
                critic,
                ..options.base.clone()
            },
        })
        .collect();
    let ended = run_arms(
        &arms,
        options.seeds,
        options.jobs,
        &options.out,
        options.resume,
        stop,
        progress,
    )?;
    let (map_name, map_description) = map_text(&options.base);
    Ok(ended.map(|runs| {
        let critics = arms
            .iter()
            .zip(runs)
            .map(|(arm, runs)| CriticSummary::of(arm.config.critic, runs))
            .collect();
        Box::new(Reproduction {
            options,
            critics,
            map_name,
            map_description,
        })
    }))
}

impl Reproduction {
    /// Write the CSV summaries, the curves and the reports (the run folders
    /// are written as each run finishes).
    pub fn write(&self) -> Result<()> {
        let out = &self.options.out;
        output::write_file(out, "table2.csv", self.table2_csv().as_bytes())?;
        output::write_file(out, "runs.csv", self.runs_csv().as_bytes())?;
        output::write_file(out, "curves.csv", self.curves_csv().as_bytes())?;
        let panels = self.panels();
        plot::write_curves(
            &out.join("curves.png"),
            &out.join("curves.svg"),
            &format!(
                "map {}: mean over {} seeds, band ±1 s.d.",
                self.options.base.map, self.options.seeds
            ),
            &panels,
        )
        .map_err(|e| anyhow::anyhow!("{}: cannot draw the curves: {e}", out.display()))?;
        output::write_file(out, "report.md", crate::report::markdown(self).as_bytes())?;
        crate::html::write(out, None)?;
        Ok(())
    }

    fn panels(&self) -> Vec<Panel> {
        let series = |band: &Band, c: &CriticSummary, i: usize| Series {
            label: format!("{} critic", c.critic.name()),
            mean: band.mean.clone(),
            band: Some((
                band.mean.iter().zip(&band.sd).map(|(m, s)| m - s).collect(),
                band.mean.iter().zip(&band.sd).map(|(m, s)| m + s).collect(),
            )),
            color: PALETTE[i % PALETTE.len()],
        };
        vec![
            Panel {
                title: "Average reward per step in each episode".into(),
                y_label: "avg reward".into(),
                series: self
                    .critics
                    .iter()
                    .enumerate()
                    .map(|(i, c)| series(&c.curve, c, i))
                    .collect(),
            },
            Panel {
                title: format!("Average over a {MA_WINDOW}-episode window"),
                y_label: "avg reward".into(),
                series: self
                    .critics
                    .iter()
                    .enumerate()
                    .map(|(i, c)| series(&c.curve_ma, c, i))
                    .collect(),
            },
        ]
    }

    /// `table2.csv`: per critic and row, the fractions of seeds matching.
    pub fn table2_csv(&self) -> String {
        let mut out = String::from(
            "critic,rule,state,action,attention,motor_matched,attention_matched,both_matched\n",
        );
        for c in &self.critics {
            for (row, rec) in TABLE2.iter().zip(&c.recovery) {
                out.push_str(&format!(
                    "{},{},{},{},{},{},{},{}\n",
                    c.critic.name(),
                    row.rule,
                    row.state,
                    row.motor,
                    row.attention,
                    rec.fraction(rec.motor),
                    rec.fraction(rec.attention),
                    rec.fraction(rec.both)
                ));
            }
        }
        out
    }

    /// `runs.csv`: one row per run with its evaluation and Table 2 matches.
    pub fn runs_csv(&self) -> String {
        let mut out = String::from(
            "critic,seed,final_ma50,eval_avg_reward,eval_red_lights,eval_signal_entries,eval_off_road",
        );
        for row in TABLE2 {
            out.push_str(&format!(",rule{r}_motor,rule{r}_attention", r = row.rule));
        }
        out.push('\n');
        for c in &self.critics {
            for run in &c.runs {
                let avg: Vec<f64> = run.episodes.iter().map(|m| m.avg_reward()).collect();
                let ma = plot::moving_average(&avg, MA_WINDOW);
                out.push_str(&format!(
                    "{},{},{},{},{},{},{}",
                    c.critic.name(),
                    run.config.seed,
                    ma.last().copied().unwrap_or(0.0),
                    run.eval.avg_reward,
                    run.eval.red_lights,
                    run.eval.signal_entries,
                    run.eval.off_road
                ));
                for m in check_table2(&run.q) {
                    out.push_str(&format!(",{},{}", m.motor as u8, m.attention as u8));
                }
                out.push('\n');
            }
        }
        out
    }

    /// `curves.csv`: per critic and episode, the mean and s.d. over seeds.
    pub fn curves_csv(&self) -> String {
        let mut out =
            String::from("critic,episode,avg_reward_mean,avg_reward_sd,ma50_mean,ma50_sd\n");
        for c in &self.critics {
            for i in 0..c.curve.mean.len() {
                out.push_str(&format!(
                    "{},{},{},{},{},{}\n",
                    c.critic.name(),
                    i + 1,
                    c.curve.mean[i],
                    c.curve.sd[i],
                    c.curve_ma.mean[i],
                    c.curve_ma.sd[i]
                ));
            }
        }
        out
    }
}
