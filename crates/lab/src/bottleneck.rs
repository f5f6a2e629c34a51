//! `glance experiment bottleneck`: the bottleneck as a variable (SPEC §9).
//!
//! Every k = 0…6 of [`Sight::Cells`] under the traffic critic, the oracle
//! beside them, and a sweep of `attention_reward` at chosen k: final reward,
//! greedy evaluation, red lights, distinct states, learning speed, each with a
//! 95% interval over seeds; the shape of bounded rationality in this task.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use glance_core::action::{MAX_K, Sight};
use glance_core::config::{AttentionChoice, Config, CriticKind};
use glance_core::readout::RowMatch;
use glance_core::setup::Setup;

use crate::experiment::Options;
use crate::files::SightRun;
use crate::folder::write_file;
use crate::learners::run_sight_jobs;
use crate::pool::{Ended, Job};
use crate::stats::{CurveStats, Estimate, MA_WINDOW, moving_average};
use crate::{Result, bail};

/// The settings `bottleneck` records: what it varies.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Settings {
    /// The k of the main arms.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub ks: Vec<usize>,
    /// The k at which `attention_reward` is swept.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sweep_ks: Vec<usize>,
    /// The swept values of `attention_reward`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub attention_rewards: Vec<f64>,
}

impl Settings {
    /// The plan these settings describe.
    pub fn plan(&self) -> Plan {
        Plan {
            ks: self.ks.clone(),
            sweep_ks: self.sweep_ks.clone(),
            attention_rewards: self.attention_rewards.clone(),
        }
    }
}

/// The bottleneck's defaults, under any configuration file and flags: the
/// traffic critic (Table 2 names seven-digit states).
pub fn defaults() -> Config {
    Config {
        critic: CriticKind::Traffic,
        ..Config::default()
    }
}

/// The configuration of one run with `sight`.
pub fn with_sight(base: &Config, sight: Sight) -> Config {
    match sight {
        Sight::Cells(k) => Config {
            attention_cells: k,
            ..base.clone()
        },
        Sight::Oracle => Config {
            attention: AttentionChoice::Oracle,
            ..base.clone()
        },
    }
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
        if base.critic != CriticKind::Traffic || base.attention != AttentionChoice::Learned {
            bail!(
                "critic = \"{}\", attention = \"{}\": the bottleneck's sights are judged by the traffic critic with the agent's own attention (the rule critic's Table 2 names seven-digit states); set critic = \"traffic\" and attention = \"learned\"",
                base.critic.name(),
                base.attention
            );
        }
        for &k in self.ks.iter().chain(&self.sweep_ks) {
            let sight = Sight::cells(k).map_err(|e| crate::LabError::Refused(e.0))?;
            with_sight(base, sight).validate()?;
        }
        with_sight(base, Sight::Oracle).validate()?;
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
            let dir = match sight {
                Sight::Cells(k) => PathBuf::from(format!("k-{k}"))
                    .join(format!("attention_reward={attention_reward}")),
                Sight::Oracle => PathBuf::from("oracle"),
            };
            if !arms.iter().any(|a| a.dir == dir) {
                arms.push(ArmSpec {
                    sight,
                    attention_reward,
                    dir,
                });
            }
        };
        let cells = |k: usize| Sight::cells(k).map_err(|e| crate::LabError::Refused(e.0));
        for &k in &self.ks {
            add(cells(k)?, base.attention_reward);
        }
        add(Sight::Oracle, base.attention_reward);
        for &k in &self.sweep_ks {
            for &r in &self.attention_rewards {
                add(cells(k)?, r);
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
            let config = with_sight(
                &Config {
                    seed,
                    attention_reward: spec.attention_reward,
                    ..options.base.clone()
                },
                spec.sight,
            );
            todo.push(Job {
                setup: Setup::new(config)?,
                dir: options.out.join(&spec.dir).join(format!("seed-{seed:03}")),
            });
        }
    }
    let runs = match run_sight_jobs(&todo, &options, stop, progress)? {
        Ended::Done(runs) => runs,
        Ended::Interrupted { finished, total } => {
            return Ok(Ended::Interrupted { finished, total });
        }
    };
    Ok(Ended::Done(Bottleneck::of(options, plan, specs, runs)))
}

/// Average reward per step of each episode.
pub fn curve(run: &SightRun) -> Vec<f64> {
    run.episodes.iter().map(|m| m.avg_reward()).collect()
}

/// The first episode (1-based) whose 50-episode average reaches `level`.
pub fn episodes_to(run: &SightRun, level: f64) -> Option<usize> {
    moving_average(&curve(run), MA_WINDOW)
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
            .filter(|(s, _)| s.sight != Sight::Oracle && s.attention_reward == base_reward)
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
    pub fn main_arms(&self) -> Vec<(usize, &ArmSummary)> {
        let mut out: Vec<(usize, &ArmSummary)> = self
            .arms
            .iter()
            .filter(|a| a.spec.attention_reward == self.options.base.attention_reward)
            .filter_map(|a| match a.spec.sight {
                Sight::Cells(k) if self.plan.ks.contains(&k) => Some((k, a)),
                Sight::Cells(_) | Sight::Oracle => None,
            })
            .collect();
        out.sort_by_key(|(k, _)| *k);
        out
    }

    /// The oracle's arm.
    pub fn oracle(&self) -> Option<&ArmSummary> {
        self.arms.iter().find(|a| a.spec.sight == Sight::Oracle)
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
            let matches: Vec<&Vec<RowMatch>> =
                a.runs.iter().filter_map(|r| r.table2.as_ref()).collect();
            for row in 0..4 {
                if matches.is_empty() {
                    out.push_str(",,");
                } else {
                    let frac = |f: fn(&RowMatch) -> bool| {
                        matches.iter().filter(|m| m.get(row).is_some_and(f)).count() as f64
                            / matches.len() as f64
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
    pub fn against_k(&self, f: fn(&ArmSummary) -> Estimate) -> Vec<(f64, f64, f64)> {
        self.main_arms()
            .iter()
            .map(|(k, a)| (*k as f64, f(a).mean, f(a).ci95))
            .collect()
    }

    /// Write `bottleneck.csv` and `runs.csv` (run folders are already written).
    pub fn write(&self) -> Result<()> {
        let out = &self.options.out;
        write_file(out, "bottleneck.csv", self.csv().as_bytes())?;
        write_file(out, "runs.csv", self.runs_csv().as_bytes())?;
        Ok(())
    }
}
