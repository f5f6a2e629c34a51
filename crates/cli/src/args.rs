//! Flags shared by several commands, and turning them into a configuration
//! once: defaults < configuration file < flags, validated before anything runs.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use glance_core::config::Config;

/// Flags shared by the commands that build a configuration.
#[derive(Args, Clone)]
pub struct ConfigArgs {
    /// A configuration file (TOML; any subset of the keys of `glance config`).
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Override one configuration key, e.g. --set alpha=0.5 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Learning episodes.
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Steps per episode.
    #[arg(long)]
    pub steps: Option<usize>,
    /// Probability that each light phase flips after each step.
    #[arg(long, value_name = "P")]
    pub light_flip_p: Option<f64>,
}

/// Flags shared by the experiments.
#[derive(Args)]
pub struct ExperimentArgs {
    #[command(flatten)]
    pub common: ConfigArgs,
    /// Output folder (each command names its default).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Seeds per arm (each command says what an arm is).
    #[arg(long, default_value_t = 10)]
    pub seeds: usize,
    /// The first seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Worker threads [default: all cores].
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Replace the results already in the output folder.
    #[arg(long)]
    pub force: bool,
    /// Continue the experiment in DIR: finished runs are kept, interrupted ones continue.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["config", "set", "episodes", "steps", "light_flip_p", "seeds", "seed", "out", "force"])]
    pub resume: Option<PathBuf>,
    /// No progress bar and no status lines on standard error; results still print.
    #[arg(long, short)]
    pub quiet: bool,
}

/// The command line, for a run folder's lock and manifest.
pub fn command_line() -> String {
    let args: Vec<String> = std::env::args().collect();
    let mut line = String::from("glance");
    for a in args.iter().skip(1) {
        line.push(' ');
        line.push_str(a);
    }
    line
}

/// Defaults < configuration file < flags.
pub fn build_config(args: &ConfigArgs, extra: &[(&str, Option<String>)]) -> Result<Config> {
    build_config_over(&Config::default(), args, extra)
}

/// `defaults` < configuration file < flags.
pub fn build_config_over(
    defaults: &Config,
    args: &ConfigArgs,
    extra: &[(&str, Option<String>)],
) -> Result<Config> {
    let mut config = match &args.config {
        Some(path) => Config::from_file_over(path, defaults)?,
        None => defaults.clone(),
    };
    let mut sets: Vec<String> = Vec::new();
    if let Some(n) = args.episodes {
        sets.push(format!("episodes={n}"));
    }
    if let Some(n) = args.steps {
        sets.push(format!("episode_steps={n}"));
    }
    if let Some(p) = args.light_flip_p {
        sets.push(format!("light_flip_p={p:?}"));
    }
    for (key, value) in extra {
        if let Some(v) = value {
            sets.push(format!("{key}={}", toml::Value::String(v.clone())));
        }
    }
    for s in sets.iter().chain(&args.set) {
        config.set(s)?;
    }
    config.validate()?;
    Ok(config)
}
