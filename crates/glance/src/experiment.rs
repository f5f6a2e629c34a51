//! Experiments beyond the paper (SPEC §9): every learner under both critics,
//! and knowledge transfer from simple maps to complex ones (Fig. 3 caption).
//! Each run lives in its own folder, so that experiments stop and resume like
//! single runs.

use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result};
use rayon::prelude::*;

use crate::config::{Config, CriticKind, LearnerKind};
use crate::output::{self, MA_WINDOW};
use crate::plot::{self, PALETTE, Panel, Series};
use crate::readout::TABLE2;
use crate::reproduce::{Arm, Band, CriticSummary, run_arms};
use crate::run::{RunResult, Setup};
use crate::session::{Outcome, SessionOptions, run_in_dir};
use crate::visual::{AttentionMode, AttentionStats, Classifiers, VisualParams};
use crate::visual_report::{self, Budget};

/// Mean and the half-width of a 95% confidence interval (Student's t) over seeds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Estimate {
    pub mean: f64,
    pub ci95: f64,
    pub n: usize,
}

impl Estimate {
    /// The estimate of a sample.
    pub fn of(xs: &[f64]) -> Estimate {
        let n = xs.len();
        if n == 0 {
            return Estimate::default();
        }
        let mean = xs.iter().sum::<f64>() / n as f64;
        if n < 2 {
            return Estimate {
                mean,
                ci95: f64::NAN,
                n,
            };
        }
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64;
        Estimate {
            mean,
            ci95: t975(n - 1) * libm::sqrt(var / n as f64),
            n,
        }
    }
}

impl std::fmt::Display for Estimate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.ci95.is_finite() {
            write!(f, "{:.3} ± {:.3}", self.mean, self.ci95)
        } else {
            write!(f, "{:.3}", self.mean)
        }
    }
}

/// The 97.5% quantile of Student's t with `df` degrees of freedom.
fn t975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    T.get(df.wrapping_sub(1)).copied().unwrap_or(1.96)
}

pub use crate::reproduce::Ended;

/// An experiment's own settings, kept in `DIR/experiment.toml` for `--resume`.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    /// `reproduce`, `learners` or `transfer`.
    pub experiment: String,
    pub seeds: usize,
    pub seed: u64,
    /// The chain of maps (transfer).
    #[serde(default)]
    pub maps: Vec<String>,
    /// Bottleneck: the k of the main arms.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub ks: Vec<usize>,
    /// Bottleneck: the k at which `attention_reward` is swept.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sweep_ks: Vec<usize>,
    /// Bottleneck: the swept values of `attention_reward`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub attention_rewards: Vec<f64>,
    /// Learners with `--visual`: seeds and episodes of the visual arms.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub visual_seeds: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub visual_episodes: Option<usize>,
}

impl Settings {
    /// The visual arms' budget, when the learners experiment has them.
    pub fn visual_budget(&self) -> Option<Budget> {
        match (self.visual_seeds, self.visual_episodes) {
            (Some(seeds), Some(episodes)) => Some(Budget { seeds, episodes }),
            _ => None,
        }
    }

    /// The bottleneck experiment's plan.
    pub fn plan(&self) -> crate::bottleneck::Plan {
        crate::bottleneck::Plan {
            ks: self.ks.clone(),
            sweep_ks: self.sweep_ks.clone(),
            attention_rewards: self.attention_rewards.clone(),
        }
    }
}

pub use crate::reproduce::Options;

/// An experiment's defaults, under any configuration file and flags. Transfer
/// explores at a constant ε = 0.1 for 500 episodes a map, on both arms: with ε
/// falling from 1.0 on every map, exploration would drown the carried values.
/// The bottleneck runs under the traffic critic (Table 2 names seven-digit states).
pub fn defaults(experiment: &str) -> Config {
    match experiment {
        "transfer" => Config {
            episodes: 500,
            epsilon_schedule: crate::config::ScheduleKind::Constant,
            epsilon_start: 0.1,
            ..Config::default()
        },
        "bottleneck" => Config {
            critic: CriticKind::Traffic,
            ..Config::default()
        },
        _ => Config::default(),
    }
}

