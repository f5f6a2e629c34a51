//! The visual section of `glance reproduce --visual` (issue 3): on the
//! experiment's map with distractors, (a) the symbolic agent, (b) the visual
//! agent with learned top-down attention, (c) a bottom-up-only agent whose AOI
//! is the winner of the unbiased saliency map; plus higher vision's accuracy
//! and the search-array slopes.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result};
use rayon::prelude::*;

use crate::config::{Config, CriticKind};
use crate::output::{self, MA_WINDOW};
use crate::plot::{self, PALETTE, Panel, Series};
use crate::readout::{TABLE2, check_table2};
use crate::reproduce::Options;
use crate::run::{RunResult, Setup, train};
use crate::vision_cli::{SLOPES_IMAGE, SearchResult, search_arrays};
use crate::visual::{
    Accuracy, AttentionMode, AttentionStats, Classifiers, VisualParams, VisualRun,
};

/// Displays per (target kind, set size) in the section's search experiment (6 set sizes: 240 per kind).
pub const SEARCH_TRIALS: usize = 40;

/// One agent of the comparison over seeds.
#[derive(Clone, Debug)]
pub struct Agent {
    pub name: &'static str,
    pub runs: Vec<RunResult>,
    /// Per run, what attention did in evaluation (none for the symbolic agent).
    pub eval_stats: Vec<AttentionStats>,
}

impl Agent {
    /// Per Table 2 row: seeds whose greedy policy matches it fully.
    pub fn rows(&self) -> [usize; 4] {
        let mut out = [0; 4];
        for r in &self.runs {
            for (o, m) in out.iter_mut().zip(check_table2(&r.q)) {
                *o += m.full() as usize;
            }
        }
        out
    }

    /// Seeds recovering every row.
    pub fn all_rows(&self) -> usize {
        self.runs
            .iter()
            .filter(|r| check_table2(&r.q).iter().all(|m| m.full()))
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

    /// The agent of visual runs (one per seed).
    pub fn of(name: &'static str, runs: Vec<VisualRun>) -> Agent {
        Agent {
            name,
            eval_stats: runs.iter().map(|r| r.eval_stats).collect(),
            runs: runs.into_iter().map(|r| r.run).collect(),
        }
    }

    fn band(&self, ma: bool) -> (Vec<f64>, Vec<f64>) {
        let curves: Vec<Vec<f64>> = self
            .runs
            .iter()
            .map(|r| {
                let c: Vec<f64> = r.episodes.iter().map(|m| m.avg_reward()).collect();
                if ma {
                    plot::moving_average(&c, MA_WINDOW)
                } else {
                    c
                }
            })
            .collect();
        let n = curves.first().map_or(0, Vec::len);
        let k = curves.len().max(1) as f64;
        let mut mean = vec![0.0; n];
        let mut sd = vec![0.0; n];
        for i in 0..n {
            let m = curves.iter().map(|c| c[i]).sum::<f64>() / k;
            mean[i] = m;
            sd[i] = libm::sqrt(curves.iter().map(|c| (c[i] - m) * (c[i] - m)).sum::<f64>() / k);
        }
        (mean, sd)
    }
}

/// Over runs, the fraction of looks with a readable light in view whose AOI
/// held it; `None` without runs (the symbolic agent has no AOI).
pub fn aoi_on_light(stats: &[AttentionStats]) -> Option<f64> {
    let looks: u64 = stats.iter().map(|s| s.looks_with_light).sum();
    let on: u64 = stats.iter().map(|s| s.aoi_on_light).sum();
    (!stats.is_empty()).then(|| on as f64 / looks.max(1) as f64)
}

/// Train one visual agent on every setup (one per seed) in parallel on `pool`;
/// `None` when `stop` was set (the visual world keeps no checkpoints).
pub fn train_seeds(
    pool: &rayon::ThreadPool,
    setups: &[Setup],
    vp: &VisualParams,
    classifiers: &Arc<Classifiers>,
    stop: &AtomicBool,
    progress: &(dyn Fn() + Sync),
) -> Result<Option<Vec<VisualRun>>> {
    let runs: Vec<Option<VisualRun>> = pool.install(|| {
        setups
            .par_iter()
            .map(|s| crate::visual::train_until(s, vp, classifiers, stop, progress))
            .collect::<Result<_, _>>()
    })?;
    Ok(runs.into_iter().collect())
}

/// The worker threads of `jobs` (all cores when `None`).
pub fn pool(jobs: Option<usize>) -> Result<rayon::ThreadPool> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(j) = jobs {
        builder = builder.num_threads(j);
    }
    builder.build().context("cannot start the worker threads")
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
}

/// The budget of the visual section: each of the three agents learns for
/// `episodes` episodes on each of `seeds` seeds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Budget {
    pub seeds: usize,
    pub episodes: usize,
}

impl Default for Budget {
    /// 10 seeds × 1000 episodes: enough for every agent's curve to level off
    /// on map `c`, and the whole `reproduce --visual` within ten minutes on
    /// two cores.
    fn default() -> Budget {
        Budget {
            seeds: 10,
            episodes: 1000,
        }
    }
}

