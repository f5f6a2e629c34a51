//! `glance map show|check` and `glance maps`: the maps, drawn and checked.

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Subcommand;
use glance_core::mapview;
use glance_core::setup::load_map;

#[derive(Subcommand)]
pub enum MapCommand {
    /// Draw a map in the terminal (and as a PNG with --png).
    Show {
        /// A built-in map name (a–d) or a map file.
        map: String,
        /// Also write the map as a PNG image here.
        #[arg(long, value_name = "OUT")]
        png: Option<PathBuf>,
    },
    /// Check a map file and report every problem with its line and column.
    Check {
        /// A map file (or a built-in name).
        file: String,
    },
}

pub fn run(command: MapCommand) -> Result<()> {
    match command {
        MapCommand::Show { map, png } => {
            let map = load_map(&map)?;
            println!("{}", mapview::summary(&map));
            println!("{}", map.description);
            print!(
                "{}",
                mapview::render_text(&map, std::io::stdout().is_terminal())
            );
            println!(
                "legend: # building  . road  S start  arrows: traffic lights, pointing the way of the traffic they govern"
            );
            if let Some(path) = png {
                glance_core::limits::drawing(0, map.width(), map.height(), 0)
                    .map_err(|e| anyhow::anyhow!("--png {}: {e}", path.display()))?;
                glance_report::images::write_picture_png(&mapview::render_map(&map), &path)?;
                println!("wrote {}", path.display());
            }
            Ok(())
        }
        MapCommand::Check { file } => {
            let map = load_map(&file)?;
            println!("{file}: ok. {}", mapview::summary(&map));
            Ok(())
        }
    }
}

/// `glance maps`: the built-in maps, a line each.
pub fn list() -> Result<()> {
    for name in glance_world::builtin_names() {
        let map = load_map(name).with_context(|| format!("built-in map {name}"))?;
        println!(
            "{name}  {:>2}×{:<2}  {}",
            map.width(),
            map.height(),
            map.description
        );
    }
    Ok(())
}
