//! `glance train`: one run in its folder, resumable.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Result, bail};
use clap::Args as ClapArgs;
use glance_core::checkpoint::{CHECKPOINT_FILE, Checkpoint};
use glance_core::config::Config;
use glance_core::readout::check_rules_in;
use glance_core::setup::Setup;
use glance_core::trainer::RunResult;
use glance_lab::files::{RunFiles, is_finished};
use glance_lab::folder::{Claim, RunFolder, config_inputs, write_file};
use glance_lab::session::{self, Finished, Outcome, SessionOptions};
use glance_lab::stats::{MA_WINDOW, curve, moving_average};
use glance_lab::visual::accuracies;

use crate::args::{ConfigArgs, build_config, command_line};
use crate::progress::{INTERRUPTED, STOP, bar};

#[derive(ClapArgs)]
pub struct Args {
    #[command(flatten)]
    common: ConfigArgs,
    /// A built-in map name (a–d) or a map file.
    #[arg(long)]
    map: Option<String>,
    /// The critic.
    #[arg(long, value_parser = ["rules", "traffic"])]
    critic: Option<String>,
    /// The seed of every random stream.
    #[arg(long)]
    seed: Option<u64>,
    /// The world the agent perceives: the paper's symbols, or rendered pixels
    /// through saliency and recognition (top-down, or bottom-up-only attention).
    /// Sets the configuration key `perception`.
    #[arg(long, value_parser = ["symbolic", "visual", "visual-bottom-up"])]
    world: Option<String>,
    /// Output folder [default: glance-runs/MAP-CRITIC-seedSEED; from pixels
    /// glance-runs/MAP-CRITIC-WORLD-seedSEED].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Replace the results already in the output folder.
    #[arg(long)]
    force: bool,
    /// Write a checkpoint every N episodes [default: every 60 s of training]
    /// (Ctrl-C always writes one).
    #[arg(long, value_name = "N")]
    checkpoint_every: Option<usize>,
    /// Continue the run in DIR from its checkpoint, with the configuration it was started with.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["config", "set", "episodes", "steps", "light_flip_p", "map", "critic", "seed", "out", "force", "world"])]
    resume: Option<PathBuf>,
    /// No progress bar and no status lines on standard error; results still print.
    #[arg(long, short)]
    quiet: bool,
}

/// The folder a run's files go to, when `--out` is not given. A run from
/// pixels names its world, so it never lands in the symbolic run's folder.
fn default_run_dir(cfg: &Config) -> PathBuf {
    let map = Path::new(&cfg.map)
        .file_stem()
        .map_or(cfg.map.clone(), |s| s.to_string_lossy().into_owned());
    let world = if cfg.perception.is_visual() {
        format!("-{}", cfg.perception.name())
    } else {
        String::new()
    };
    PathBuf::from("glance-runs").join(format!(
        "{map}-{}{world}-seed{}",
        cfg.critic.name(),
        cfg.seed
    ))
}

pub fn run(args: Args) -> Result<ExitCode> {
    let (config, out, resume) = match &args.resume {
        Some(dir) => {
            let config = match Checkpoint::read(dir)? {
                Some(ckpt) => ckpt.config,
                None if is_finished(dir, RunFiles::Table) => {
                    bail!(
                        "{}: the run there is finished; there is nothing to resume. To run it again, use --force with its configuration (glance train --config {} --out {} --force) or choose another --out",
                        dir.display(),
                        dir.join("config.toml").display(),
                        dir.display()
                    )
                }
                None => bail!(
                    "{}: no {CHECKPOINT_FILE} to resume from; start a run with `glance train --out {}`",
                    dir.display(),
                    dir.display()
                ),
            };
            (config, dir.clone(), true)
        }
        None => {
            let mut config = build_config(
                &args.common,
                &[
                    ("map", args.map.clone()),
                    ("critic", args.critic.clone()),
                    ("perception", args.world.clone()),
                ],
            )?;
            if let Some(seed) = args.seed {
                config.seed = seed;
            }
            let out = args.out.clone().unwrap_or_else(|| default_run_dir(&config));
            (config, out, false)
        }
    };
    if args.checkpoint_every == Some(0) {
        bail!("--checkpoint-every 0: give a number of episodes, at least 1");
    }
    if config.perception.is_visual() && !args.quiet {
        eprintln!(
            "training higher vision on {} rendered images…",
            config.train_images
        );
    }
    // Everything is checked before the folder is touched.
    let setup = Setup::new(config)?;
    let files = if setup.preset().keeps_qtable() {
        RunFiles::Table
    } else {
        RunFiles::Sight
    };
    if !resume && !args.force && is_finished(&out, files) {
        bail!(
            "{} already holds results of a finished run; there is nothing to resume. Replace them with --force, or choose another --out",
            out.display()
        );
    }
    let _folder = if resume {
        RunFolder::resume(&out, "train", &command_line())?
    } else {
        RunFolder::make(
            &out,
            &Claim {
                maker: "train".into(),
                command: command_line(),
                force: args.force,
                record: "config.toml".into(),
                record_text: setup.config.to_toml(),
                inputs: config_inputs(&setup.config)?,
            },
        )?
    };
    let cfg = &setup.config;
    let pb = bar(cfg.episodes as u64, args.quiet, "training");
    let options = SessionOptions {
        checkpoint_every: args.checkpoint_every,
        resume,
        files,
        ..SessionOptions::default()
    };
    let outcome = session::run_in_dir(&setup, &out, options, &STOP, &|n| pb.inc(n));
    pb.finish_and_clear();
    let result = match outcome? {
        Outcome::Finished(Finished::ReadSight(_)) => {
            bail!("{}: the run there is finished", out.display())
        }
        Outcome::Finished(run) => run.into_run()?,
        Outcome::Interrupted { done, of } => {
            eprintln!(
                "interrupted after episode {done} of {of}; the checkpoint is in {}; resume with: glance train --resume {}",
                out.join(CHECKPOINT_FILE).display(),
                out.display()
            );
            return Ok(ExitCode::from(INTERRUPTED));
        }
    };
    if let Some(layout) = setup.layout() {
        glance_report::run::write_run(&out, &layout, &result, &setup.rules)?;
    }
    if setup.preset().visual() {
        vision_note(&setup, &out, &result)?;
    }
    summary(&setup, &out, &result)?;
    if let Some(warning) = no_light_warning(&setup, &result) {
        eprintln!("{warning}");
    }
    Ok(ExitCode::SUCCESS)
}

