//! `glance aliasing DIR`: the states of a trained run that stand for several world situations.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args as ClapArgs;
use glance_core::config::Config;
use glance_core::qtable_file::read_table;
use glance_core::setup::Setup;
use glance_lab::aliasing::{self, Aliased, names};
use glance_lab::folder::{RunFolder, write_file};

use crate::args::command_line;

#[derive(ClapArgs)]
pub struct Args {
    /// A run folder (holding config.toml and qtable.json).
    dir: PathBuf,
    /// Greedy episodes to observe.
    #[arg(long, default_value_t = 100)]
    episodes: usize,
}

/// The table as text (one aliased state a line).
fn table(setup: &Setup, rows: &[Aliased]) -> String {
    let digits = if setup.world.has_road_users() {
        "content"
    } else {
        "sign"
    };
    let mut out = format!(
        "state    steps   situations (FL FF FR L F R {digits} digits: steps)   attend to tell apart\n",
    );
    for r in rows {
        let sits: Vec<String> = r
            .situations
            .iter()
            .map(|(s, n)| format!("{s}: {n}"))
            .collect();
        let _ = writeln!(
            out,
            "{}  {:>6}   {:<46}  {}",
            setup.format_state(r.state),
            r.occurrences,
            sits.join(", "),
            names(&r.tells_apart)
        );
    }
    out
}

pub fn run(args: Args) -> Result<()> {
    let dir = &args.dir;
    super::rules::check_run_folder(dir)?;
    let config = Config::from_file(&dir.join("config.toml")).with_context(|| {
        format!(
            "{}: not a run folder written by `glance train`",
            dir.display()
        )
    })?;
    let path = dir.join("qtable.json");
    let saved = read_table(&path)?;
    let setup = Setup::new(config)?;
    if setup.layout().as_ref() != Some(&saved.layout) {
        anyhow::bail!(
            "{}: holds a Q-table over {}, but {} is a run over {}",
            path.display(),
            saved.layout.describe(),
            dir.join("config.toml").display(),
            setup
                .layout()
                .map_or("the states of a sight run".into(), |l| l.describe())
        );
    }
    let q = saved.q;
    let _folder = RunFolder::add(dir, &command_line())?;
    let rows = aliasing::aliasing(&setup, &q, args.episodes)?;
    print!("{}", table(&setup, &rows));
    write_file(dir, "aliasing.csv", aliasing::csv(&setup, &rows).as_bytes())?;
    println!(
        "\n{} aliased states in {} greedy episodes; wrote {}",
        rows.len(),
        args.episodes,
        dir.join("aliasing.csv").display()
    );
    Ok(())
}
