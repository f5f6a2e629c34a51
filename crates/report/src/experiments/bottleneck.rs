//! The report of `glance experiment bottleneck`: the arms side by side, reward
//! and learning speed against k with intervals, the attention_reward sweep,
//! and the curves by k.

use std::path::Path;

use glance_core::action::Sight;
use glance_lab::bottleneck::{ArmSummary, Bottleneck, CRITERION_FRACTION, curve};
use glance_lab::folder::write_file;
use glance_lab::stats::{Band, Estimate, MA_WINDOW, moving_average};

use super::reproduce::band_series;
use crate::plot::{self, Figure, PALETTE, Panel, PointPanel, PointSeries};
use crate::render::{Document, Markdown, Renderer, Table, Terminal};
use crate::{Result, error::draw_error};

/// The comparison table: one row per arm, intervals as `mean ± half-width`.
pub fn table(b: &Bottleneck) -> Table {
    Table {
        head: head(),
        rows: rows(b),
    }
}

fn head() -> Vec<String> {
    [
        "sight",
        "attention reward",
        "seeds",
        "final reward",
        "eval reward",
        "eval red lights",
        "light entries",
        "states visited",
        "eval states",
        "cells/step",
        "episodes to criterion",
        "reached",
        "mean reward (AUC)",
    ]
    .map(String::from)
    .to_vec()
}

fn rows(b: &Bottleneck) -> Vec<Vec<String>> {
    b.arms
        .iter()
        .map(|a| {
            let cost = if a.spec.sight != Sight::Oracle {
                format!("{}", a.spec.attention_reward)
            } else {
                "–".into()
            };
            vec![
                a.spec.sight.name(),
                cost,
                a.runs.len().to_string(),
                a.final_reward.to_string(),
                a.eval_reward.to_string(),
                whole(a.red_lights),
                whole(a.signal_entries),
                whole(a.states_visited),
                whole(a.eval_states),
                format!("{:.2}", a.cells_per_step.mean),
                whole(a.to_criterion),
                format!("{}/{}", a.reached, a.runs.len()),
                a.auc.to_string(),
            ]
        })
        .collect()
}

/// The table for the terminal, and the criterion it uses.
pub fn terminal(b: &Bottleneck) -> String {
    let mut doc = Document::new();
    doc.table(table(b)).paragraph(format!(
        "criterion: the first episode whose {MA_WINDOW}-episode average reward reaches {:.3} ({}% of the best k's final reward); runs that never do count their {} episodes",
        b.criterion,
        CRITERION_FRACTION * 100.0,
        b.options.base.episodes
    ));
    Terminal::default().render(&doc)
}

fn point_panels(b: &Bottleneck) -> (Vec<PointPanel>, Vec<PointPanel>) {
    let oracle = |f: fn(&ArmSummary) -> Estimate| {
        b.oracle()
            .map(|o| vec![("oracle (every sign, no cost)".to_string(), f(o).mean)])
            .unwrap_or_default()
    };
    let series = |label: &str, points, i: usize| PointSeries {
        label: label.into(),
        points,
        color: PALETTE[i % PALETTE.len()],
    };
    let reward = vec![
        PointPanel {
            title: "reward per step against k, mean ± 95% interval over seeds".into(),
            x_label: "k (locations attended at most)".into(),
            y_label: "avg reward".into(),
            series: vec![
                series(
                    "final (last tenth of learning)",
                    b.against_k(|a| a.final_reward),
                    0,
                ),
                series("greedy evaluation", b.against_k(|a| a.eval_reward), 1),
            ],
            references: oracle(|a| a.eval_reward),
            floor: None,
        },
        PointPanel {
            title: "red lights run in greedy evaluation".into(),
            x_label: "k".into(),
            y_label: "red lights".into(),
            series: vec![series("red lights", b.against_k(|a| a.red_lights), 2)],
            references: oracle(|a| a.red_lights),
            floor: Some(0.0),
        },
    ];
    let speed = vec![
        PointPanel {
            title: format!(
                "episodes until the {MA_WINDOW}-episode average reaches {:.3}",
                b.criterion
            ),
            x_label: "k".into(),
            y_label: "episodes".into(),
            series: vec![series(
                "episodes to criterion",
                b.against_k(|a| a.to_criterion),
                0,
            )],
            references: oracle(|a| a.to_criterion),
            floor: Some(0.0),
        },
        PointPanel {
            title: "distinct states visited while learning".into(),
            x_label: "k".into(),
            y_label: "states".into(),
            series: vec![series("states", b.against_k(|a| a.states_visited), 3)],
            references: oracle(|a| a.states_visited),
            floor: Some(0.0),
        },
    ];
    (reward, speed)
}

