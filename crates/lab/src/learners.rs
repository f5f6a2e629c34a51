//! `glance experiment learners`: every learner (Q-learning, SARSA, Expected
//! SARSA, Double Q, Q(λ)) and attention baseline (random, always-FR, always-N)
//! under both critics, the oracle under the traffic critic, and with
//! `--visual` the visual arms (pixels, top-down and bottom-up-only attention).

use std::fmt::Write as _;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use glance_core::config::{AttentionChoice, Config, CriticKind, LearnerKind, PerceptionKind};
use glance_core::critic::Rule;
use glance_core::perception::visual::{AttentionMode, AttentionStats, Classifiers, VisualParams};
use glance_core::setup::{Setup, load_rules};
use glance_core::trainer::RunResult;
use glance_world::{Attention, Location};

use crate::Result;
use crate::experiment::Options;
use crate::files::{RunFiles, SightRun};
use crate::folder::write_file;
use crate::pool::{Arm, Ended, Job, run_arms, run_jobs, seed_dir};
use crate::session::{Finished, SessionOptions};
use crate::stats::{CriticSummary, Estimate, final_reward};

/// The settings `learners` records: the visual arms' budget, when it has them.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Settings {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub visual_seeds: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub visual_episodes: Option<usize>,
}

impl Settings {
    /// The visual arms' budget, when the experiment has them.
    pub fn visual_budget(&self) -> Option<Budget> {
        match (self.visual_seeds, self.visual_episodes) {
            (Some(seeds), Some(episodes)) => Some(Budget { seeds, episodes }),
            _ => None,
        }
    }
}

/// A visual budget: each agent learns for `episodes` episodes on each of `seeds` seeds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Budget {
    pub seeds: usize,
    pub episodes: usize,
}