/// Mean average reward per step over the last tenth of a run's episodes.
pub fn final_reward(run: &RunResult) -> f64 {
    let avg: Vec<f64> = run.episodes.iter().map(|m| m.avg_reward()).collect();
    let tenth = (avg.len() / 10).max(1);
    avg[avg.len().saturating_sub(tenth)..].iter().sum::<f64>() / tenth.min(avg.len()).max(1) as f64
}

/// Every learner and attention baseline under both critics.
#[derive(Clone, Debug)]
pub struct Learners {
    pub options: Options,
    /// Per arm: its learner or baseline and its summary (critic, runs, recovery, curves).
    pub arms: Vec<(String, CriticSummary)>,
    /// The visual arms (`--visual`), when run.
    pub visual: Option<VisualArms>,
}

/// The visual arms of `experiment learners --visual`: Q-learning from rendered
/// pixels (map with distractors), with learned top-down attention and with the
/// bottom-up-only baseline, under both critics.
pub const VISUAL_ARMS: [(&str, AttentionMode); 2] = [
    ("visual-top-down", AttentionMode::TopDown),
    ("visual-bottom-up", AttentionMode::BottomUp),
];

/// The visual arms' default budget: 5 seeds × 1000 episodes per arm (four
/// arms), about 250 s of CPU: two minutes on two free cores, five on this
/// project's shared machine (a visual step costs about a thousand symbolic ones).
pub const VISUAL_BUDGET: Budget = Budget {
    seeds: 5,
    episodes: 1000,
};

/// Learning episodes the visual arms run within `budget`.
pub fn visual_episodes(budget: Budget) -> u64 {
    (2 * VISUAL_ARMS.len() * budget.seeds * budget.episodes) as u64
}

/// The visual arms as run.
#[derive(Clone, Debug)]
pub struct VisualArms {
    pub budget: Budget,
    pub params: VisualParams,
    /// Per arm: name, summary, and per run what attention did in evaluation.
    pub arms: Vec<(String, CriticSummary, Vec<AttentionStats>)>,
}

/// Run the visual arms on `options.base` (its map, steps, learning and reward
/// parameters; seeds from `options.base.seed`), each learning `budget.episodes`
/// episodes on `budget.seeds` seeds. Higher vision is trained once, from
/// `options.base.seed`. The runs keep no folders or checkpoints: a resumed
/// experiment computes them again (the same numbers: each run is determined by
/// its seed). `progress` is called after every learning episode.
pub fn visual_arms(
    options: &Options,
    budget: Budget,
    vp: VisualParams,
    stop: &AtomicBool,
    progress: &(dyn Fn() + Sync),
) -> Result<Ended<VisualArms>> {
    let classifiers = Arc::new(Classifiers::train(&vp, options.base.seed)?);
    let pool = visual_report::pool(options.jobs)?;
    let mut arms = Vec::new();
    for critic in [CriticKind::Rules, CriticKind::Traffic] {
        let setups: Vec<Setup> = (0..budget.seeds as u64)
            .map(|i| {
                Setup::new(Config {
                    critic,
                    learner: LearnerKind::QLearning,
                    attention: "learned".into(),
                    seed: options.base.seed.wrapping_add(i),
                    episodes: budget.episodes,
                    ..options.base.clone()
                })
            })
            .collect::<Result<_, _>>()?;
        for (name, mode) in VISUAL_ARMS {
            let p = VisualParams { mode, ..vp };
            let Some(runs) =
                visual_report::train_seeds(&pool, &setups, &p, &classifiers, stop, progress)?
            else {
                return Ok(Ended::Interrupted {
                    finished: 0,
                    total: 2 * VISUAL_ARMS.len() * budget.seeds,
                });
            };
            let agent = visual_report::Agent::of(name, runs);
            arms.push((
                name.to_string(),
                CriticSummary::of(critic, agent.runs),
                agent.eval_stats,
            ));
        }
    }
    Ok(Ended::Done(VisualArms {
        budget,
        params: vp,
        arms,
    }))
}

