//! What every experiment shares: its options (base configuration, seeds,
//! workers, folder), and its folder's record (`config.toml` and
//! `experiment.toml`), written when it starts and read back by `--resume`.

use std::path::{Path, PathBuf};

use glance_core::config::Config;
use glance_core::limits;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::folder::write_file;
use crate::{Context, Result, bail};

/// What an experiment runs with.
#[derive(Clone, Debug)]
pub struct Options {
    /// The configuration every run starts from (each arm sets its own keys and seed).
    pub base: Config,
    /// Seeds per arm: `base.seed`, `base.seed + 1`, ….
    pub seeds: usize,
    /// Worker threads; `None` for all cores.
    pub jobs: Option<usize>,
    /// Output folder.
    pub out: PathBuf,
    /// Read back the runs already finished in `out` and continue interrupted ones.
    pub resume: bool,
}

/// The file an experiment folder records its own settings in.
pub const EXPERIMENT_FILE: &str = "experiment.toml";

/// The record of `experiment.toml`: the experiment's name, its seeds, and its own settings.
#[derive(Serialize, serde::Deserialize)]
struct Record<S> {
    experiment: String,
    seeds: usize,
    seed: u64,
    #[serde(flatten)]
    settings: S,
}

/// Refuse seeds and worker counts an experiment cannot run with (before its folder is claimed).
pub fn check(seeds: usize, first_seed: u64, jobs: Option<usize>) -> Result<()> {
    if jobs == Some(0) {
        bail!("--jobs 0: give at least one worker thread");
    }
    if seeds == 0 {
        bail!("--seeds 0: the experiment needs at least one seed");
    }
    limits::count("--seeds", seeds, limits::MAX_SEEDS)?;
    limits::seed_range("--seed", first_seed, seeds)?;
    Ok(())
}

/// Start experiment `name` in `out` (claimed by the caller with
/// [`crate::folder::RunFolder::make`]): record `base` and the settings there.
pub fn start<S: Serialize>(
    name: &str,
    mut base: Config,
    seeds: usize,
    out: PathBuf,
    jobs: Option<usize>,
    settings: &S,
) -> Result<Options> {
    check(seeds, base.seed, jobs)?;
    write_file(&out, "config.toml", base.to_toml().as_bytes())?;
    let record = Record {
        experiment: name.to_string(),
        seeds,
        seed: base.seed,
        settings,
    };
    let text = toml::to_string(&record)
        .map_err(|e| crate::LabError::Refused(format!("cannot record the settings: {e}")))?;
    write_file(&out, EXPERIMENT_FILE, text.as_bytes())?;
    base.seed = record.seed;
    Ok(Options {
        base,
        seeds,
        jobs,
        out,
        resume: false,
    })
}

/// Read back the experiment `name` in `dir`: its base configuration, seeds and settings.
pub fn resume<S: DeserializeOwned>(
    name: &str,
    dir: &Path,
    jobs: Option<usize>,
) -> Result<(Options, S)> {
    if jobs == Some(0) {
        bail!("--jobs 0: give at least one worker thread");
    }
    let base = Config::from_file(&dir.join("config.toml"))?;
    let path = dir.join(EXPERIMENT_FILE);
    let text = glance_core::io::read_text(&path).with_context(|| {
        format!(
            "{}: cannot read; is {} an experiment folder?",
            path.display(),
            dir.display()
        )
    })?;
    let table: toml::Table = toml::from_str(&text)
        .map_err(|e| crate::LabError::Refused(format!("{}: {}", path.display(), e.message())))?;
    let found = table
        .get("experiment")
        .and_then(|v| v.as_str())
        .unwrap_or("");
    if found != name {
        bail!(
            "{}: holds a `{found}` experiment, not `{name}`",
            dir.display()
        );
    }
    let record: Record<S> = toml::from_str(&text)
        .map_err(|e| crate::LabError::Refused(format!("{}: {}", path.display(), e.message())))?;
    Ok((
        Options {
            base: Config {
                seed: record.seed,
                ..base
            },
            seeds: record.seeds,
            jobs,
            out: dir.to_path_buf(),
            resume: true,
        },
        record.settings,
    ))
}
