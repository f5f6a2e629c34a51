//! `glance sweep`: the cross product of configuration values × seeds, whole,
//! by shard for a job array, or merged from its shards.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::Args as ClapArgs;
use glance_lab::folder::{Claim, Input, RunFolder, config_inputs, write_file};
use glance_lab::pool::{Arm, Ended};
use glance_lab::sweep::{self, Shard, Sweep};

use crate::args::command_line;
use crate::progress::{INTERRUPTED, STOP, bar};

#[derive(ClapArgs)]
pub struct Args {
    /// The sweep file (TOML: seeds, seed, a `base` table of keys, a `grid` table of value lists).
    #[arg(required_unless_present_any = ["resume", "merge"])]
    file: Option<PathBuf>,
    /// Run only shard I of N (I from 1): every N-th run, for one task of a job
    /// array [default --out: glance-sweeps/FILE-STEM-shard-I-of-N]. Merge the
    /// finished shards with --merge.
    #[arg(long, value_name = "I/N", value_parser = parse_shard)]
    shard: Option<Shard>,
    /// Merge the folders of every finished shard of one sweep into --out, and
    /// write sweep.csv and summary.csv there as the unsharded sweep would.
    #[arg(long, value_name = "DIR", num_args = 1.., conflicts_with_all = ["file", "resume", "shard"], requires = "out")]
    merge: Vec<PathBuf>,
    /// Output folder [default: glance-sweeps/FILE-STEM].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Worker threads [default: all cores].
    #[arg(long)]
    jobs: Option<usize>,
    /// Replace the results already in the output folder.
    #[arg(long)]
    force: bool,
    /// Continue the sweep in DIR: finished runs are kept, interrupted ones continue.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["file", "out", "force"])]
    resume: Option<PathBuf>,
    /// No progress bar and no status lines on standard error; results still print.
    #[arg(long, short)]
    quiet: bool,
}

fn parse_shard(text: &str) -> Result<Shard, String> {
    text.parse()
}

/// The input files of every run of a sweep (maps and rules files), once each.
fn inputs(plan: &Sweep) -> Result<Vec<Input>> {
    let mut out: Vec<Input> = Vec::new();
    for arm in plan.run_arms() {
        for i in config_inputs(&arm.config)? {
            if !out.iter().any(|o| o.path == i.path) {
                out.push(i);
            }
        }
    }
    Ok(out)
}

pub fn run(args: Args) -> Result<ExitCode> {
    if args.jobs == Some(0) {
        bail!("--jobs 0: give at least one worker thread");
    }
    let mut shard = args.shard;
    let claim = |out: &std::path::Path, text: &str, plan: &Sweep| -> Result<RunFolder> {
        Ok(RunFolder::make(
            out,
            &Claim {
                maker: "sweep".into(),
                command: command_line(),
                force: args.force,
                record: "sweep.toml".into(),
                record_text: text.to_string(),
                inputs: inputs(plan)?,
            },
        )?)
    };
    let (plan, out, _folder) = if let (false, Some(out)) = (args.merge.is_empty(), &args.out) {
        let (_, plan, folder) = sweep::merge(&args.merge, out, |text| {
            let plan = Sweep::parse("sweep.toml", text)?;
            claim(out, text, &plan).map_err(|e| glance_lab::LabError::Refused(format!("{e:#}")))
        })?;
        (plan, out.clone(), folder)
    } else {
        let (path, out) = match (&args.resume, &args.file) {
            (Some(dir), _) => {
                shard = sweep::read_shard(dir)?;
                (dir.join("sweep.toml"), dir.clone())
            }
            (None, Some(file)) => {
                let stem = file
                    .file_stem()
                    .map_or("sweep".into(), |s| s.to_string_lossy().into_owned());
                let stem = match shard {
                    Some(s) => format!("{stem}-shard-{}-of-{}", s.index, s.count),
                    None => stem,
                };
                (
                    file.clone(),
                    args.out
                        .clone()
                        .unwrap_or_else(|| PathBuf::from("glance-sweeps").join(stem)),
                )
            }
            (None, None) => bail!("give a sweep file, --resume DIR, or --merge DIR… --out DIR"),
        };
        let text = glance_core::io::read_text(&path)
            .with_context(|| format!("{}: cannot read the sweep file", path.display()))?;
        let plan = Sweep::parse(&path.display().to_string(), &text)?;
        let folder = if args.resume.is_none() {
            if !args.force && out.join("summary.csv").exists() {
                bail!(
                    "{} already holds results of a finished sweep; there is nothing to resume. Replace them with --force, or choose another --out",
                    out.display()
                );
            }
            let folder = claim(&out, &text, &plan)?;
            if let Some(s) = shard {
                write_file(&out, sweep::SHARD_FILE, format!("{s}\n").as_bytes())?;
            }
            folder
        } else {
            RunFolder::resume(&out, "sweep", &command_line())?
        };
        (plan, out, folder)
    };
    // Merged shards are read back, as a resumed sweep's finished runs are.
    let resume = args.resume.is_some() || !args.merge.is_empty();
    let episodes = |arms: &[Arm]| -> u64 { arms.iter().map(|a| a.config.episodes as u64).sum() };
    if let Some(s) = shard {
        let pb = bar(episodes(&plan.shard_arms(s)), args.quiet, "sweeping");
        let ended = sweep::run_shard(&plan, s, args.jobs, &out, resume, &STOP, &|n| pb.inc(n));
        pb.finish_and_clear();
        return match ended? {
            Ended::Done(runs) => {
                glance_report::run::render_runs(&out)?;
                println!(
                    "shard {s}: {runs} runs finished in {}; when every shard is done, merge them: glance sweep --merge SHARD-FOLDER… --out DIR",
                    out.display()
                );
                Ok(ExitCode::SUCCESS)
            }
            Ended::Interrupted { finished, total } => {
                eprintln!(
                    "interrupted: {finished} of {total} runs of shard {s} finished, the others hold checkpoints; resume with: glance sweep --resume {}",
                    out.display()
                );
                Ok(ExitCode::from(INTERRUPTED))
            }
        };
    }
    let total = episodes(&plan.run_arms());
    let pb = bar(total, args.quiet, "sweeping");
    let ended = sweep::run(plan, args.jobs, &out, resume, &STOP, &|n| pb.inc(n));
    pb.finish_and_clear();
    match ended? {
        Ended::Done(swept) => {
            swept.write(&out)?;
            glance_report::run::render_runs(&out)?;
            glance_report::html::write(&out, None)?;
            print!("{}", glance_report::experiments::sweep::terminal(&swept));
            println!(
                "\nwrote {} (sweep.csv, summary.csv, report.html)",
                out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        Ended::Interrupted { finished, total } => {
            eprintln!(
                "interrupted: {finished} of {total} runs finished, the others hold checkpoints; resume with: glance sweep --resume {}",
                out.display()
            );
            Ok(ExitCode::from(INTERRUPTED))
        }
    }
}
