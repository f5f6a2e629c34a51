//! The visual section of `glance reproduce --visual`: on the experiment's map
//! with distractors, (a) the symbolic agent, (b) the visual agent with learned
//! top-down attention, (c) the bottom-up-only agent whose AOI is the winner of
//! the unbiased saliency map; plus higher vision's accuracy and the
//! search-array slopes. Every run lives in its folder under `visual/`, so the
//! section stops and resumes like the rest.

use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use glance_core::config::{AttentionChoice, Config, CriticKind, PerceptionKind};
use glance_core::critic::Rule;
use glance_core::perception::visual::{Accuracy, AttentionStats, Classifiers, VisualParams};
use glance_core::readout::check_rules;
use glance_core::setup::{Setup, load_rules};
use glance_core::trainer::RunResult;
use glance_vision::render::RenderParams;

use crate::Result;
use crate::experiment::Options;
use crate::folder::write_file;
use crate::learners::{Budget, aoi_on_light};
use crate::pool::{Ended, Job, run_jobs, seed_dir};
use crate::search::{SearchResult, search_arrays};
use crate::session::{Finished, SessionOptions};
use crate::stats::{Band, MA_WINDOW, curve, moving_average};

/// Displays per (target kind, set size) in the section's search experiment (6 set sizes: 240 per kind).
pub const SEARCH_TRIALS: usize = 40;

/// The section's default budget: 10 seeds × 1000 episodes, enough for every
/// agent's curve to level off on map `c`, and the whole `reproduce --visual`
/// within ten minutes on two cores.
pub const BUDGET: Budget = Budget {
    seeds: 10,
    episodes: 1000,
};

/// Learning episodes the section runs: three agents × seeds × episodes.
pub fn total_episodes(budget: Budget) -> u64 {
    (AGENTS.len() * budget.seeds * budget.episodes) as u64
}

/// The three agents: their names and perceptions.
pub const AGENTS: [(&str, PerceptionKind); 3] = [
    ("symbolic", PerceptionKind::Symbolic),
    ("visual top-down", PerceptionKind::Visual),
    ("visual bottom-up only", PerceptionKind::VisualBottomUp),
];

/// One agent of the comparison over seeds.
#[derive(Clone, Debug)]
pub struct Agent {
    pub name: &'static str,
    pub runs: Vec<RunResult>,
    /// Per run, what attention did in evaluation (none for the symbolic agent).
    pub eval_stats: Vec<AttentionStats>,
}

impl Agent {
    /// Per rule: seeds whose greedy policy matches it fully.
    pub fn rows(&self, rules: &[Rule]) -> Vec<usize> {
        let mut out = vec![0; rules.len()];
        for r in &self.runs {
            for (o, m) in out
                .iter_mut()
                .zip(check_rules(rules, &r.q).unwrap_or_default())
            {
                *o += m.full() as usize;
            }
        }
        out
    }

    /// Seeds recovering every rule.
    pub fn all_rows(&self, rules: &[Rule]) -> usize {
        self.runs
            .iter()
            .filter(|r| check_rules(rules, &r.q).is_ok_and(|m| m.iter().all(|m| m.full())))
            .count()
    }

    /// Mean red lights per seed in evaluation.
    pub fn mean_red_lights(&self) -> f64 {
        self.runs
            .iter()
            .map(|r| r.eval.red_lights as f64)
            .sum::<f64>()
            / self.runs.len().max(1) as f64
    }

    /// Mean evaluation reward per step.
    pub fn mean_eval_reward(&self) -> f64 {
        self.runs.iter().map(|r| r.eval.avg_reward).sum::<f64>() / self.runs.len().max(1) as f64
    }

    /// Fraction of looks with a readable light in view whose AOI held it (evaluation).
    pub fn aoi_on_light(&self) -> Option<f64> {
        aoi_on_light(&self.eval_stats)
    }

    /// Mean and s.d. over seeds of the reward curve (its moving average with `ma`).
    pub fn band(&self, ma: bool) -> Band {
        let curves: Vec<Vec<f64>> = self
            .runs
            .iter()
            .map(|r| {
                let c = curve(r);
                if ma { moving_average(&c, MA_WINDOW) } else { c }
            })
            .collect();
        Band::of(&curves)
    }
}

