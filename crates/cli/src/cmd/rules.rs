//! `glance rules DIR`: the greedy rule table of a trained run, Table 2 rows
//! marked; `glance rules --derive MAP [--out FILE]`: rules for every lit
//! junction of a map, derived from its geometry (docs/maps-and-rules.md).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args as ClapArgs;
use glance_core::config::{Config, CriticKind};
use glance_core::critic::parse_rules;
use glance_core::io::write_atomic;
use glance_core::lit_rules;
use glance_core::qtable_file::read_table;
use glance_core::readout::check_rules_in;
use glance_core::setup::{load_map, load_rules_for};
use glance_report::render::{Document, Markdown, Renderer};
use glance_report::run::rule_table_in;

#[derive(ClapArgs)]
pub struct Args {
    /// A run folder (holding qtable.json).
    #[arg(required_unless_present = "derive", conflicts_with = "derive")]
    dir: Option<PathBuf>,
    /// Derive rules for every lit junction of MAP (a built-in name a–d or a map
    /// file): Table 2's rows, then one rule per state code that the map's lit
    /// approaches produce and that calls for one action wherever it occurs;
    /// aliased codes are listed and left unruled. Prints the rules file unless
    /// --out is given.
    #[arg(long, value_name = "MAP")]
    derive: Option<String>,
    /// With --derive: write the rules file here (atomically) and print a summary.
    #[arg(long, value_name = "FILE", requires = "derive")]
    out: Option<PathBuf>,
}

/// Check that `dir` is a trained run's folder (it holds `qtable.json`); if it
/// is not, say what it is: missing, a folder of runs (and one to try), or
/// neither.
pub fn check_run_folder(dir: &Path) -> Result<()> {
    if dir.join("qtable.json").is_file() {
        return Ok(());
    }
    if !dir.exists() {
        bail!(
            "{}: no such folder; give a run folder written by `glance train` (e.g. glance-runs/c-rules-seed1)",
            dir.display()
        );
    }
    if !dir.is_dir() {
        bail!(
            "{}: not a folder; give a run folder written by `glance train`",
            dir.display()
        );
    }
    if dir.join("policy.csv").is_file() {
        bail!(
            "{}: a sight run (policy.csv and sight.csv, as the bottleneck and road-users experiments keep their runs): it has no qtable.json; its greedy action per state is in {}",
            dir.display(),
            dir.join("policy.csv").display()
        );
    }
    match first_run_inside(dir) {
        Some(run) => bail!(
            "{}: this folder holds runs, not one run: try {}",
            dir.display(),
            run.display()
        ),
        None => bail!(
            "{}: no qtable.json here; give a run folder written by `glance train`",
            dir.display()
        ),
    }
}

/// The first run folder (by name) below `dir`, at most four levels down.
fn first_run_inside(dir: &Path) -> Option<PathBuf> {
    let mut level = vec![dir.to_path_buf()];
    for _ in 0..4 {
        let mut next = Vec::new();
        for d in &level {
            let Ok(entries) = std::fs::read_dir(d) else {
                continue;
            };
            let mut subs: Vec<PathBuf> = entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.is_dir())
                .collect();
            subs.sort();
            next.extend(subs);
        }
        if let Some(run) = next.iter().find(|p| p.join("qtable.json").is_file()) {
            return Some(run.clone());
        }
        level = next;
    }
    None
}

