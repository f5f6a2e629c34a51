//! `glance experiment bottleneck`: the bottleneck as a variable (SPEC §9).
//!
//! Every k = 0…6 of [`Sight::bounded`] under the traffic critic, the oracle
//! beside them, and a sweep of `attention_reward` at chosen k: final reward,
//! greedy evaluation, red lights, distinct states, learning speed, each with a
//! 95% interval over seeds; the shape of bounded rationality in this task.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use anyhow::{Result, bail};

use crate::config::Config;
use crate::experiment::{CurveStats, Estimate, Options, band_series, text_table};
use crate::output::{self, MA_WINDOW};
use crate::plot::{self, Figure, PALETTE, Panel, PointPanel, PointSeries};
use crate::readout::RowMatch;
use crate::reproduce::{Band, Ended};
use crate::sight::{Job, MAX_K, Sight, SightKind, SightRun, check, run_jobs};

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

    /// Write the CSV files, the plots (PNG and SVG), `report.md` and `report.html` (run folders are already written).
    pub fn write(&self) -> Result<()> {
        let out = &self.options.out;
        output::write_file(out, "bottleneck.csv", self.csv().as_bytes())?;
        output::write_file(out, "runs.csv", self.runs_csv().as_bytes())?;
        let (reward, speed) = self.point_panels();
        let seeds = self.options.seeds;
        figure(
            out,
            "reward-vs-k",
            &format!("the bottleneck: reward against k, {seeds} seeds"),
            &reward,
        )?;
        figure(
            out,
            "speed-vs-k",
            &format!("the bottleneck: learning speed against k, {seeds} seeds"),
            &speed,
        )?;
        let sweep = !self.plan.sweep_ks.is_empty();
        if sweep {
            figure(
                out,
                "attention-reward",
                &format!("the attention_reward sweep, {seeds} seeds"),
                &self.sweep_panels(),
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
        figure(
            out,
            "curves",
            &format!("learning curves by k, {seeds} seeds"),
            &[panel],
        )?;
        output::write_file(out, "report.md", self.markdown(sweep).as_bytes())?;
        crate::html::write(out, None).map(|_| ())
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

/// `DIR/NAME.png` and `DIR/NAME.svg` of stacked `panels`.
fn figure<F: Figure>(dir: &Path, name: &str, title: &str, panels: &[F]) -> Result<()> {
    plot::write_stack(
        &dir.join(format!("{name}.png")),
        &dir.join(format!("{name}.svg")),
        title,
        panels,
    )
    .map_err(|e| anyhow::anyhow!("{}: cannot draw {name}: {e}", dir.display()))
}

/// An estimate of a count, to whole numbers.
fn whole(e: Estimate) -> String {
    if e.ci95.is_finite() {
        format!("{:.0} ± {:.0}", e.mean, e.ci95)
    } else {
        format!("{:.0}", e.mean)
    }
}
