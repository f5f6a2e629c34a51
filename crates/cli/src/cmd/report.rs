//! `glance report DIR` and `glance replay DIR --out FILE.gif`: the page of any
//! folder, and a greedy episode of its featured run as a GIF.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args as ClapArgs;
use glance_lab::folder::{MANIFEST_FILE, META_DIR, RunFolder};

use crate::args::command_line;

#[derive(ClapArgs)]
pub struct ReportArgs {
    /// A folder written by glance train, reproduce, experiment or sweep.
    dir: PathBuf,
    /// The run (a sub-folder of DIR) whose replay, attention map, rules and aliasing the page shows.
    #[arg(long, value_name = "SUBFOLDER")]
    run: Option<PathBuf>,
}

#[derive(ClapArgs)]
pub struct ReplayArgs {
    /// A run folder, or an experiment or sweep folder (its featured run, or --run).
    dir: PathBuf,
    /// The GIF to write.
    #[arg(long, value_name = "FILE.gif")]
    out: PathBuf,
    /// The run (a sub-folder of DIR) to replay.
    #[arg(long, value_name = "SUBFOLDER")]
    run: Option<PathBuf>,
    /// Milliseconds each frame shows.
    #[arg(long, default_value_t = 250, value_name = "MS")]
    delay: u16,
}

pub fn report(args: ReportArgs) -> Result<()> {
    let _folder = RunFolder::add(&args.dir, &command_line())?;
    let path = glance_report::html::write(&args.dir, args.run.as_deref())?;
    println!("wrote {}", path.display());
    Ok(())
}

pub fn replay(args: ReplayArgs) -> Result<()> {
    let out = &args.out;
    if out
        .extension()
        .is_none_or(|e| !e.eq_ignore_ascii_case("gif"))
    {
        bail!("--out {}: give a file name ending in .gif", out.display());
    }
    if args.delay < 10 {
        bail!("--delay {}: GIF frames last at least 10 ms", args.delay);
    }
    // A GIF written inside a run folder is added to it under its lock.
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let _folder = if parent
        .ancestors()
        .any(|d| d.join(META_DIR).join(MANIFEST_FILE).is_file())
    {
        Some(RunFolder::add(&parent, &command_line())?)
    } else {
        None
    };
    let frames = glance_report::html::replay_frames(&args.dir, args.run.as_deref())?;
    glance_report::replay::write_gif(out, &frames.world, &frames.frames, args.delay)?;
    println!(
        "wrote {} ({} frames of {}, map {})",
        out.display(),
        frames.frames.len(),
        frames.name,
        frames.map
    );
    Ok(())
}
