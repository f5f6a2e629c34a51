//! The report of `glance reproduce`: Fig. 4 with bands over seeds, Table 2's
//! recovery per critic, the curve criterion of SPEC §7, the consensus rule table.

use std::path::Path;

use glance_core::config::CriticKind;
use glance_core::state;
use glance_lab::reproduce::Reproduction;
use glance_lab::stats::{Band, CriticSummary, MA_WINDOW};

use crate::plot::{self, PALETTE, Panel, Series};
use crate::render::{Document, Markdown, Renderer, Table, Terminal};
use crate::{Result, error::draw_error};

fn pct(x: f64) -> String {
    format!("{:.0}%", 100.0 * x)
}

/// The Table 2 recovery of one critic: a row per rule.
fn recovery_table(r: &Reproduction, c: &CriticSummary) -> Table {
    let mut t = Table::new([
        "Rule",
        "State",
        "Table 2",
        "Situation",
        "Motor",
        "Attention",
        "Both",
    ]);
    for (rule, rec) in r.rules.iter().zip(&c.recovery) {
        t.row([
            rule.label.clone(),
            state::format(rule.state),
            rule.action.to_string(),
            rule.comment.clone(),
            pct(rec.fraction(rec.motor)),
            pct(rec.fraction(rec.attention)),
            pct(rec.fraction(rec.both)),
        ]);
    }
    t
}

/// The verdict line of one critic: the verdict, then exactly what was
/// counted, so that "no red light" is never read as "no red light on any
/// seed" when a few seeds ran many.
pub fn verdict(c: &CriticSummary) -> String {
    let n = c.runs.len();
    let what = match c.critic {
        CriticKind::Rules => {
            let all = c.recovery.iter().map(|r| r.both).min().unwrap_or(0);
            format!(
                "every Table 2 row matched in ≥ 90% of seeds (each row on at least {all} of {n})"
            )
        }
        CriticKind::Traffic => {
            let motor = c.recovery.iter().map(|r| r.motor).min().unwrap_or(0);
            let with_reds = c.runs.iter().filter(|r| r.eval.red_lights > 0).count();
            let red_line = if with_reds == 0 {
                format!("no red light on {} of {n} seeds", c.no_red_seeds)
            } else {
                format!(
                    "no red light on {} of {n} seeds; mean {:.1} red lights per seed, all from {with_reds} seed{}",
                    c.no_red_seeds,
                    c.mean_red_lights,
                    if with_reds == 1 { "" } else { "s" }
                )
            };
            format!(
                "every row's motor action and no red light, each in ≥ 90% of seeds: each row's motor action on at least {motor} of {n} seeds; {red_line}"
            )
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

/// What the terminal shows: per critic, the recovery table and the lines under it.
pub fn terminal(r: &Reproduction) -> String {
    let mut doc = Document::new();
    for c in &r.critics {
        doc.paragraph(format!(
            "{} critic, map {}, {} seeds: fraction of seeds whose greedy policy matches Table 2",
            c.critic.name(),
            r.options.base.map,
            c.runs.len()
        ))
        .table(recovery_table(r, c))
        .paragraph(evaluation_line(c))
        .paragraph(curve_line(c))
        .paragraph(verdict(c));
    }
    Terminal::default().render(&doc)
}

/// `report.md` as a document.
pub fn document(r: &Reproduction) -> Document {
    let b = &r.options.base;
    let mut doc = Document::new();
    doc.heading(1, "glance reproduce").paragraph(format!(
        "The paper's experiment: map `{}`, α = {}, γ = {}, ε-greedy (ε from {} to {} over the first {}% of {} episodes of {} steps), {} seeds from seed {} under each critic.",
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
    ))
    .image("curves.png", "learning curves");
    for c in &r.critics {
        doc.heading(2, format!("{} critic", c.critic.name()))
            .paragraph(format!("**{}**", verdict(c)))
            .paragraph("Fraction of seeds whose greedy policy matches each Table 2 row:")
            .table(recovery_table(r, c))
            .paragraph(evaluation_line(c))
            .paragraph(curve_line(c))
            .paragraph("Learned rule table (most common greedy action over seeds):");
        let mut t = Table::new([
            "State",
            "Action",
            "Attention",
            "Seeds agreeing",
            "Seeds visiting",
        ]);
        for (s, a, agree, n) in c.consensus_rules() {
            t.row([
                state::format(s),
                a.motor.to_string(),
                a.attention.to_string(),
                pct(agree),
                n.to_string(),
            ]);
        }
        doc.table(t);
    }
    doc.paragraph("Files: `table2.csv`, `runs.csv`, `curves.csv`, and one folder per run under `rules/` and `traffic/` (config.toml, metrics.csv, qtable.json, rules.md, curve.png, curve.svg).");
    doc
}

/// A series with a ±1 s.d. band.
pub fn band_series(label: &str, band: &Band, i: usize) -> Series {
    Series {
        label: label.to_string(),
        mean: band.mean.clone(),
        band: Some((
            band.mean.iter().zip(&band.sd).map(|(m, s)| m - s).collect(),
            band.mean.iter().zip(&band.sd).map(|(m, s)| m + s).collect(),
        )),
        color: PALETTE[i % PALETTE.len()],
    }
}

fn panels(r: &Reproduction) -> Vec<Panel> {
    let series = |pick: fn(&CriticSummary) -> &Band| {
        r.critics
            .iter()
            .enumerate()
            .map(|(i, c)| band_series(&format!("{} critic", c.critic.name()), pick(c), i))
            .collect()
    };
    vec![
        Panel {
            title: "Average reward per step in each episode".into(),
            y_label: "avg reward".into(),
            series: series(|c| &c.curve),
        },
        Panel {
            title: format!("Average over a {MA_WINDOW}-episode window"),
            y_label: "avg reward".into(),
            series: series(|c| &c.curve_ma),
        },
    ]
}

/// Draw the curves and write `report.md` (the page is written by [`crate::html`]).
pub fn write(r: &Reproduction) -> Result<()> {
    let out: &Path = &r.options.out;
    plot::write_curves(
        &out.join("curves.png"),
        &out.join("curves.svg"),
        &format!(
            "map {}: mean over {} seeds, band ±1 s.d.",
            r.options.base.map, r.options.seeds
        ),
        &panels(r),
    )
    .map_err(|e| draw_error(format!("{}: cannot draw the curves", out.display()), e))?;
    glance_lab::folder::write_file(out, "report.md", Markdown.render(&document(r)).as_bytes())?;
    Ok(())
}