/// The sweep: eval reward and red lights against the attention reward, one series per k.
fn sweep_panels(b: &Bottleneck) -> Vec<PointPanel> {
    let per_k = |f: fn(&ArmSummary) -> Estimate| {
        b.plan
            .sweep_ks
            .iter()
            .enumerate()
            .map(|(i, &k)| {
                let mut points: Vec<(f64, f64, f64)> = b
                    .arms
                    .iter()
                    .filter(|a| a.spec.sight == Sight::Cells(k))
                    .filter(|a| b.plan.attention_rewards.contains(&a.spec.attention_reward))
                    .map(|a| (a.spec.attention_reward, f(a).mean, f(a).ci95))
                    .collect();
                points.sort_by(|x, y| x.0.total_cmp(&y.0));
                PointSeries {
                    label: format!("k = {k}"),
                    points,
                    color: PALETTE[i % PALETTE.len()],
                }
            })
            .collect()
    };
    vec![
        PointPanel {
            title: "greedy evaluation reward against the attention reward (per attended cell)"
                .into(),
            x_label: "attention_reward".into(),
            y_label: "avg reward".into(),
            series: per_k(|a| a.eval_reward),
            references: vec![],
            floor: None,
        },
        PointPanel {
            title: "red lights run in greedy evaluation".into(),
            x_label: "attention_reward".into(),
            y_label: "red lights".into(),
            series: per_k(|a| a.red_lights),
            references: vec![],
            floor: Some(0.0),
        },
        PointPanel {
            title: "cells attended per step (last tenth of learning)".into(),
            x_label: "attention_reward".into(),
            y_label: "cells/step".into(),
            series: per_k(|a| a.cells_per_step),
            references: vec![],
            floor: Some(0.0),
        },
    ]
}

/// Draw the plots (PNG and SVG) and write `report.md` (the lab wrote the CSV files).
pub fn write(b: &Bottleneck) -> Result<()> {
    let out = &b.options.out;
    let (reward, speed) = point_panels(b);
    let seeds = b.options.seeds;
    figure(
        out,
        "reward-vs-k",
        &format!("the bottleneck: reward against k, {seeds} seeds"),
        &reward,
    )?;
    figure(
        out,
        "speed-vs-k",
        &format!("the bottleneck: learning speed against k, {seeds} seeds"),
        &speed,
    )?;
    let sweep = !b.plan.sweep_ks.is_empty();
    if sweep {
        figure(
            out,
            "attention-reward",
            &format!("the attention_reward sweep, {seeds} seeds"),
            &sweep_panels(b),
        )?;
    }
    let panel = Panel {
        title: format!("{MA_WINDOW}-episode average reward, mean ± 1 s.d. over seeds"),
        y_label: "avg reward".into(),
        series: b
            .main_arms()
            .into_iter()
            .map(|(k, a)| (format!("k = {k}"), a))
            .chain(b.oracle().map(|o| ("oracle".to_string(), o)))
            .enumerate()
            .map(|(i, (label, a))| {
                let ma: Vec<Vec<f64>> = a
                    .runs
                    .iter()
                    .map(|r| moving_average(&curve(r), MA_WINDOW))
                    .collect();
                band_series(&label, &Band::of(&ma), i)
            })
            .collect(),
    };
    figure(
        out,
        "curves",
        &format!("learning curves by k, {seeds} seeds"),
        &[panel],
    )?;
    write_file(
        out,
        "report.md",
        Markdown.render(&document(b, sweep)).as_bytes(),
    )?;
    Ok(())
}

/// `report.md` as a document: the table first, then the figures.
fn document(bn: &Bottleneck, sweep: bool) -> Document {
    let b = &bn.options.base;
    let intro = format!(
        "Map `{}`, traffic critic, {} learner, {} seeds per arm, {} episodes of {} steps, {} greedy evaluation episodes. An agent may attend any set of at most k locations per step; its state is the six occupancy digits and k sign digits (the attended cells' signs in field-of-view order, padded with 9); each attended cell costs `attention_reward`. The oracle reads every sign in view at no cost and does not choose attention. ± is a 95% confidence interval over seeds (Student's t). Red lights and light entries are totals over the evaluation episodes. Criterion: the first episode whose {MA_WINDOW}-episode average reward reaches {:.3} ({}% of the best k's final reward); runs that never do count their {} episodes.",
        b.map,
        b.learner.name(),
        bn.options.seeds,
        b.episodes,
        b.episode_steps,
        b.eval_episodes,
        bn.criterion,
        CRITERION_FRACTION * 100.0,
        b.episodes
    );
    let mut doc = Document::new();
    doc.heading(1, "The bottleneck: reward and learning speed against k")
        .paragraph(intro)
        .table(table(bn))
        .image("reward-vs-k.png", "reward against k")
        .image("speed-vs-k.png", "learning speed against k")
        .image("curves.png", "learning curves");
    if sweep {
        doc.image("attention-reward.png", "attention_reward sweep");
    }
    doc
}

/// `DIR/NAME.png` and `DIR/NAME.svg` of stacked `panels`.
fn figure<F: Figure>(dir: &Path, name: &str, title: &str, panels: &[F]) -> Result<()> {
    plot::write_stack(
        &dir.join(format!("{name}.png")),
        &dir.join(format!("{name}.svg")),
        title,
        panels,
    )
    .map_err(|e| draw_error(format!("{}: cannot draw {name}", dir.display()), e))
}

/// An estimate of a count, to whole numbers.
fn whole(e: Estimate) -> String {
    if e.ci95.is_finite() {
        format!("{:.0} ± {:.0}", e.mean, e.ci95)
    } else {
        format!("{:.0}", e.mean)
    }
}
