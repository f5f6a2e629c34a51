//! A run that lives in a folder: started, checkpointed, stopped on request,
//! resumed, and finished, without ever losing what was done.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result, bail};

use crate::checkpoint::{CHECKPOINT_FILE, Checkpoint};
use crate::output;
use crate::run::{RunResult, Setup, Trainer};

/// How a run in a folder is driven.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SessionOptions {
    /// Write a checkpoint every this many episodes.
    pub checkpoint_every: Option<usize>,
    /// Continue what the folder holds: a finished run is read back, a
    /// checkpoint is continued, an empty folder starts fresh.
    pub resume: bool,
}

/// How a run in a folder ended.
#[derive(Clone, Debug)]
pub enum Outcome {
    /// Every episode done and every file written.
    Finished(Box<RunResult>),
    /// Stopped on request after `done` of `of` episodes; the checkpoint holds
    /// the state (none when `done` is 0).
    Interrupted { done: usize, of: usize },
}

/// The files a finished run folder holds.
pub fn is_finished(dir: &Path) -> bool {
    ["metrics.csv", "qtable.json", output::EVALUATION_FILE]
        .iter()
        .all(|f| dir.join(f).exists())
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
    let mut trainer = if options.resume && is_finished(dir) {
        let run = output::read_run(dir, &setup.config)?;
        progress(episodes as u64);
        return Ok(Outcome::Finished(Box::new(run)));
    } else if let Some(ckpt) = options
        .resume
        .then(|| Checkpoint::read(dir))
        .transpose()?
        .flatten()
    {
        let trainer = Trainer::resume(setup, &ckpt)
            .map_err(|e| anyhow::anyhow!("{}: {e}", dir.join(CHECKPOINT_FILE).display()))?;
        progress(trainer.done() as u64);
        trainer
    } else {
        if stop.load(Ordering::Relaxed) {
            return Ok(Outcome::Interrupted {
                done: 0,
                of: episodes,
            });
        }
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create the folder", dir.display()))?;
        // A stale checkpoint from an earlier run must not be resumed later.
        let _ = std::fs::remove_file(dir.join(CHECKPOINT_FILE));
        output::write_file(dir, "config.toml", setup.config.to_toml().as_bytes())?;
        Trainer::new(setup)
    };
    let mut last_checkpoint = None;
    while !trainer.finished() {
        if stop.load(Ordering::Relaxed) {
            trainer
                .checkpoint()
                .write(dir)
                .with_context(|| format!("{}: cannot write the checkpoint", dir.display()))?;
            return Ok(Outcome::Interrupted {
                done: trainer.done(),
                of: episodes,
            });
        }
        if let Err(e) = trainer.episode() {
            let kept = match last_checkpoint {
                Some(ep) => format!(
                    "the checkpoint after episode {ep} is kept in {}",
                    dir.display()
                ),
                None => "no checkpoint was written (see --checkpoint-every)".to_string(),
            };
            bail!("{}: {e}; the run stopped; {kept}", dir.display());
        }
        progress(1);
        if let Some(n) = options.checkpoint_every
            && n > 0
            && trainer.done() % n == 0
            && !trainer.finished()
        {
            trainer
                .checkpoint()
                .write(dir)
                .with_context(|| format!("{}: cannot write the checkpoint", dir.display()))?;
            last_checkpoint = Some(trainer.done());
        }
    }
    let run = trainer.finish();
    output::write_run(dir, &run)?;
    let _ = std::fs::remove_file(dir.join(CHECKPOINT_FILE));
    Ok(Outcome::Finished(Box::new(run)))
}
