//! A run that lives in a folder: started, checkpointed, stopped on request,
//! resumed, and finished, without ever losing what was done. Every preset of
//! the one loop runs here the same way (symbolic, k-set, oracle, visual).

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use glance_core::checkpoint::{CHECKPOINT_FILE, Checkpoint};
use glance_core::setup::Setup;
use glance_core::trainer::{Ended, RunResult, TrainError, Trainer};

use crate::files::{RunFiles, SightRun, is_finished, read_run, read_sight_run, write_run};
use crate::folder::write_file;
use crate::{Context, LabError, Result, bail};

/// How often a run checkpoints when no episode count is given: at the end of
/// the first episode that ends this long after the last checkpoint (or the
/// start), so that a crash or a full disk loses at most about this much work.
pub const CHECKPOINT_INTERVAL: Duration = Duration::from_secs(60);

/// How a run in a folder is driven.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SessionOptions {
    /// Write a checkpoint every this many episodes; when `None`, every
    /// `checkpoint_interval` of training.
    pub checkpoint_every: Option<usize>,
    /// The time between checkpoints when `checkpoint_every` is `None`
    /// ([`CHECKPOINT_INTERVAL`] by default).
    pub checkpoint_interval: Duration,
    /// Continue what the folder holds: a finished run is read back, a
    /// checkpoint is continued, an empty folder starts fresh.
    pub resume: bool,
    /// How the folder keeps what was learned.
    pub files: RunFiles,
}

impl Default for SessionOptions {
    fn default() -> SessionOptions {
        SessionOptions {
            checkpoint_every: None,
            checkpoint_interval: CHECKPOINT_INTERVAL,
            resume: false,
            files: RunFiles::Table,
        }
    }
}

/// A finished run, as trained now or read back from its folder.
#[derive(Clone, Debug)]
pub enum Finished {
    /// Trained in this session: everything it produced.
    Trained(Box<RunResult>),
    /// A Q-table run read back from its folder (no visual statistics).
    Read(Box<RunResult>),
    /// A sight run read back from its folder.
    ReadSight(Box<SightRun>),
}

/// How a run in a folder ended.
#[derive(Clone, Debug)]
pub enum Outcome {
    /// Every episode done and every file written.
    Finished(Finished),
    /// Stopped on request after `done` of `of` episodes; the checkpoint holds
    /// the state (none when `done` is 0).
    Interrupted { done: usize, of: usize },
}

