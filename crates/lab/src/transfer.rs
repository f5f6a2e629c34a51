//! `glance experiment transfer`: learn on a chain of maps carrying the
//! Q-table from map to map (Fig. 3 caption), against the last map from scratch.

use std::fmt::Write as _;
use std::path::Path;
use std::sync::atomic::AtomicBool;

use glance_core::config::{Config, ScheduleKind};
use glance_core::setup::Setup;
use glance_core::trainer::RunResult;
use rayon::prelude::*;

use crate::experiment::Options;
use crate::folder::write_file;
use crate::pool::{Ended, pool};
use crate::session::{Outcome, SessionOptions, run_in_dir};
use crate::stats::{CurveStats, Estimate};
use crate::{Result, bail};

/// The settings `transfer` records: the chain of maps.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Settings {
    /// The chain of maps, in order; the last is learned from scratch too.
    pub maps: Vec<String>,
}

/// Transfer's defaults, under any configuration file and flags: a constant
/// ε = 0.1 for 500 episodes a map, on both arms: with ε falling from 1.0 on
/// every map, exploration would drown the carried values.
pub fn defaults() -> Config {
    Config {
        episodes: 500,
        epsilon_schedule: ScheduleKind::Constant,
        epsilon_start: 0.1,
        ..Config::default()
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
        bail!("--maps: give at least one map");
    }
    for m in &maps {
        Setup::new(Config {
            map: m.clone(),
            ..options.base.clone()
        })?;
    }
    let pool = pool(options.jobs)?;
    let session = SessionOptions {
        resume: options.resume,
        ..SessionOptions::default()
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
                            let run = run.into_run()?;
                            carried = Some(run.q.clone());
                            chain.push(run);
                        }
                        Outcome::Interrupted { .. } => return Ok(None),
                    }
                }
                let last = maps.last().cloned().unwrap_or_default();
                let setup = Setup::new(Config { map: last, ..base })?;
                let dir = options.out.join("scratch").join(&seed_dir);
                match run_in_dir(&setup, &dir, session, stop, progress)? {
                    Outcome::Finished(run) => Ok(Some((chain, run.into_run()?))),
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

    /// Write `transfer.csv` (run folders are already written).
    pub fn write(&self) -> Result<()> {
        write_file(&self.options.out, "transfer.csv", self.csv().as_bytes())?;
        Ok(())
    }
}