/// A warning when the greedy agent never met a light in evaluation although the
/// map has lights: then "no red light run" says nothing about its attention.
fn no_light_warning(setup: &Setup, run: &RunResult) -> Option<String> {
    let lights = setup.world.map().lights().len();
    (lights > 0 && run.eval.episodes > 0 && run.eval.signal_entries == 0).then(|| {
        format!(
            "warning: in {} greedy evaluation episodes the agent never entered a signalised intersection (the map has {lights} lights): it learned to avoid them, so \"no red light\" says nothing about where it looks",
            run.eval.episodes
        )
    })
}

/// `vision.md` of a visual run: higher vision's accuracy and what attention did.
fn vision_note(setup: &Setup, out: &Path, run: &RunResult) -> Result<()> {
    let (Some(classifiers), Some(stats)) = (setup.classifiers(), run.vision) else {
        return Ok(());
    };
    let vp = setup.visual_params();
    let (clean, noisy) = accuracies(classifiers, &vp)?;
    let world = setup.config.perception.name();
    write_file(
        out,
        "vision.md",
        glance_report::experiments::visual::run_note(world, &vp, &clean, &noisy, &stats).as_bytes(),
    )?;
    println!(
        "{world}: sign accuracy {:.1}% noise-free, {:.1}% with noise; occupancy digits {:.1}% / {:.1}%; AOI on the light in {} of {} looks with a light in view",
        100.0 * clean.sign,
        100.0 * noisy.sign,
        100.0 * clean.digits,
        100.0 * noisy.digits,
        stats.learning.aoi_on_light,
        stats.learning.looks_with_light
    );
    if vp.road_users {
        let classes: Vec<String> = noisy
            .per_class()
            .iter()
            .map(|(c, n, f)| format!("{} {:.1}% of {n}", c.name(), 100.0 * f))
            .collect();
        let e = &stats.evaluation;
        println!(
            "road users: per class with noise {}; in evaluation {} of {} content digits read right, {} of {} cars and pedestrians",
            classes.join(", "),
            e.looks - e.sign_errors,
            e.looks,
            e.road_user_reads_right,
            e.road_user_reads
        );
    }
    Ok(())
}

fn summary(setup: &Setup, out: &Path, run: &RunResult) -> Result<()> {
    let cfg = &setup.config;
    println!(
        "map {}, {} critic, seed {}: {} episodes; final 50-episode average reward {:.3}",
        cfg.map,
        cfg.critic.name(),
        cfg.seed,
        cfg.episodes,
        moving_average(&curve(run), MA_WINDOW)
            .last()
            .copied()
            .unwrap_or(0.0)
    );
    let collisions = if setup.world.has_road_users() {
        format!(", {} collisions with road users", run.eval.collisions)
    } else {
        String::new()
    };
    let evaluation = format!(
        "evaluation: {} red lights in {} entries into signalised intersections, {} off-road moves{collisions}, in {} episodes",
        run.eval.red_lights, run.eval.signal_entries, run.eval.off_road, run.eval.episodes
    );
    if let Some(layout) = setup.layout() {
        let matches = check_rules_in(&layout, &setup.rules, &run.q)?;
        let what = if layout.is_paper() {
            "Table 2 rows matched".to_string()
        } else {
            format!("{}: road-user rules matched", cfg.sight().name())
        };
        println!(
            "{what}: {} of {} (motor {}, attention {}); {evaluation}",
            matches.iter().filter(|m| m.full()).count(),
            matches.len(),
            matches.iter().filter(|m| m.motor).count(),
            matches.iter().filter(|m| m.attention).count(),
        );
    } else {
        println!("{}: {evaluation}", cfg.sight().name());
    }
    println!("wrote {}", out.display());
    Ok(())
}