/// Run `setup` in `dir`: learn, checkpoint every `checkpoint_every` episodes,
/// stop at the end of the current episode once `stop` is set (writing a
/// checkpoint), and write the run's files at the end. `progress` is called once
/// per episode, including episodes already done before a resume.
pub fn run_in_dir(
    setup: &Setup,
    dir: &Path,
    options: SessionOptions,
    stop: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Outcome> {
    let episodes = setup.config.episodes;
    if options.resume && is_finished(dir, options.files) {
        progress(episodes as u64);
        return Ok(Outcome::Finished(match options.files {
            RunFiles::Table => Finished::Read(Box::new(read_run(dir, &setup.config)?)),
            RunFiles::Sight => Finished::ReadSight(Box::new(read_sight_run(dir, &setup.config)?)),
        }));
    }
    let ckpt = if options.resume {
        Checkpoint::read(dir)?
    } else {
        None
    };
    let mut trainer = match ckpt {
        Some(ckpt) => {
            let trainer = Trainer::resume(setup, &ckpt)
                .with_context(|| dir.join(CHECKPOINT_FILE).display().to_string())?;
            progress(trainer.done() as u64);
            trainer
        }
        None => {
            if stop.load(Ordering::Relaxed) {
                return Ok(Outcome::Interrupted {
                    done: 0,
                    of: episodes,
                });
            }
            std::fs::create_dir_all(dir)
                .with_context(|| format!("{}: cannot create the folder", dir.display()))?;
            // A stale checkpoint or marker from an earlier run must not be resumed later.
            let _ = std::fs::remove_file(dir.join(CHECKPOINT_FILE));
            let _ = std::fs::remove_file(dir.join(options.files.marker()));
            write_file(dir, "config.toml", setup.config.to_toml().as_bytes())?;
            Trainer::new(setup)?
        }
    };
    let write_checkpoint = |t: &Trainer| {
        write_file(dir, CHECKPOINT_FILE, &t.checkpoint().encode())
            .map(|_| ())
            .with_context(|| format!("{}: cannot write the checkpoint", dir.display()))
    };
    let mut last_checkpoint = None;
    let mut checkpointed_at = Instant::now();
    let ended = trainer.run(stop, |t| -> Result<()> {
        progress(1);
        let due = match options.checkpoint_every {
            Some(n) => n > 0 && t.done() % n == 0,
            None => checkpointed_at.elapsed() >= options.checkpoint_interval,
        };
        if due && !t.finished() {
            write_checkpoint(t)?;
            last_checkpoint = Some(t.done());
            checkpointed_at = Instant::now();
        }
        Ok(())
    });
    match ended {
        Ok(Ended::Finished) => {}
        Ok(Ended::Stopped) => {
            write_checkpoint(&trainer)?;
            return Ok(Outcome::Interrupted {
                done: trainer.done(),
                of: episodes,
            });
        }
        Err(TrainError::Hook(e)) => return Err(e),
        Err(TrainError::Setup(e)) => return Err(e.into()),
        Err(TrainError::Diverged(e)) => {
            let kept = match last_checkpoint {
                Some(ep) => format!(
                    "the checkpoint after episode {ep} is kept in {}",
                    dir.display()
                ),
                None => "no checkpoint was written yet (see --checkpoint-every)".to_string(),
            };
            bail!("{}: {e}; the run stopped; {kept}", dir.display());
        }
    }
    let run = trainer.finish()?;
    write_run(dir, setup, &run, options.files)?;
    let _ = std::fs::remove_file(dir.join(CHECKPOINT_FILE));
    Ok(Outcome::Finished(Finished::Trained(Box::new(run))))
}

impl Finished {
    /// The run as a [`RunResult`]; a sight run read back has no Q-table.
    pub fn into_run(self) -> Result<RunResult> {
        match self {
            Finished::Trained(r) | Finished::Read(r) => Ok(*r),
            Finished::ReadSight(s) => Err(LabError::Refused(format!(
                "the {} run of seed {} keeps no Q-table",
                s.sight.name(),
                s.config.seed
            ))),
        }
    }
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::AtomicU64;

    use glance_core::config::Config;

    use super::*;

    #[test]
    fn runs_checkpoint_by_default_at_a_time_interval() {
        let defaults = SessionOptions::default();
        assert_eq!(defaults.checkpoint_every, None);
        assert_eq!(defaults.checkpoint_interval, Duration::from_secs(60));
        let setup = Setup::new(Config {
            episodes: 6,
            eval_episodes: 1,
            ..Config::default()
        })
        .unwrap();
        let dir = tempfile::tempdir().unwrap();
        let options = SessionOptions {
            checkpoint_interval: Duration::ZERO,
            ..defaults
        };
        let episodes = AtomicU64::new(0);
        let seen = AtomicU64::new(0);
        let path = dir.path().join(CHECKPOINT_FILE);
        let progress = |n: u64| {
            let done = episodes.fetch_add(n, Ordering::SeqCst);
            // Before episode `done + 1`'s checkpoint: episode `done`'s is there.
            if done >= 1
                && Checkpoint::read(dir.path())
                    .unwrap()
                    .is_some_and(|c| c.episode as u64 == done)
            {
                seen.fetch_add(1, Ordering::SeqCst);
            }
        };
        let ended = run_in_dir(
            &setup,
            dir.path(),
            options,
            &AtomicBool::new(false),
            &progress,
        );
        assert!(matches!(ended.unwrap(), Outcome::Finished(_)));
        assert_eq!(
            seen.load(Ordering::SeqCst),
            5,
            "a checkpoint after every episode but the last"
        );
        assert!(!path.exists(), "removed when the run finishes");
    }
}
