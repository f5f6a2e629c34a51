//! `glance reproduce`: the paper's experiment, and with `--visual` the visual section.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, bail};
use clap::Args as ClapArgs;
use glance_core::config::Config;
use glance_core::setup::Setup;
use glance_lab::experiment::{self, Options};
use glance_lab::folder::{Claim, RunFolder, config_inputs};
use glance_lab::learners::Budget;
use glance_lab::pool::Ended;
use glance_lab::reproduce::{self, Settings};
use glance_lab::visual;
use glance_report::experiments::{reproduce as report, visual as visual_report};

use crate::args::{ExperimentArgs, build_config_over, command_line};
use crate::progress::{INTERRUPTED, STOP, bar};

#[derive(ClapArgs)]
pub struct Args {
    #[command(flatten)]
    exp: ExperimentArgs,
    /// Add the visual section: symbolic vs visual top-down vs bottom-up-only on the map, and search arrays.
    #[arg(long)]
    visual: bool,
    /// Seeds per agent in the visual section.
    #[arg(long, default_value_t = visual::BUDGET.seeds, requires = "visual")]
    visual_seeds: usize,
    /// Learning episodes per agent and seed in the visual section.
    #[arg(long, default_value_t = visual::BUDGET.episodes, requires = "visual")]
    visual_episodes: usize,
}

/// Start experiment `name` in a new folder (its settings recorded there), or
/// read it back with `--resume DIR`; the folder is held until the command ends.
/// `maker` names the command in the folder's manifest; `maps` are the maps
/// the experiment reads besides the base configuration's.
#[allow(clippy::too_many_arguments)]
pub fn start_or_resume<S>(
    maker: &str,
    name: &str,
    args: &ExperimentArgs,
    defaults: &Config,
    settings: S,
    check: impl FnOnce(&Config, &S) -> Result<()>,
    maps: &[String],
    default_out: PathBuf,
) -> Result<(Options, S, RunFolder)>
where
    S: serde::Serialize + serde::de::DeserializeOwned,
{
    if let Some(dir) = &args.resume {
        let folder = RunFolder::resume(dir, maker, &command_line())?;
        let (options, settings) = experiment::resume(name, dir, args.jobs)?;
        return Ok((options, settings, folder));
    }
    let mut base = build_config_over(defaults, &args.common, &[])?;
    base.seed = args.seed;
    Setup::new(base.clone())?;
    check(&base, &settings)?;
    experiment::check(args.seeds, base.seed, args.jobs)?;
    let out = args.out.clone().unwrap_or(default_out);
    if !args.force && out.join("report.html").exists() && out.join("experiment.toml").exists() {
        bail!(
            "{} already holds results of a finished experiment; there is nothing to resume. Replace them with --force, or choose another --out",
            out.display()
        );
    }
    let mut inputs = config_inputs(&base)?;
    for m in maps {
        let c = Config {
            map: m.clone(),
            ..Config::default()
        };
        for i in config_inputs(&c)? {
            if !inputs.contains(&i) {
                inputs.push(i);
            }
        }
    }
    let folder = RunFolder::make(
        &out,
        &Claim {
            maker: maker.into(),
            command: command_line(),
            force: args.force,
            record: "config.toml".into(),
            record_text: base.to_toml(),
            inputs,
        },
    )?;
    let options = experiment::start(name, base, args.seeds, out, args.jobs, &settings)?;
    Ok((options, settings, folder))
}

pub fn run(args: Args) -> Result<ExitCode> {
    let exp = &args.exp;
    let budget = Budget {
        seeds: args.visual_seeds,
        episodes: args.visual_episodes,
    };
    if args.visual && budget.seeds == 0 {
        bail!("--visual-seeds 0: the visual section needs at least one seed");
    }
    if args.visual && budget.episodes == 0 {
        bail!("--visual-episodes 0: the visual agents need at least one episode");
    }
    if args.visual {
        use glance_core::limits;
        limits::count("--visual-seeds", budget.seeds, limits::MAX_SEEDS)?;
        limits::count("--visual-episodes", budget.episodes, limits::MAX_EPISODES)?;
    }
    let (options, _, _folder) = start_or_resume(
        "reproduce",
        "reproduce",
        exp,
        &Config::default(),
        Settings::default(),
        |_, _| Ok(()),
        &[],
        PathBuf::from("glance-reproduce"),
    )?;
    let out = options.out.clone();
    let started = std::time::Instant::now();
    let total = (options.base.episodes * options.seeds * 2) as u64;
    let pb = bar(total, exp.quiet, "reproducing");
    let ended = reproduce::run(options, &STOP, &|n| pb.inc(n));
    pb.finish_and_clear();
    let repro = match ended? {
        Ended::Done(r) => r,
        Ended::Interrupted { finished, total } => {
            eprintln!(
                "interrupted: {finished} of {total} runs finished, the others hold checkpoints; resume with: glance reproduce --resume {}",
                out.display()
            );
            return Ok(ExitCode::from(INTERRUPTED));
        }
    };
    repro.write()?;
    glance_report::run::render_runs(&out)?;
    report::write(&repro)?;
    glance_report::html::write(&out, None)?;
    print!("{}", report::terminal(&repro));
    if args.visual {
        if !exp.quiet {
            eprintln!(
                "visual section: training higher vision, then three agents × {} seeds…",
                budget.seeds
            );
        }
        let pb = bar(visual::total_episodes(budget), exp.quiet, "visual section");
        let v = visual::run(&repro.options, budget, &STOP, &|n| pb.inc(n));
        pb.finish_and_clear();
        let v = match v? {
            Ended::Done(v) => v,
            Ended::Interrupted { finished, total } => {
                eprintln!(
                    "interrupted: {finished} of {total} visual runs finished, the others hold checkpoints; resume with: glance reproduce --resume {} --visual",
                    out.display()
                );
                return Ok(ExitCode::from(INTERRUPTED));
            }
        };
        v.write(&out)?;
        visual_report::write(&v, &out)?;
        // The page again, now with the visual section's files.
        glance_report::html::write(&out, None)?;
        print!("{}", visual_report::terminal(&v));
    }
    println!(
        "\nwrote {} (report.md, report.html, curves.png) in {:.1} s",
        out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}