/// Every learner and attention baseline under both critics.
#[derive(Clone, Debug)]
pub struct Learners {
    pub options: Options,
    /// Per arm: its learner or baseline and its summary (critic, runs, recovery, curves).
    pub arms: Vec<(String, CriticSummary)>,
    /// The visual arms (`--visual`), when run.
    pub visual: Option<VisualArms>,
    /// The rules the greedy policies are compared with (Table 2 by default).
    pub rules: Vec<Rule>,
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
/// episodes on `budget.seeds` seeds, each in its folder under
/// `options.out/ARM-CRITIC/seed-NNN` (resumable like the other arms). Higher
/// vision is trained once, from `options.base.seed`, and shared.
pub fn visual_arms(
    options: &Options,
    budget: Budget,
    stop: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Ended<VisualArms>> {
    let base = Config {
        classifier_seed: Some(options.base.seed),
        learner: LearnerKind::QLearning,
        attention: AttentionChoice::Learned,
        episodes: budget.episodes,
        ..options.base.clone()
    };
    let vp = Setup::new(Config {
        perception: PerceptionKind::Symbolic,
        ..base.clone()
    })?
    .visual_params();
    let classifiers = Arc::new(Classifiers::train(&vp, options.base.seed)?);
    let mut todo = Vec::new();
    let mut labels = Vec::new();
    for critic in [CriticKind::Rules, CriticKind::Traffic] {
        for (name, mode) in VISUAL_ARMS {
            let perception = match mode {
                AttentionMode::TopDown => PerceptionKind::Visual,
                AttentionMode::BottomUp => PerceptionKind::VisualBottomUp,
            };
            labels.push((name, critic));
            for i in 0..budget.seeds as u64 {
                let config = Config {
                    critic,
                    perception,
                    seed: options.base.seed.wrapping_add(i),
                    ..base.clone()
                };
                let dir = seed_dir(
                    &options.out,
                    &format!("{name}-{}", critic.name()),
                    config.seed,
                );
                todo.push(Job {
                    setup: Setup::with_classifiers(config, classifiers.clone())?,
                    dir,
                });
            }
        }
    }
    let session = SessionOptions {
        resume: options.resume,
        ..SessionOptions::default()
    };
    let runs = match run_jobs(&todo, options.jobs, session, stop, progress)? {
        Ended::Done(runs) => runs
            .into_iter()
            .map(Finished::into_run)
            .collect::<Result<Vec<_>>>()?,
        Ended::Interrupted { finished, total } => {
            return Ok(Ended::Interrupted { finished, total });
        }
    };
    let rules = load_rules(&base.rules)?;
    let mut it = runs.into_iter();
    let arms = labels
        .into_iter()
        .map(|(name, critic)| {
            let runs: Vec<RunResult> = it.by_ref().take(budget.seeds).collect();
            let stats = runs
                .iter()
                .map(|r| r.vision.map(|v| v.evaluation).unwrap_or_default())
                .collect();
            (
                name.to_string(),
                CriticSummary::of(critic, runs, &rules),
                stats,
            )
        })
        .collect();
    Ok(Ended::Done(VisualArms {
        budget,
        params: vp,
        arms,
    }))
}

/// Over runs, the fraction of looks with a readable light in view whose AOI
/// held it; `None` without runs (the symbolic agent has no AOI).
pub fn aoi_on_light(stats: &[AttentionStats]) -> Option<f64> {
    let looks: u64 = stats.iter().map(|s| s.looks_with_light).sum();
    let on: u64 = stats.iter().map(|s| s.aoi_on_light).sum();
    (!stats.is_empty()).then(|| on as f64 / looks.max(1) as f64)
}

/// The attention baselines of the learners experiment: (name, `attention` key).
pub const BASELINES: [(&str, AttentionChoice); 3] = [
    ("random-attention", AttentionChoice::Random),
    (
        "always-FR",
        AttentionChoice::Fixed(Attention(Some(Location::FR))),
    ),
    ("always-N", AttentionChoice::Fixed(Attention::NULL)),
];

/// The oracle baseline of the learners experiment: Q-learning that reads every
/// sign in view (no bottleneck: `attention = "oracle"`), under the traffic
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
        let learners = LearnerKind::ALL.map(|learner| {
            (
                learner.name().to_string(),
                learner,
                AttentionChoice::Learned,
            )
        });
        // Baselines: Q-learning whose attention is not its own.
        let baselines = BASELINES
            .map(|(name, attention)| (name.to_string(), LearnerKind::QLearning, attention));
        for (name, learner, attention) in learners.into_iter().chain(baselines) {
            arms.push(Arm {
                label: format!("{name}-{}", critic.name()),
                config: Config {
                    learner,
                    critic,
                    attention,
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
    let rules = load_rules(&options.base.rules)?;
    let mut summaries: Vec<(String, CriticSummary)> = arms
        .iter()
        .zip(runs)
        .zip(names)
        .map(|((arm, runs), name)| (name, CriticSummary::of(arm.config.critic, runs, &rules)))
        .collect();
    // The oracle's Q-table is over its own states: its runs carry none here (see its folders' policy.csv).
    let oracle = oracle
        .into_iter()
        .map(|r| RunResult {
            q: glance_learn::QTable::new(0, 4),
            decisions: Vec::new(),
            config: r.config,
            episodes: r.episodes,
            eval: r.eval,
            eval_states: r.eval_states,
            vision: None,
            looks: None,
        })
        .collect();
    summaries.push((
        ORACLE.to_string(),
        CriticSummary::of(CriticKind::Traffic, oracle, &rules),
    ));
    Ok(Ended::Done(Learners {
        options,
        arms: summaries,
        visual: None,
        rules,
    }))
}

/// The oracle arm of the learners experiment: one run per seed in `oracle-traffic/seed-NNN`.
fn oracle_runs(
    options: &Options,
    stop: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Ended<Vec<SightRun>>> {
    let mut todo = Vec::new();
    for i in 0..options.seeds as u64 {
        let config = Config {
            critic: CriticKind::Traffic,
            learner: LearnerKind::QLearning,
            attention: AttentionChoice::Oracle,
            seed: options.base.seed.wrapping_add(i),
            ..options.base.clone()
        };
        let dir = seed_dir(&options.out, &format!("{ORACLE}-traffic"), config.seed);
        todo.push(Job {
            setup: Setup::new(config)?,
            dir,
        });
    }
    let session = SessionOptions {
        resume: options.resume,
        files: RunFiles::Sight,
        ..SessionOptions::default()
    };
    Ok(
        match run_jobs(&todo, options.jobs, session, stop, progress)? {
            Ended::Done(runs) => {
                Ended::Done(runs.into_iter().map(sight_run).collect::<Result<_>>()?)
            }
            Ended::Interrupted { finished, total } => Ended::Interrupted { finished, total },
        },
    )
}

/// The summary of a finished sight run, trained now or read back.
pub fn sight_run(f: Finished) -> Result<SightRun> {
    match f {
        Finished::ReadSight(s) => Ok(*s),
        Finished::Trained(r) | Finished::Read(r) => SightRun::of(&r),
    }
}

/// Run `todo` as sight runs (`RunFiles::Sight`, resumed when `options.resume`)
/// on `options.jobs` threads, and summarise each, in the order of `todo`.
pub fn run_sight_jobs(
    todo: &[crate::pool::Job],
    options: &crate::experiment::Options,
    stop: &std::sync::atomic::AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Ended<Vec<SightRun>>> {
    let session = crate::session::SessionOptions {
        resume: options.resume,
        files: crate::files::RunFiles::Sight,
        ..crate::session::SessionOptions::default()
    };
    Ok(
        match crate::pool::run_jobs(todo, options.jobs, session, stop, progress)? {
            Ended::Done(runs) => Ended::Done(
                runs.into_iter()
                    .map(sight_run)
                    .collect::<Result<Vec<_>>>()?,
            ),
            Ended::Interrupted { finished, total } => Ended::Interrupted { finished, total },
        },
    )
}

/// An arm of the learners table: name, summary, and for a visual arm (share
/// of looks whose AOI held the light, looks with a readable light in view).
pub type ArmView<'a> = (&'a str, &'a CriticSummary, Option<(f64, u64)>);

impl Learners {
    /// Every arm, the visual ones last: name, summary, and (visual arms) the
    /// fraction of looks with a readable light in view whose AOI held it.
    pub fn every_arm(&self) -> Vec<ArmView<'_>> {
        let symbolic = self.arms.iter().map(|(k, c)| (k.as_str(), c, None));
        let visual = self.visual.iter().flat_map(|v| {
            v.arms.iter().map(|(k, c, st)| {
                let looks = st.iter().map(|s| s.looks_with_light).sum();
                let aoi = aoi_on_light(st).map(|f| (f, looks));
                (k.as_str(), c, aoi)
            })
        });
        symbolic.chain(visual).collect()
    }

    /// `learners.csv`: the rows with numbers split into columns a spreadsheet reads.
    pub fn csv(&self) -> String {
        let mut out = String::from(
            "learner,critic,seeds,final_reward_mean,final_reward_ci95,eval_reward_mean,eval_reward_ci95,eval_red_lights_mean,no_red_seeds,signal_entries_mean",
        );
        for row in &self.rules {
            let _ = write!(out, ",rule{r}_motor,rule{r}_attention", r = row.label);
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

    /// Write `learners.csv` (run folders are already written).
    pub fn write(&self) -> Result<()> {
        write_file(&self.options.out, "learners.csv", self.csv().as_bytes())?;
        Ok(())
    }
}