/// The attention baselines of the learners experiment: (name, `attention` key).
pub const BASELINES: [(&str, &str); 3] = [
    ("random-attention", "random"),
    ("always-FR", "FR"),
    ("always-N", "N"),
];

/// The oracle baseline of the learners experiment: Q-learning that reads every
/// sign in view (no bottleneck, see [`crate::sight`]), under the traffic
/// critic only: the rule critic's Table 2 names seven-digit states.
pub const ORACLE: &str = "oracle";

/// Arms of the learners experiment: every learner and baseline under both
/// critics, and the oracle under the traffic critic.
pub const LEARNERS_ARMS: usize = (LearnerKind::ALL.len() + BASELINES.len()) * 2 + 1;

/// Run `glance experiment learners`.
pub fn learners(
    options: Options,
    stop: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Ended<Learners>> {
    let mut arms = Vec::new();
    let mut names = Vec::new();
    for critic in [CriticKind::Rules, CriticKind::Traffic] {
        let learners =
            LearnerKind::ALL.map(|learner| (learner.name().to_string(), learner, "learned"));
        // Baselines: Q-learning whose attention is not its own.
        let baselines = BASELINES
            .map(|(name, attention)| (name.to_string(), LearnerKind::QLearning, attention));
        for (name, learner, attention) in learners.into_iter().chain(baselines) {
            arms.push(Arm {
                label: format!("{name}-{}", critic.name()),
                config: Config {
                    learner,
                    critic,
                    attention: attention.to_string(),
                    ..options.base.clone()
                },
            });
            names.push(name);
        }
    }
    let ended = run_arms(
        &arms,
        options.seeds,
        options.jobs,
        &options.out,
        options.resume,
        stop,
        progress,
    )?;
    let oracle = oracle_runs(&options, stop, progress)?;
    let (runs, oracle) = match (ended, oracle) {
        (Ended::Done(runs), Ended::Done(oracle)) => (runs, oracle),
        (a, b) => {
            let finished = match a {
                Ended::Done(_) => arms.len() * options.seeds,
                Ended::Interrupted { finished, .. } => finished,
            } + match b {
                Ended::Done(v) => v.len(),
                Ended::Interrupted { finished, .. } => finished,
            };
            return Ok(Ended::Interrupted {
                finished,
                total: (arms.len() + 1) * options.seeds,
            });
        }
    };
    let mut summaries: Vec<(String, CriticSummary)> = arms
        .iter()
        .zip(runs)
        .zip(names)
        .map(|((arm, runs), name)| (name, CriticSummary::of(arm.config.critic, runs)))
        .collect();
    // The oracle's Q-table is over its own states: its runs carry none here (see its folders' policy.csv).
    let oracle = oracle
        .into_iter()
        .map(|r| RunResult {
            q: glance_learn::QTable::new(0, r.sight.n_actions()),
            config: r.config,
            episodes: r.episodes,
            eval: r.eval,
        })
        .collect();
    summaries.push((
        ORACLE.to_string(),
        CriticSummary::of(CriticKind::Traffic, oracle),
    ));
    Ok(Ended::Done(Learners {
        options,
        arms: summaries,
        visual: None,
    }))
}

/// The oracle arm of the learners experiment: one run per seed in `oracle-traffic/seed-NNN`.
fn oracle_runs(
    options: &Options,
    stop: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Ended<Vec<crate::sight::SightRun>>> {
    use crate::sight::{Job, Sight, run_jobs};
    let jobs: Vec<Job> = (0..options.seeds as u64)
        .map(|i| {
            let config = Config {
                critic: CriticKind::Traffic,
                learner: LearnerKind::QLearning,
                attention: "learned".into(),
                seed: options.base.seed.wrapping_add(i),
                ..options.base.clone()
            };
            Job {
                dir: options
                    .out
                    .join(format!("{ORACLE}-traffic"))
                    .join(format!("seed-{:03}", config.seed)),
                config,
                sight: Sight::oracle(),
            }
        })
        .collect();
    run_jobs(&jobs, options.jobs, options.resume, stop, progress)
}

/// An arm of the learners table: name, summary, and for a visual arm (share
/// of looks whose AOI held the light, looks with a readable light in view).
type ArmView<'a> = (&'a str, &'a CriticSummary, Option<(f64, u64)>);

impl Learners {
    /// Every arm, the visual ones last: name, summary, and (visual arms) the
    /// fraction of looks with a readable light in view whose AOI held it.
    fn every_arm(&self) -> Vec<ArmView<'_>> {
        let symbolic = self.arms.iter().map(|(k, c)| (k.as_str(), c, None));
        let visual = self.visual.iter().flat_map(|v| {
            v.arms.iter().map(|(k, c, st)| {
                let looks = st.iter().map(|s| s.looks_with_light).sum();
                let aoi = visual_report::aoi_on_light(st).map(|f| (f, looks));
                (k.as_str(), c, aoi)
            })
        });
        symbolic.chain(visual).collect()
    }

    /// One row per (learner, critic): rewards with 95% intervals, evaluation,
    /// Table 2 recovery; with the visual arms, how often the AOI held the light.
    pub fn rows(&self) -> Vec<Vec<String>> {
        self.every_arm()
            .into_iter()
            .map(|(kind, c, aoi)| {
                let finals: Vec<f64> = c.runs.iter().map(final_reward).collect();
                let evals: Vec<f64> = c.runs.iter().map(|r| r.eval.avg_reward).collect();
                let reds: Vec<f64> = c.runs.iter().map(|r| r.eval.red_lights as f64).collect();
                let mut row = vec![
                    kind.to_string(),
                    c.critic.name().to_string(),
                    c.runs.len().to_string(),
                    Estimate::of(&finals).to_string(),
                    Estimate::of(&evals).to_string(),
                    Estimate::of(&reds).to_string(),
                    format!("{}/{}", c.no_red_seeds, c.runs.len()),
                    format!("{:.0}", c.mean_signal_entries),
                ];
                for rec in &c.recovery {
                    // No seed on the paper's states (the oracle): Table 2 does not apply.
                    if rec.seeds == 0 {
                        row.extend(["–".to_string(), "–".to_string()]);
                    } else {
                        row.push(format!("{}/{}", rec.motor, rec.seeds));
                        row.push(format!("{}/{}", rec.attention, rec.seeds));
                    }
                }
                if self.visual.is_some() {
                    row.push(match aoi {
                        None => "–".into(),
                        Some((_, 0)) => "no looks".into(),
                        Some((f, looks)) => format!("{:.1}% of {looks}", 100.0 * f),
                    });
                }
                row
            })
            .collect()
    }

    fn head(&self) -> Vec<String> {
        let mut h: Vec<String> = [
            "learner",
            "critic",
            "seeds",
            "final reward",
            "eval reward",
            "eval red lights",
            "seeds with no red",
            "light entries",
        ]
        .map(String::from)
        .to_vec();
        for row in TABLE2 {
            h.push(format!("rule {} motor", row.rule));
            h.push(format!("rule {} attention", row.rule));
        }
        if self.visual.is_some() {
            h.push("AOI on the light".into());
        }
        h
    }

    /// `learners.csv`: the rows with numbers split into columns a spreadsheet reads.
    pub fn csv(&self) -> String {
        let mut out = String::from(
            "learner,critic,seeds,final_reward_mean,final_reward_ci95,eval_reward_mean,eval_reward_ci95,eval_red_lights_mean,no_red_seeds,signal_entries_mean",
        );
        for row in TABLE2 {
            let _ = write!(out, ",rule{r}_motor,rule{r}_attention", r = row.rule);
        }
        if self.visual.is_some() {
            out.push_str(",aoi_on_light,looks_with_light");
        }
        out.push('\n');
        for (kind, c, aoi) in self.every_arm() {
            let finals = Estimate::of(&c.runs.iter().map(final_reward).collect::<Vec<_>>());
            let evals = Estimate::of(&c.runs.iter().map(|r| r.eval.avg_reward).collect::<Vec<_>>());
            let _ = write!(
                out,
                "{},{},{},{},{},{},{},{},{},{}",
                kind,
                c.critic.name(),
                c.runs.len(),
                finals.mean,
                finals.ci95,
                evals.mean,
                evals.ci95,
                c.mean_red_lights,
                c.no_red_seeds,
                c.mean_signal_entries
            );
            for rec in &c.recovery {
                if rec.seeds == 0 {
                    out.push_str(",,");
                } else {
                    let _ = write!(
                        out,
                        ",{},{}",
                        rec.fraction(rec.motor),
                        rec.fraction(rec.attention)
                    );
                }
            }
            if self.visual.is_some() {
                match aoi {
                    Some((f, looks)) if looks > 0 => {
                        let _ = write!(out, ",{f},{looks}");
                    }
                    Some(_) => out.push_str(",,0"),
                    None => out.push_str(",,"),
                }
            }
            out.push('\n');
        }
        out
    }

    /// The table for the terminal.
    pub fn terminal(&self) -> String {
        text_table(&self.head(), &self.rows())
    }

    /// Write `learners.csv`, the curves, `report.md` and `report.html` (run folders are already written).
    pub fn write(&self) -> Result<()> {
        let out = &self.options.out;
        output::write_file(out, "learners.csv", self.csv().as_bytes())?;
        let panels: Vec<Panel> = [CriticKind::Rules, CriticKind::Traffic]
            .into_iter()
            .map(|critic| Panel {
                title: format!(
                    "{} critic: {MA_WINDOW}-episode average reward, mean ± 1 s.d. over seeds",
                    critic.name()
                ),
                y_label: "avg reward".into(),
                series: self
                    .every_arm()
                    .into_iter()
                    .filter(|(_, c, _)| c.critic == critic)
                    .enumerate()
                    .map(|(i, (kind, c, _))| band_series(kind, &c.curve_ma.mean, &c.curve_ma.sd, i))
                    .collect(),
            })
            .collect();
        let title = format!(
            "every learner on map {}, {} seeds",
            self.options.base.map, self.options.seeds
        );
        let mut intro = format!(
            "Every learner on map `{}` under both critics, {} seeds each (α = {}, γ = {}, λ = {} for Q(λ), {} episodes of {} steps). Rewards are average reward per step: the final one over the last tenth of the episodes, the evaluation one over {} greedy episodes; ± is a 95% confidence interval over seeds (Student's t). Rule columns count the seeds whose greedy policy matches Table 2's motor action and attention. The oracle (Q-learning that reads every sign in view, with no attention to choose or pay for) runs under the traffic critic only, and its rule columns are – : Table 2 names the paper's seven-digit states, which it does not have.",
            self.options.base.map,
            self.options.seeds,
            self.options.base.alpha,
            self.options.base.gamma,
            self.options.base.lambda,
            self.options.base.episodes,
            self.options.base.episode_steps,
            self.options.base.eval_episodes
        );
        if let Some(v) = &self.visual {
            let _ = write!(
                intro,
                " The visual arms (`--visual`) are Q-learning from rendered pixels of the same map, a distractor (billboard or car) on a plain building with probability {}: `visual-top-down` biases the saliency map toward the attended location (the paper's model), `visual-bottom-up` puts the AOI at the winner of the unbiased map (its attention only says whether to look); {} seeds × {} episodes each (their own budget, so their final reward is over the last tenth of {} episodes), evaluated over the same {} greedy episodes. AOI on the light: of the greedy looks with a readable light in view (their number after “of”), the share whose AOI held it.",
                v.params.distractor_p,
                v.budget.seeds,
                v.budget.episodes,
                v.budget.episodes,
                self.options.base.eval_episodes
            );
        }
        write_reports(
            out,
            &panels,
            &title,
            "glance experiment learners",
            &intro,
            (&self.head(), &self.rows()),
        )
    }
}

/// A series with a ±1 s.d. band.
pub(crate) fn band_series(label: &str, mean: &[f64], sd: &[f64], i: usize) -> Series {
    Series {
        label: label.to_string(),
        mean: mean.to_vec(),
        band: Some((
            mean.iter().zip(sd).map(|(m, s)| m - s).collect(),
            mean.iter().zip(sd).map(|(m, s)| m + s).collect(),
        )),
        color: PALETTE[i % PALETTE.len()],
    }
}

/// A plain-text table with aligned columns (the last column unpadded).
pub fn text_table(head: &[String], rows: &[Vec<String>]) -> String {
    let widths: Vec<usize> = (0..head.len())
        .map(|i| {
            rows.iter()
                .filter_map(|r| r.get(i))
                .map(|c| c.chars().count())
                .chain([head[i].chars().count()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let line = |cells: &[String]| {
        let mut l = cells
            .iter()
            .zip(&widths)
            .map(|(c, w)| format!("{c:<w$}"))
            .collect::<Vec<_>>()
            .join("  ");
        l.truncate(l.trim_end().len());
        l
    };
    let mut out = line(head) + "\n";
    for r in rows {
        out.push_str(&line(r));
        out.push('\n');
    }
    out
}

/// `curves.png` and `curves.svg` of `panels`, then `report.md` and the
/// self-contained `report.html`.
fn write_reports(
    out: &Path,
    panels: &[Panel],
    curves_title: &str,
    title: &str,
    intro: &str,
    (head, rows): (&[String], &[Vec<String>]),
) -> Result<()> {
    plot::write_curves(
        &out.join("curves.png"),
        &out.join("curves.svg"),
        curves_title,
        panels,
    )
    .map_err(|e| anyhow::anyhow!("{}: cannot draw the curves: {e}", out.display()))?;
    let mut md = format!(
        "# {title}\n\n{intro}\n\n![curves](curves.png)\n\n| {} |\n|{}\n",
        head.join(" | "),
        "---|".repeat(head.len())
    );
    for r in rows {
        let _ = writeln!(md, "| {} |", r.join(" | "));
    }
    output::write_file(out, "report.md", md.as_bytes())?;
    crate::html::write(out, None).map(|_| ())
}

/// What transfer measures on one learning curve (average reward per step per episode).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CurveStats {
    /// Mean over the first 50 episodes (or the first tenth when shorter).
    pub jump_start: f64,
    /// First episode (1-based) whose 50-episode average closes 95% of the way
    /// from the curve's start to its final reward.
    pub to_95: f64,
    /// Mean over every episode (the area under the curve, per episode).
    pub auc: f64,
    /// Mean over the last tenth.
    pub final_reward: f64,
}

impl CurveStats {
    /// Measure one curve.
    pub fn of(avg: &[f64]) -> CurveStats {
        let n = avg.len().max(1);
        let first = MA_WINDOW.min((n / 10).max(1)).min(avg.len()).max(1);
        let tenth = (n / 10).max(1).min(avg.len()).max(1);
        let mean = |xs: &[f64]| xs.iter().sum::<f64>() / xs.len().max(1) as f64;
        let jump_start = mean(&avg[..first.min(avg.len())]);
        let final_reward = mean(&avg[avg.len() - tenth.min(avg.len())..]);
        let ma = plot::moving_average(avg, MA_WINDOW);
        let goal = jump_start + 0.95 * (final_reward - jump_start);
        let rising = final_reward >= jump_start;
        let to_95 = ma
            .iter()
            .position(|&v| if rising { v >= goal } else { v <= goal })
            .map_or(n as f64, |i| (i + 1) as f64);
        CurveStats {
            jump_start,
            to_95,
            auc: mean(avg),
            final_reward,
        }
    }
}

/// One seed's transfer runs: the chain's, stage by stage, and the one from scratch
/// (`None` when stopped).
type SeedRuns = Option<(Vec<RunResult>, RunResult)>;

/// One of transfer's measures of a curve.
type Measure = fn(&CurveStats) -> f64;

/// Learning on a chain of maps, carrying the Q-table, against the last map from scratch.
#[derive(Clone, Debug)]
pub struct Transfer {
    pub options: Options,
    /// The maps of the chain, in order.
    pub maps: Vec<String>,
    /// Per seed: the runs of the chain, stage by stage.
    pub chains: Vec<Vec<RunResult>>,
    /// Per seed: the run on the last map from scratch.
    pub scratch: Vec<RunResult>,
}

/// Run `glance experiment transfer`: per seed, learn on `maps[0]`, continue on
/// each next map from the values learned so far, and learn on the last map from
/// scratch; seeds run in parallel.
pub fn transfer(
    options: Options,
    maps: Vec<String>,
    stop: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Ended<Transfer>> {
    if maps.is_empty() {
        anyhow::bail!("--maps: give at least one map");
    }
    for m in &maps {
        Setup::new(Config {
            map: m.clone(),
            ..options.base.clone()
        })?;
    }
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(j) = options.jobs {
        builder = builder.num_threads(j);
    }
    let pool = builder.build().context("cannot start the worker threads")?;
    let session = SessionOptions {
        checkpoint_every: None,
        resume: options.resume,
    };
    let seeds: Vec<u64> = (0..options.seeds as u64)
        .map(|i| options.base.seed.wrapping_add(i))
        .collect();
    let per_seed: Vec<Result<SeedRuns>> = pool.install(|| {
        seeds
            .par_iter()
            .map(|&seed| -> Result<SeedRuns> {
                let base = Config {
                    seed,
                    ..options.base.clone()
                };
                let seed_dir = format!("seed-{seed:03}");
                let mut chain = Vec::new();
                let mut carried = None;
                for (k, map) in maps.iter().enumerate() {
                    let mut setup = Setup::new(Config {
                        map: map.clone(),
                        ..base.clone()
                    })?;
                    setup.initial = carried.take();
                    let name = Path::new(map)
                        .file_stem()
                        .map_or(map.clone(), |s| s.to_string_lossy().into_owned());
                    let dir = options
                        .out
                        .join("chain")
                        .join(&seed_dir)
                        .join(format!("{}-{name}", k + 1));
                    match run_in_dir(&setup, &dir, session, stop, progress)? {
                        Outcome::Finished(run) => {
                            carried = Some(run.q.clone());
                            chain.push(*run);
                        }
                        Outcome::Interrupted { .. } => return Ok(None),
                    }
                }
                let last = maps.last().cloned().unwrap_or_default();
                let setup = Setup::new(Config { map: last, ..base })?;
                let dir = options.out.join("scratch").join(&seed_dir);
                match run_in_dir(&setup, &dir, session, stop, progress)? {
                    Outcome::Finished(run) => Ok(Some((chain, *run))),
                    Outcome::Interrupted { .. } => Ok(None),
                }
            })
            .collect()
    });
    let total = per_seed.len();
    let mut chains = Vec::new();
    let mut scratch = Vec::new();
    for r in per_seed {
        if let Some((c, s)) = r? {
            chains.push(c);
            scratch.push(s);
        }
    }
    if chains.len() < total {
        return Ok(Ended::Interrupted {
            finished: chains.len(),
            total,
        });
    }
    Ok(Ended::Done(Transfer {
        options,
        maps,
        chains,
        scratch,
    }))
}

impl Transfer {
    fn stats(runs: &[&RunResult]) -> Vec<CurveStats> {
        runs.iter()
            .map(|r| {
                CurveStats::of(
                    &r.episodes
                        .iter()
                        .map(|m| m.avg_reward())
                        .collect::<Vec<_>>(),
                )
            })
            .collect()
    }

    /// Per measure: (name, transferred, from scratch, paired difference).
    pub fn measures(&self) -> Vec<(&'static str, Estimate, Estimate, Estimate)> {
        let last: Vec<&RunResult> = self.chains.iter().filter_map(|c| c.last()).collect();
        let scratch: Vec<&RunResult> = self.scratch.iter().collect();
        let (t, s) = (Transfer::stats(&last), Transfer::stats(&scratch));
        let pick = |f: fn(&CurveStats) -> f64| {
            let a: Vec<f64> = t.iter().map(f).collect();
            let b: Vec<f64> = s.iter().map(f).collect();
            let d: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x - y).collect();
            (Estimate::of(&a), Estimate::of(&b), Estimate::of(&d))
        };
        let named: [(&'static str, Measure); 4] = [
            ("jump-start (first episodes' reward)", |c| c.jump_start),
            ("episodes to 95% of the final reward", |c| c.to_95),
            ("area under the curve (mean reward)", |c| c.auc),
            ("final reward (last tenth)", |c| c.final_reward),
        ];
        named
            .into_iter()
            .map(|(name, f)| {
                let (a, b, d) = pick(f);
                (name, a, b, d)
            })
            .collect()
    }

    fn head() -> Vec<String> {
        [
            "measure",
            "transferred",
            "from scratch",
            "difference (paired)",
        ]
        .map(String::from)
        .to_vec()
    }

    fn rows(&self) -> Vec<Vec<String>> {
        self.measures()
            .into_iter()
            .map(|(name, a, b, d)| {
                vec![
                    name.to_string(),
                    a.to_string(),
                    b.to_string(),
                    d.to_string(),
                ]
            })
            .collect()
    }

    /// The table for the terminal.
    pub fn terminal(&self) -> String {
        text_table(&Transfer::head(), &self.rows())
    }

    /// `transfer.csv`: one row per measure with means and 95% half-widths.
    pub fn csv(&self) -> String {
        let mut out = String::from(
            "measure,transferred_mean,transferred_ci95,scratch_mean,scratch_ci95,difference_mean,difference_ci95\n",
        );
        for (name, a, b, d) in self.measures() {
            let _ = writeln!(
                out,
                "{name},{},{},{},{},{},{}",
                a.mean, a.ci95, b.mean, b.ci95, d.mean, d.ci95
            );
        }
        out
    }

    /// Write `transfer.csv`, the curves, `report.md` and `report.html`.
    pub fn write(&self) -> Result<()> {
        let out = &self.options.out;
        output::write_file(out, "transfer.csv", self.csv().as_bytes())?;
        let band = |runs: Vec<&RunResult>| {
            let curves: Vec<Vec<f64>> = runs
                .iter()
                .map(|r| {
                    plot::moving_average(
                        &r.episodes
                            .iter()
                            .map(|m| m.avg_reward())
                            .collect::<Vec<_>>(),
                        MA_WINDOW,
                    )
                })
                .collect();
            let b = Band::of(&curves);
            (b.mean, b.sd)
        };
        let last = self.maps.last().cloned().unwrap_or_default();
        let (tm, ts) = band(self.chains.iter().filter_map(|c| c.last()).collect());
        let (sm, ss) = band(self.scratch.iter().collect());
        let panels = vec![Panel {
            title: format!(
                "map {last}: {MA_WINDOW}-episode average reward, mean ± 1 s.d. over seeds"
            ),
            y_label: "avg reward".into(),
            series: vec![
                band_series(
                    &format!("after {}", self.maps[..self.maps.len() - 1].join(", ")),
                    &tm,
                    &ts,
                    0,
                ),
                band_series("from scratch", &sm, &ss, 1),
            ],
        }];
        let title = format!("transfer {} vs {last} from scratch", self.maps.join(" → "));
        let intro = format!(
            "Learn on {} in turn, carrying the Q-table from map to map, against learning on {last} from scratch; {} seeds, {} episodes a map, {} critic, {} learner. Measures on the last map's curve of average reward per step; ± is a 95% confidence interval over seeds (Student's t); the difference is paired by seed.",
            self.maps.join(" → "),
            self.options.seeds,
            self.options.base.episodes,
            self.options.base.critic.name(),
            self.options.base.learner.name()
        );
        write_reports(
            out,
            &panels,
            &title,
            "glance experiment transfer",
            &intro,
            (&Transfer::head(), &self.rows()),
        )
    }
}
