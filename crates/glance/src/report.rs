//! Reports of a reproduction: Markdown (`report.md`) and the table printed on
//! the terminal (the HTML page of every folder is [`crate::html`]).

use std::fmt::Write as _;

use crate::config::CriticKind;
use crate::readout::TABLE2;
use crate::reproduce::{CriticSummary, Reproduction};
use crate::state;

fn pct(x: f64) -> String {
    format!("{:.0}%", 100.0 * x)
}

/// Escape text for HTML.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(ch),
        }
    }
    out
}

/// The rows of the Table 2 recovery table: (cells…), one per Table 2 row.
fn recovery_rows(c: &CriticSummary) -> Vec<[String; 7]> {
    TABLE2
        .iter()
        .zip(&c.recovery)
        .map(|(row, rec)| {
            [
                row.rule.to_string(),
                row.state.to_string(),
                format!("{}+{}", row.motor, row.attention),
                row.situation.to_string(),
                pct(rec.fraction(rec.motor)),
                pct(rec.fraction(rec.attention)),
                pct(rec.fraction(rec.both)),
            ]
        })
        .collect()
}

const HEAD: [&str; 7] = [
    "Rule",
    "State",
    "Table 2",
    "Situation",
    "Motor",
    "Attention",
    "Both",
];

fn verdict(c: &CriticSummary) -> String {
    let what = match c.critic {
        CriticKind::Rules => "every Table 2 row matched in ≥ 90% of seeds",
        CriticKind::Traffic => {
            "every row's motor action matched and no red light run, each in ≥ 90% of seeds"
        }
    };
    format!(
        "{}: {what}",
        if c.reproduced() {
            "REPRODUCED"
        } else {
            "NOT REPRODUCED"
        }
    )
}

fn evaluation_line(c: &CriticSummary) -> String {
    format!(
        "Greedy evaluation ({} episodes a seed): average reward per step {:.3}; a seed on average entered signalised intersections {:.1} times, ran {:.2} red lights and made {:.2} off-road moves; {} of seeds ran no red light.",
        c.runs.first().map_or(0, |r| r.eval.episodes),
        c.mean_eval_reward,
        c.mean_signal_entries,
        c.mean_red_lights,
        c.mean_off_road,
        pct(c.no_red_seeds as f64 / c.runs.len().max(1) as f64)
    )
}

fn curve_line(c: &CriticSummary) -> String {
    let k = &c.check;
    format!(
        "Learning curve: first tenth {:.3}, last tenth {:.3}, band over seeds {:.3}: {}; last two tenths differ by {:.4}, {:.1}% of the range {:.3}: {}.",
        k.first_tenth,
        k.last_tenth,
        k.band,
        if k.rises() {
            "rises"
        } else {
            "does not rise beyond the band"
        },
        k.last_two_gap,
        100.0 * k.last_two_gap / k.range.max(1e-12),
        k.range,
        if k.levels_off() {
            "levels off"
        } else {
            "does not level off"
        }
    )
}

/// The Table 2 recovery of every critic as plain text, for the terminal.
pub fn terminal(r: &Reproduction) -> String {
    let mut out = String::new();
    for c in &r.critics {
        let _ = writeln!(
            out,
            "\n{} critic, map {}, {} seeds: fraction of seeds whose greedy policy matches Table 2",
            c.critic.name(),
            r.options.base.map,
            c.runs.len()
        );
        let rows = recovery_rows(c);
        let widths: Vec<usize> = (0..7)
            .map(|i| {
                rows.iter()
                    .map(|row| row[i].chars().count())
                    .chain([HEAD[i].len()])
                    .max()
                    .unwrap_or(0)
            })
            .collect();
        let line = |cells: &[String]| {
            cells
                .iter()
                .zip(&widths)
                .map(|(c, w)| format!("{c:<w$}"))
                .collect::<Vec<_>>()
                .join("  ")
        };
        let _ = writeln!(out, "  {}", line(&HEAD.map(String::from)));
        for row in &rows {
            let _ = writeln!(out, "  {}", line(row));
        }
        let _ = writeln!(out, "  {}", evaluation_line(c));
        let _ = writeln!(out, "  {}", curve_line(c));
        let _ = writeln!(out, "  {}", verdict(c));
    }
    out
}

/// `report.md`.
pub fn markdown(r: &Reproduction) -> String {
    let b = &r.options.base;
    let mut out = format!(
        "# glance reproduce\n\nThe paper's experiment: map `{}`, α = {}, γ = {}, ε-greedy (ε from {} to {} over the first {}% of {} episodes of {} steps), {} seeds from seed {} under each critic.\n\n![learning curves](curves.png)\n",
        b.map,
        b.alpha,
        b.gamma,
        b.epsilon_start,
        b.epsilon_end,
        100.0 * b.epsilon_decay,
        b.episodes,
        b.episode_steps,
        r.options.seeds,
        b.seed
    );
    for c in &r.critics {
        let _ = write!(
            out,
            "\n## {} critic\n\n**{}**\n\nFraction of seeds whose greedy policy matches each Table 2 row:\n\n| {} |\n|{}\n",
            c.critic.name(),
            verdict(c),
            HEAD.join(" | "),
            "---|".repeat(7)
        );
        for row in recovery_rows(c) {
            let _ = writeln!(out, "| {} |", row.join(" | "));
        }
        let _ = write!(out, "\n{}\n\n{}\n\n", evaluation_line(c), curve_line(c));
        let _ = write!(
            out,
            "Learned rule table (most common greedy action over seeds):\n\n| State | Action | Attention | Seeds agreeing | Seeds visiting |\n|---|---|---|---:|---:|\n"
        );
        for (s, a, agree, n) in c.consensus_rules() {
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {n} |",
                state::format(s),
                a.motor,
                a.attention,
                pct(agree)
            );
        }
    }
    out.push_str("\nFiles: `table2.csv`, `runs.csv`, `curves.csv`, and one folder per run under `rules/` and `traffic/` (config.toml, metrics.csv, qtable.json, rules.md, curve.png, curve.svg).\n");
    out
}