impl Budget {
    /// Learning episodes the section runs: three agents × seeds × episodes.
    pub fn total_episodes(&self) -> u64 {
        (3 * self.seeds * self.episodes) as u64
    }
}

/// Run the comparison on `options.base`'s map, rule critic, within `budget`;
/// `progress` is called after every learning episode of every agent.
pub fn run(
    options: &Options,
    budget: Budget,
    quiet: bool,
    progress: &(dyn Fn() + Sync),
) -> Result<VisualSection> {
    let seeds = budget.seeds;
    let vp = VisualParams::default();
    if !quiet {
        eprintln!(
            "visual section: training higher vision on {} rendered images…",
            vp.train_images
        );
    }
    let classifiers = Arc::new(Classifiers::train(&vp, options.base.seed)?);
    let clean = classifiers.accuracy(
        &vp,
        &glance_vision::render::RenderParams::clean(vp.render.tile),
        500,
        0xc1ea,
    )?;
    let noisy = classifiers.accuracy(&vp, &vp.render, 500, 0x0157)?;
    let setups: Vec<Setup> = (0..seeds)
        .map(|i| {
            Setup::new(Config {
                critic: CriticKind::Rules,
                seed: options.base.seed.wrapping_add(i as u64),
                episodes: budget.episodes,
                ..options.base.clone()
            })
        })
        .collect::<Result<_, _>>()?;
    let pool = pool(options.jobs)?;
    let symbolic: Vec<RunResult> = pool.install(|| {
        setups
            .par_iter()
            .map(|s| train(s, progress))
            .collect::<Result<_, _>>()
    })?;
    let mut agents = vec![Agent {
        name: "symbolic",
        runs: symbolic,
        eval_stats: Vec::new(),
    }];
    for mode in [AttentionMode::TopDown, AttentionMode::BottomUp] {
        if !quiet {
            eprintln!("visual section: {} agent, {seeds} seeds…", mode.name());
        }
        let p = VisualParams { mode, ..vp };
        let never = AtomicBool::new(false);
        let runs =
            train_seeds(&pool, &setups, &p, &classifiers, &never, progress)?.unwrap_or_default();
        agents.push(Agent::of(mode.name(), runs));
    }
    if !quiet {
        eprintln!("visual section: search arrays…");
    }
    let search = search_arrays(SEARCH_TRIALS, options.base.seed)?;
    Ok(VisualSection {
        map: options.base.map.clone(),
        seeds,
        episodes: budget.episodes,
        params: vp,
        clean,
        noisy,
        agents,
        search,
    })
}

fn confusion_md(a: &Accuracy) -> String {
    let mut s = String::from("| truth \\ recognised | none | red | green |\n|---|---|---|---|\n");
    for (i, name) in ["none", "red", "green"].iter().enumerate() {
        s.push_str(&format!(
            "| {name} | {} | {} | {} |\n",
            a.confusion[i][0], a.confusion[i][1], a.confusion[i][2]
        ));
    }
    s
}

/// The accuracy paragraph shared by the report and a run's `vision.md`.
pub fn accuracy_md(clean: &Accuracy, noisy: &Accuracy) -> String {
    format!(
        "Higher vision on fresh renders ({} scenes each, six AOIs per scene):\n\n\
         | | sign recognised | occupancy digits | whole layouts |\n|---|---|---|---|\n\
         | noise-free | {:.2}% | {:.2}% | {:.2}% |\n| default noise | {:.2}% | {:.2}% | {:.2}% |\n\n\
         Confusion matrix, noise-free:\n\n{}\nConfusion matrix, default noise:\n\n{}",
        clean.images,
        100.0 * clean.sign,
        100.0 * clean.digits,
        100.0 * clean.layouts,
        100.0 * noisy.sign,
        100.0 * noisy.digits,
        100.0 * noisy.layouts,
        confusion_md(clean),
        confusion_md(noisy)
    )
}

/// `vision.md` of a visual training run.
pub fn run_note(
    world: &str,
    vp: &VisualParams,
    clean: &Accuracy,
    noisy: &Accuracy,
    run: &VisualRun,
) -> String {
    format!(
        "# Visual world: {world}\n\nTile {} px ({}×{} image), noise s.d. {}, brightness ×{}–{}, distractor probability {}, prior weight outside the attended tile {}.\n\n{}\n\
         Learning: {} percepts, {} sign digits and {} layouts read differently from the world; the AOI held the light in {} of {} looks with a readable light in view.\n\
         Evaluation: the AOI held the light in {} of {} such looks.\n",
        vp.render.tile,
        vp.render.size().0,
        vp.render.size().1,
        vp.render.noise,
        vp.render.brightness.0,
        vp.render.brightness.1,
        vp.distractor_p,
        vp.outside,
        accuracy_md(clean, noisy),
        run.stats.percepts,
        run.stats.sign_errors,
        run.stats.layout_errors,
        run.stats.aoi_on_light,
        run.stats.looks_with_light,
        run.eval_stats.aoi_on_light,
        run.eval_stats.looks_with_light,
    )
}

