//! `glance rules DIR`: the greedy rule table of a trained run, Table 2 rows marked.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use clap::Args as ClapArgs;
use glance_core::config::{Config, CriticKind};
use glance_core::qtable_file::read_qtable_decisions;
use glance_core::readout::check_rules;
use glance_core::setup::load_rules;
use glance_report::render::{Document, Markdown, Renderer};
use glance_report::run::rule_table_of;

#[derive(ClapArgs)]
pub struct Args {
    /// A run folder (holding qtable.json).
    dir: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    let dir: &Path = &args.dir;
    let path = dir.join("qtable.json");
    if !path.exists() {
        bail!(
            "{}: no qtable.json here; give a run folder written by `glance train`",
            dir.display()
        );
    }
    let (q, decisions) = read_qtable_decisions(&path)?;
    let config = Config::from_file(&dir.join("config.toml")).ok();
    if let Some(c) = &config {
        println!(
            "map {}, {} critic, seed {}\n",
            c.map,
            c.critic.name(),
            c.seed
        );
    }
    let rules = load_rules(config.as_ref().map_or("", |c| c.rules.as_str()))?;
    let mut doc = Document::new();
    doc.table(rule_table_of(&q, &decisions, &rules)?);
    // The paper's format: a Markdown table a person can paste into notes.
    print!("{}", Markdown.render(&doc));
    let matches = check_rules(&rules, &q)?;
    println!(
        "\nTable 2 rows matched: {} of {} (motor {}, attention {})",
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
            "(the traffic critic never names Table 2: these rows are what the agent found from consequences alone)"
        );
    }
    Ok(())
}