/// The whole visual section.
#[derive(Clone, Debug)]
pub struct VisualSection {
    pub map: String,
    pub seeds: usize,
    /// Learning episodes per agent and seed.
    pub episodes: usize,
    pub params: VisualParams,
    pub clean: Accuracy,
    pub noisy: Accuracy,
    pub agents: Vec<Agent>,
    pub search: SearchResult,
    /// The rules the agents are compared with (Table 2 by default).
    pub rules: Vec<Rule>,
}

/// Accuracy of `classifiers` on 500 fresh renders, noise-free and with the sensor's noise.
pub fn accuracies(classifiers: &Classifiers, vp: &VisualParams) -> Result<(Accuracy, Accuracy)> {
    let clean = classifiers.accuracy(vp, &RenderParams::clean(vp.render.tile), 500, 0xc1ea)?;
    let noisy = classifiers.accuracy(vp, &vp.render, 500, 0x0157)?;
    Ok((clean, noisy))
}

/// Run the comparison on `options.base`'s map, rule critic, within `budget`;
/// the runs go to `options.out/visual/AGENT/seed-NNN`. Higher vision is
/// trained once, from `options.base.seed`. `progress` counts episodes.
pub fn run(
    options: &Options,
    budget: Budget,
    stop: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Ended<VisualSection>> {
    let base = Config {
        critic: CriticKind::Rules,
        attention: AttentionChoice::Learned,
        episodes: budget.episodes,
        classifier_seed: Some(options.base.seed),
        ..options.base.clone()
    };
    let vp = Setup::new(Config {
        perception: PerceptionKind::Symbolic,
        ..base.clone()
    })?
    .visual_params();
    let classifiers = Arc::new(Classifiers::train(&vp, options.base.seed)?);
    let (clean, noisy) = accuracies(&classifiers, &vp)?;
    let mut todo = Vec::new();
    for (name, perception) in AGENTS {
        let label = name.replace(' ', "-");
        for i in 0..budget.seeds as u64 {
            let config = Config {
                perception,
                seed: options.base.seed.wrapping_add(i),
                ..base.clone()
            };
            todo.push(Job {
                dir: seed_dir(&options.out.join("visual"), &label, config.seed),
                setup: Setup::with_classifiers(config, classifiers.clone())?,
            });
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
    let mut it = runs.into_iter();
    let agents = AGENTS
        .iter()
        .map(|&(name, perception)| {
            let runs: Vec<RunResult> = it.by_ref().take(budget.seeds).collect();
            let eval_stats = if perception.is_visual() {
                runs.iter()
                    .map(|r| r.vision.map(|v| v.evaluation).unwrap_or_default())
                    .collect()
            } else {
                Vec::new()
            };
            Agent {
                name,
                runs,
                eval_stats,
            }
        })
        .collect();
    Ok(Ended::Done(VisualSection {
        map: options.base.map.clone(),
        seeds: budget.seeds,
        episodes: budget.episodes,
        params: vp,
        clean,
        noisy,
        agents,
        search: search_arrays(SEARCH_TRIALS, options.base.seed)?,
        rules: load_rules(&base.rules)?,
    }))
}

impl VisualSection {
    /// `visual-runs.csv`: one row per agent and seed.
    pub fn runs_csv(&self) -> String {
        let mut csv = String::from(
            "agent,seed,eval_avg_reward,eval_red_lights,eval_signal_entries,table2_rows,aoi_on_light,looks_with_light\n",
        );
        for a in &self.agents {
            for (i, r) in a.runs.iter().enumerate() {
                let st = a.eval_stats.get(i).copied().unwrap_or_default();
                let rows = check_rules(&self.rules, &r.q)
                    .unwrap_or_default()
                    .iter()
                    .filter(|m| m.full())
                    .count();
                let _ = writeln!(
                    csv,
                    "{},{},{},{},{},{},{},{}",
                    a.name,
                    r.config.seed,
                    r.eval.avg_reward,
                    r.eval.red_lights,
                    r.eval.signal_entries,
                    rows,
                    st.aoi_on_light,
                    st.looks_with_light
                );
            }
        }
        csv
    }

    /// Write `visual-runs.csv` and `search.csv` into `out`.
    pub fn write(&self, out: &Path) -> Result<()> {
        write_file(out, "visual-runs.csv", self.runs_csv().as_bytes())?;
        self.search.write(out)
    }
}