impl VisualSection {
    /// The Markdown section.
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "# Visual section: map {}, rule critic, {} seeds × {} episodes\n\n\
             (a) the symbolic agent; (b) the visual agent: rendered field of view → saliency biased by the learned attention → AOI → recogniser, GIST → layout; \
             (c) the bottom-up-only agent: the AOI is at the winner of the unbiased saliency map (attention only says whether to look). \
             Distractor probability {} on plain buildings.\n\n",
            self.map, self.seeds, self.episodes, self.params.distractor_p
        );
        s.push_str("| agent | all Table 2 rows (seeds) |");
        for row in TABLE2 {
            s.push_str(&format!(" row {} `{}` |", row.rule, row.state));
        }
        s.push_str(" red lights per seed (eval) | eval reward per step | AOI on the light |\n|---|---|---|---|---|---|---|---|---|\n");
        for a in &self.agents {
            s.push_str(&format!(
                "| {} | {} of {} |",
                a.name,
                a.all_rows(),
                a.runs.len()
            ));
            for r in a.rows() {
                s.push_str(&format!(" {r} |"));
            }
            s.push_str(&format!(
                " {:.1} | {:.3} | {} |\n",
                a.mean_red_lights(),
                a.mean_eval_reward(),
                a.aoi_on_light()
                    .map_or("—".into(), |f| format!("{:.1}%", 100.0 * f))
            ));
        }
        s.push_str("\n![curves](visual-curves.png)\n\n");
        s.push_str(&accuracy_md(&self.clean, &self.noisy));
        s.push_str("\n## Search arrays\n\n");
        s.push_str(&self.search.markdown());
        s.push_str(&format!("\n{SLOPES_IMAGE}\n"));
        s
    }

    /// What the terminal shows.
    pub fn terminal(&self) -> String {
        let mut s = format!(
            "\nvisual section (map {}, rule critic, {} seeds × {} episodes):\n",
            self.map, self.seeds, self.episodes
        );
        for a in &self.agents {
            s.push_str(&format!(
                "  {:<22} all Table 2 rows on {} of {} seeds; rows {:?}; {:.1} red lights per seed; AOI on the light {}\n",
                a.name,
                a.all_rows(),
                a.runs.len(),
                a.rows(),
                a.mean_red_lights(),
                a.aoi_on_light().map_or("—".into(), |f| format!("{:.1}%", 100.0 * f))
            ));
        }
        s.push_str(&format!(
            "  recogniser {:.2}% noise-free, {:.2}% noisy; occupancy digits {:.2}% / {:.2}%\n",
            100.0 * self.clean.sign,
            100.0 * self.noisy.sign,
            100.0 * self.clean.digits,
            100.0 * self.noisy.digits
        ));
        for r in &self.search.rows {
            s.push_str(&format!(
                "  search slope, {} target: {:.3} fixations per distractor\n",
                r.kind.name(),
                r.slope
            ));
        }
        s
    }

    /// Write `visual.md`, `visual-runs.csv`, `visual-curves.png`/`.svg` and `search.csv`.
    pub fn write(&self, out: &Path) -> Result<()> {
        let panel = |ma: bool, title: String| Panel {
            title,
            y_label: "avg reward".into(),
            series: self
                .agents
                .iter()
                .enumerate()
                .map(|(i, a)| {
                    let (mean, sd) = a.band(ma);
                    Series {
                        label: a.name.to_string(),
                        band: Some((
                            mean.iter().zip(&sd).map(|(m, s)| m - s).collect(),
                            mean.iter().zip(&sd).map(|(m, s)| m + s).collect(),
                        )),
                        mean,
                        color: PALETTE[i % PALETTE.len()],
                    }
                })
                .collect(),
        };
        plot::write_curves(
            &out.join("visual-curves.png"),
            &out.join("visual-curves.svg"),
            &format!(
                "map {} with distractors, rule critic: mean over {} seeds, ±1 s.d.",
                self.map, self.seeds
            ),
            &[
                panel(false, "Average reward per step in each episode".into()),
                panel(true, format!("Average over a {MA_WINDOW}-episode window")),
            ],
        )
        .map_err(|e| anyhow::anyhow!("{}: cannot draw the visual curves: {e}", out.display()))?;
        let mut csv = String::from(
            "agent,seed,eval_avg_reward,eval_red_lights,eval_signal_entries,table2_rows,aoi_on_light,looks_with_light\n",
        );
        for a in &self.agents {
            for (i, r) in a.runs.iter().enumerate() {
                let st = a.eval_stats.get(i).copied().unwrap_or_default();
                csv.push_str(&format!(
                    "{},{},{},{},{},{},{},{}\n",
                    a.name,
                    r.config.seed,
                    r.eval.avg_reward,
                    r.eval.red_lights,
                    r.eval.signal_entries,
                    check_table2(&r.q).iter().filter(|m| m.full()).count(),
                    st.aoi_on_light,
                    st.looks_with_light
                ));
            }
        }
        output::write_file(out, "visual-runs.csv", csv.as_bytes())?;
        self.search.write(out)?;
        output::write_file(out, "visual.md", self.markdown().as_bytes())?;
        Ok(())
    }
}
