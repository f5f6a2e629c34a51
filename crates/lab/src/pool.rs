//! Arms in parallel: one thread pool helper, and the runs of many (arm, seed)
//! pairs, each in its own folder, on it.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use glance_core::config::Config;
use glance_core::setup::Setup;
use glance_core::trainer::RunResult;
use rayon::prelude::*;

use crate::Result;
use crate::session::{Finished, Outcome, SessionOptions, run_in_dir};

/// How a set of runs ended.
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

/// The worker threads of `jobs` (all cores when `None`).
pub fn pool(jobs: Option<usize>) -> Result<rayon::ThreadPool> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(j) = jobs {
        builder = builder.num_threads(j);
    }
    builder
        .build()
        .map_err(|e| crate::LabError::Refused(format!("cannot start the worker threads: {e}")))
}

/// One arm of an experiment: a configuration run over many seeds, in `out/label/seed-NNN`.
#[derive(Clone, Debug)]
pub struct Arm {
    pub label: String,
    pub config: Config,
}

/// The folder of one seed of an arm.
pub fn seed_dir(out: &Path, label: &str, seed: u64) -> PathBuf {
    out.join(label).join(format!("seed-{seed:03}"))
}

/// One run to do: its setup and its folder.
pub struct Job {
    pub setup: Setup,
    pub dir: PathBuf,
}

/// Run every job in parallel on `threads` threads (all cores when `None`),
/// each in its folder with `session`; stop at the end of the current episodes
/// once `stop` is set. `progress` counts episodes. The finished runs come back
/// in the order of `todo`.
pub fn run_jobs(
    todo: &[Job],
    threads: Option<usize>,
    session: SessionOptions,
    stop: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Ended<Vec<Finished>>> {
    let outcomes: Vec<Result<Outcome>> = pool(threads)?.install(|| {
        todo.par_iter()
            .map(|job| run_in_dir(&job.setup, &job.dir, session, stop, progress))
            .collect()
    });
    let total = outcomes.len();
    let mut done = Vec::with_capacity(total);
    for outcome in outcomes {
        if let Outcome::Finished(run) = outcome? {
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
    let mut todo = Vec::new();
    for arm in arms {
        for i in 0..seeds {
            let config = Config {
                seed: arm.config.seed.wrapping_add(i as u64),
                ..arm.config.clone()
            };
            let dir = seed_dir(out, &arm.label, config.seed);
            todo.push(Job {
                setup: Setup::new(config)?,
                dir,
            });
        }
    }
    let session = SessionOptions {
        resume,
        ..SessionOptions::default()
    };
    let results = match run_jobs(&todo, jobs, session, stop, progress)? {
        Ended::Done(runs) => runs
            .into_iter()
            .map(Finished::into_run)
            .collect::<Result<Vec<_>>>()?,
        Ended::Interrupted { finished, total } => {
            return Ok(Ended::Interrupted { finished, total });
        }
    };
    let mut it = results.into_iter();
    Ok(Ended::Done(
        arms.iter()
            .map(|_| it.by_ref().take(seeds).collect())
            .collect(),
    ))
}
