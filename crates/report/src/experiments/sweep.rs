//! The report of `glance sweep`: one row per point of the grid.

use glance_lab::stats::{Estimate, final_reward};
use glance_lab::sweep::Swept;

use crate::render::{Document, Renderer, Table, Terminal};

/// Per point: swept values, rewards with 95% intervals, red lights, rules fully matched.
pub fn table(s: &Swept) -> Table {
    let mut head = s.sweep.keys.clone();
    head.extend(["seeds", "final reward", "eval reward", "eval red lights"].map(String::from));
    head.extend(s.rules.iter().map(|r| format!("rule {}", r.label)));
    let rows = s
        .sweep
        .points
        .iter()
        .zip(&s.runs)
        .zip(s.full_matches())
        .map(|(((shown, _), runs), full)| {
            let mut row = shown.clone();
            row.push(runs.len().to_string());
            row.push(Estimate::of(&runs.iter().map(final_reward).collect::<Vec<_>>()).to_string());
            row.push(
                Estimate::of(&runs.iter().map(|r| r.eval.avg_reward).collect::<Vec<_>>())
                    .to_string(),
            );
            row.push(
                Estimate::of(
                    &runs
                        .iter()
                        .map(|r| r.eval.red_lights as f64)
                        .collect::<Vec<_>>(),
                )
                .to_string(),
            );
            row.extend(full.iter().map(|f| format!("{f}/{}", runs.len())));
            row
        })
        .collect();
    Table { head, rows }
}

/// The summary for the terminal.
pub fn terminal(s: &Swept) -> String {
    let mut doc = Document::new();
    doc.table(table(s));
    Terminal::default().render(&doc)
}