/// `glance rules --derive MAP [--out FILE]`.
fn derive(map_name: &str, out: Option<&Path>) -> Result<()> {
    let started = std::time::Instant::now();
    let map = load_map(map_name).map_err(|e| anyhow::anyhow!("--derive {map_name}: {e}"))?;
    let d = lit_rules::derive(&map).map_err(|e| anyhow::anyhow!("--derive {map_name}: {e}"))?;
    let text = d.to_toml(map_name);
    // What is written must be what the rule critic reads.
    parse_rules("the derived rules", &text).map_err(|e| {
        anyhow::anyhow!("--derive {map_name}: the derived file does not parse: {e}")
    })?;
    let Some(path) = out else {
        print!("{text}");
        return Ok(());
    };
    if path.is_dir() {
        bail!(
            "--out {}: is a folder; give a file name such as {}/rules.toml",
            path.display(),
            path.display()
        );
    }
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty())
        && !parent.is_dir()
    {
        bail!(
            "--out {}: the folder {} does not exist",
            path.display(),
            parent.display()
        );
    }
    write_atomic(path, text.as_bytes())
        .with_context(|| format!("--out {}: cannot write the rules file", path.display()))?;
    println!(
        "wrote {}: {} rules ({} of Table 2, {} derived) for map {map_name}, from {} situations in {:.2} s",
        path.display(),
        d.table2.len() + d.derived.len(),
        d.table2.len(),
        d.derived.len(),
        d.situations,
        started.elapsed().as_secs_f64()
    );
    if d.aliased.is_empty() {
        println!("aliased lit codes: none");
    } else {
        println!(
            "aliased lit codes, left unruled ({}): {}",
            d.aliased.len(),
            d.aliased_codes().join(", ")
        );
        for line in d.aliased_lines() {
            println!("  {line}");
        }
    }
    for line in d.contradicted_lines() {
        println!("Table 2 row kept although this map contradicts it: {line}");
    }
    println!(
        "train with it: glance train --map {map_name} --set rules={}",
        path.display()
    );
    Ok(())
}

pub fn run(args: Args) -> Result<()> {
    if let Some(map) = &args.derive {
        return derive(map, args.out.as_deref());
    }
    let Some(dir) = args.dir.as_deref() else {
        bail!("give a run folder (glance rules DIR) or a map (glance rules --derive MAP)");
    };
    check_run_folder(dir)?;
    let table = read_table(&dir.join("qtable.json"))?;
    let (layout, q, decisions) = (table.layout, table.q, table.decisions);
    let config = Config::from_file(&dir.join("config.toml")).ok();
    if let Some(c) = &config {
        println!(
            "map {}, {} critic, seed {}\n",
            c.map,
            c.critic.name(),
            c.seed
        );
    }
    let rules = load_rules_for(
        config.as_ref().map_or("", |c| c.rules.as_str()),
        layout.rules_format(),
    )?;
    if !layout.is_paper() {
        println!(
            "{}: states are six occupancy digits, then the attended cell and what was on it (D@LOC: 2 red, 3 green, 4 car, 5 pedestrian, 9 nothing; 9 alone when nothing was attended)\n",
            layout.describe()
        );
    }
    let mut doc = Document::new();
    doc.table(rule_table_in(&layout, &q, &decisions, &rules)?);
    // The paper's format: a Markdown table a person can paste into notes.
    print!("{}", Markdown.render(&doc));
    let matches = check_rules_in(&layout, &rules, &q)?;
    println!(
        "\n{} matched: {} of {} (motor {}, attention {})",
        if layout.is_paper() {
            "Table 2 rows"
        } else {
            "Road-user rules"
        },
        matches.iter().filter(|m| m.full()).count(),
        matches.len(),
        matches.iter().filter(|m| m.motor).count(),
        matches.iter().filter(|m| m.attention).count()
    );
    if decisions.is_empty() {
        println!(
            "(Decided: – means this run kept no decision statistics; train with decision_stats = true, or a model-based learner, to know whether each greedy choice is decided or noise)"
        );
    } else {
        let undecided = decisions.iter().flatten().filter(|d| !d.decided).count();
        println!(
            "Decided: the margin exceeds 2 √(se_greedy² + se_runner-up²); {undecided} of the visited states are undecided"
        );
    }
    if config
        .as_ref()
        .is_some_and(|c| c.critic == CriticKind::Traffic)
    {
        println!(
            "(the traffic critic never names {}: these rows are what the agent found from consequences alone)",
            if layout.is_paper() {
                "Table 2"
            } else {
                "the rules"
            }
        );
    }
    Ok(())
}
