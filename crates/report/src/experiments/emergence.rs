//! The report of `glance experiment emergence`: the answer first (worked out
//! from the numbers), the solver's memoryless action in Table 2's states,
//! heat maps of the fraction of seeds with rule 1's and rule 2's attention
//! (and with ≥ 95% of the memoryless value) over α × episodes, one small
//! multiple per learner, and the grid's table.

use std::path::Path;

use glance_lab::emergence::{CellSummary, Emergence, SEED_TARGET, VALUE_TARGET};
use glance_lab::folder::write_file;
use glance_world::Action;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::plot::{self, DrawResult};
use crate::render::{Document, Markdown, Renderer, Table, Terminal};
use crate::{Result, error::draw_error};

/// A fraction of seeds as `k/n`.
fn of_seeds(f: f64, n: usize) -> String {
    format!("{}/{n}", (f * n as f64).round() as usize)
}

/// What a heat map shows: its file stem, title and the value of a cell.
pub struct HeatMap {
    pub stem: &'static str,
    pub title: &'static str,
    pub value: fn(&CellSummary) -> f64,
}

/// The heat maps of the report.
pub const HEAT_MAPS: [HeatMap; 3] = [
    HeatMap {
        stem: "heatmap-rule1",
        title: "fraction of seeds whose greedy 0001019 attends FR (rule 1's anticipatory look)",
        value: |c| c.rules.first().map_or(0.0, |r| r[1]),
    },
    HeatMap {
        stem: "heatmap-rule2",
        title: "fraction of seeds whose greedy 1010002 attends FR (rule 2: watch the light while waiting)",
        value: |c| c.rules.get(1).map_or(0.0, |r| r[1]),
    },
    HeatMap {
        stem: "heatmap-value",
        title: "fraction of seeds whose greedy policy earns >= 95% of the solver's memoryless value",
        value: |c| c.reaches_value,
    },
];

/// The comparison table: one row per cell of the grid.
pub fn table(e: &Emergence) -> Table {
    let mut head: Vec<String> = ["learner", "α", "episodes"].map(String::from).to_vec();
    head.extend(e.plan.extra_columns().iter().map(|s| s.to_string()));
    head.extend(
        [
            "seeds",
            "rule 1 attention",
            "rule 2 attention",
            "rule 1 decided",
            "all Table 2 states = solver, decided",
            "no red light",
            "≥ 95% of memoryless",
            "value / memoryless, mean (min)",
            "item 6 target",
        ]
        .map(String::from),
    );
    let mut t = Table::new(head);
    for c in &e.cells {
        let n = c.seeds;
        let mut row = vec![
            c.cell.learner.name().to_string(),
            c.cell.step.name(),
            c.cell.episodes.to_string(),
        ];
        for (_, v) in e.plan.extras[c.cell.extra].pairs() {
            row.push(format!("{v}"));
        }
        let rule = |i: usize, j: usize| c.rules.get(i).map_or(0.0, |r| r[j]);
        row.extend([
            n.to_string(),
            of_seeds(rule(0, 1), n),
            of_seeds(rule(1, 1), n),
            of_seeds(rule(0, 3), n),
            of_seeds(c.all_rules_solved, n),
            of_seeds(c.no_red, n),
            of_seeds(c.reaches_value, n),
            format!("{:.3} ({:.3})", c.fraction_mean, c.fraction_min),
            if c.meets_target() { "met" } else { "" }.to_string(),
        ]);
        t.row(row);
    }
    t
}

/// The solver's values per extra setting, and its action in Table 2's states.
pub fn solver_table(e: &Emergence) -> Table {
    let mut head: Vec<String> = e
        .plan
        .extra_columns()
        .iter()
        .map(|s| s.to_string())
        .collect();
    head.extend(
        [
            "full information",
            "best memoryless found",
            "Table 2's attention, best motors",
        ]
        .map(String::from),
    );
    head.extend(
        e.rules
            .iter()
            .map(|r| format!("{} (Table 2: {})", r.label, r.action)),
    );
    let mut t = Table::new(head);
    for truth in &e.truths {
        let s = &truth.solution;
        let mut row: Vec<String> = truth
            .extra
            .pairs()
            .iter()
            .map(|(_, v)| format!("{v}"))
            .collect();
        row.extend([
            format!("{:.4}", s.full_information.discounted),
            format!("{:.4}", s.memoryless.value.discounted),
            format!("{:.4}", s.table2.value.discounted),
        ]);
        for r in &e.rules {
            row.push(
                Action::from_index(s.memoryless.policy[r.state] as usize)
                    .map_or("?".into(), |a| a.to_string()),
            );
        }
        t.row(row);
    }
    t
}

/// The best cell by `f` (first in grid order on ties).
fn best_by(e: &Emergence, f: impl Fn(&CellSummary) -> f64) -> Option<&CellSummary> {
    e.cells
        .iter()
        .fold(None, |best: Option<&CellSummary>, c| match best {
            Some(b) if f(b) >= f(c) => Some(b),
            _ => Some(c),
        })
}

fn cell_name(e: &Emergence, c: &CellSummary) -> String {
    let extra = e.plan.extras[c.cell.extra].label();
    format!(
        "{}, α = {}, {} episodes{}",
        c.cell.learner.name(),
        c.cell.step.name(),
        c.cell.episodes,
        if extra.is_empty() {
            String::new()
        } else {
            format!(", {extra}")
        }
    )
}

/// The answer, worked out from the numbers.
pub fn answer(e: &Emergence) -> Vec<String> {
    let mut out = Vec::new();
    let rule = |i: usize| move |c: &CellSummary| c.rules.get(i).map_or(0.0, |r| r[1]);
    if let Some(b) = best_by(e, rule(0)) {
        // The paper's agent: Q-learning with the constant α = 0.3, at the smallest budget.
        let paper = e
            .cells
            .iter()
            .find(|c| {
                c.cell.learner == glance_core::config::LearnerKind::QLearning
                    && c.cell.step.name() == "0.3"
            })
            .map(|c| {
                format!(
                    "; the paper's agent (Q-learning, constant α = 0.3, {} episodes) on {}",
                    c.cell.episodes,
                    of_seeds(rule(0)(c), c.seeds)
                )
            })
            .unwrap_or_default();
        out.push(format!(
            "**Does rule 1's anticipatory attention (0001019 → F+FR) emerge from consequences alone?** At best on {} seeds ({}){paper}.",
            of_seeds(rule(0)(b), b.seeds),
            cell_name(e, b),
        ));
    }
    if let Some(b) = best_by(e, rule(1)) {
        out.push(format!(
            "**Rule 2 (1010002 → N+FR: watch the light while waiting)** is learned on at most {} seeds ({}); every Table 2 state equals the solver's action and is decided on at most {} seeds ({}).",
            of_seeds(rule(1)(b), b.seeds),
            cell_name(e, b),
            best_by(e, |c| c.all_rules_solved).map_or("0".into(), |c| of_seeds(c.all_rules_solved, c.seeds)),
            best_by(e, |c| c.all_rules_solved).map_or(String::new(), |c| cell_name(e, c)),
        ));
    }
    let met: Vec<&CellSummary> = e.cells.iter().filter(|c| c.meets_target()).collect();
    let smallest = e.plan.episodes.iter().copied().min().unwrap_or(0);
    out.push(if met.is_empty() {
        format!(
            "**Issue 12's item 6 target** (on ≥ {:.0}% of seeds: every Table 2 state equal to the solver's memoryless action and decided, no red light in evaluation, and ≥ {:.0}% of the solver's memoryless value) **is met by no cell of this grid.** The most seeds reaching {:.0}% of the memoryless value: {}.",
            100.0 * SEED_TARGET,
            100.0 * VALUE_TARGET,
            100.0 * VALUE_TARGET,
            best_by(e, |c| c.reaches_value).map_or("none".into(), |c| format!(
                "{} ({})",
                of_seeds(c.reaches_value, c.seeds),
                cell_name(e, c)
            ))
        )
    } else {
        format!(
            "**Issue 12's item 6 target is met** by {} of {} cells: {}{}.",
            met.len(),
            e.cells.len(),
            met.iter()
                .map(|c| cell_name(e, c))
                .collect::<Vec<_>>()
                .join("; "),
            if met.iter().any(|c| c.cell.episodes == smallest) {
                format!(" (at {smallest} episodes among them)")
            } else {
                String::new()
            }
        )
    });
    out
}

/// The answer and the table for the terminal.
pub fn terminal(e: &Emergence) -> String {
    let mut doc = Document::new();
    for p in answer(e) {
        doc.paragraph(p.replace("**", ""));
    }
    doc.table(table(e));
    Terminal::default().render(&doc)
}

/// White (0) to dark blue (1).
fn colour(v: f64) -> RGBColor {
    let v = if v.is_finite() {
        v.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let lerp = |a: f64, b: f64| (a + (b - a) * v).round() as u8;
    RGBColor(lerp(247.0, 8.0), lerp(251.0, 48.0), lerp(255.0, 107.0))
}

const PANEL_W: u32 = 250;
const CELL_H: u32 = 34;
const TITLE_H: u32 = 40;

fn panel_h(e: &Emergence) -> u32 {
    60 + CELL_H * e.plan.steps.len() as u32 + 36
}

fn size(e: &Emergence) -> (u32, u32) {
    let cols = e.plan.learners.len().max(1) as u32;
    let rows = e.plan.extras.len().max(1) as u32;
    ((PANEL_W * cols).max(700), TITLE_H + panel_h(e) * rows + 10)
}

/// One heat map figure: learners across, extra settings down, each panel α
/// (rows) × episodes (columns), each cell its fraction of seeds.
fn draw_heat<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    e: &Emergence,
    map: &HeatMap,
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let centre = Pos::new(HPos::Center, VPos::Center);
    let right = Pos::new(HPos::Right, VPos::Center);
    root.draw(&Text::new(
        map.title.to_string(),
        (10, 14),
        ("sans-serif", 15).into_font().color(&BLACK),
    ))?;
    let ph = panel_h(e) as i32;
    let neps = e.plan.episodes.len().max(1) as i32;
    let cell_w = (PANEL_W as i32 - 80) / neps;
    for (ei, extra) in e.plan.extras.iter().enumerate() {
        for (li, learner) in e.plan.learners.iter().enumerate() {
            let x0 = li as i32 * PANEL_W as i32;
            let y0 = TITLE_H as i32 + ei as i32 * ph;
            let label = extra.label();
            root.draw(&Text::new(
                learner.name().to_string(),
                (x0 + 70, y0 + 12),
                ("sans-serif", 14).into_font().color(&BLACK),
            ))?;
            if !label.is_empty() {
                root.draw(&Text::new(
                    label,
                    (x0 + 70, y0 + 30),
                    ("sans-serif", 11).into_font().color(&BLACK),
                ))?;
            }
            let gy = y0 + 48;
            root.draw(&Text::new(
                "α".to_string(),
                (x0 + 20, gy - 8),
                ("sans-serif", 12).into_font().color(&BLACK).pos(centre),
            ))?;
            for (si, step) in e.plan.steps.iter().enumerate() {
                let cy = gy + si as i32 * CELL_H as i32;
                root.draw(&Text::new(
                    step.name(),
                    (x0 + 64, cy + CELL_H as i32 / 2),
                    ("sans-serif", 12).into_font().color(&BLACK).pos(right),
                ))?;
                for (xi, &episodes) in e.plan.episodes.iter().enumerate() {
                    let cx = x0 + 70 + xi as i32 * cell_w;
                    let Some(c) = e.cell(*learner, *step, episodes, ei) else {
                        continue;
                    };
                    let v = (map.value)(c);
                    root.draw(&Rectangle::new(
                        [(cx, cy), (cx + cell_w - 2, cy + CELL_H as i32 - 2)],
                        colour(v).filled(),
                    ))?;
                    let ink = if v > 0.55 { WHITE } else { BLACK };
                    root.draw(&Text::new(
                        of_seeds(v, c.seeds),
                        (cx + cell_w / 2, cy + CELL_H as i32 / 2),
                        ("sans-serif", 13).into_font().color(&ink).pos(centre),
                    ))?;
                }
            }
            let by = gy + e.plan.steps.len() as i32 * CELL_H as i32 + 10;
            for (xi, &episodes) in e.plan.episodes.iter().enumerate() {
                root.draw(&Text::new(
                    episodes.to_string(),
                    (x0 + 70 + xi as i32 * cell_w + cell_w / 2, by),
                    ("sans-serif", 12).into_font().color(&BLACK).pos(centre),
                ))?;
            }
            root.draw(&Text::new(
                "episodes".to_string(),
                (x0 + 70 + (neps * cell_w) / 2, by + 16),
                ("sans-serif", 11).into_font().color(&BLACK).pos(centre),
            ))?;
        }
    }
    root.present()?;
    Ok(())
}

fn write_heat(out: &Path, e: &Emergence, map: &HeatMap) -> Result<()> {
    plot::register_font();
    plot::write_png_svg(
        &out.join(format!("{}.png", map.stem)),
        &out.join(format!("{}.svg", map.stem)),
        size(e),
        |root| draw_heat(&root, e, map),
        |root| draw_heat(&root, e, map),
    )
    .map_err(|err| draw_error(format!("{}: cannot draw {}", out.display(), map.stem), err))
}

/// Draw the heat maps (PNG and SVG) and write `report.md` (the lab wrote the CSV files).
pub fn write(e: &Emergence) -> Result<()> {
    let out = &e.options.out;
    for map in &HEAT_MAPS {
        write_heat(out, e, map)?;
    }
    write_file(out, "report.md", Markdown.render(&document(e)).as_bytes())?;
    Ok(())
}

/// `report.md` as a document: the answer, the solver, the heat maps, the table.
fn document(e: &Emergence) -> Document {
    let b = &e.options.base;
    let mut doc = Document::new();
    doc.heading(
        1,
        "Emergence: when does looking ahead emerge from consequences alone?",
    );
    for p in answer(e) {
        doc.paragraph(p);
    }
    doc.paragraph(format!(
        "Map `{}`, traffic critic (move {}, stop {}, red light {}, off road {}, attention {} per look), γ = {}, {}-step episodes, {} seeds per cell (from seed {}), {} greedy evaluation episodes per seed; α is a constant step size, `1/n^ω` the per-pair schedule; Dyna-Q and prioritized sweeping plan {} model updates per step. A rule's attention (motor) matches when the greedy action of its state (lowest index on ties) attends (moves) as Table 2 says; *decided* is the margin test of the decision statistics (margin over the runner-up > 2 standard errors of their difference); the value is the greedy policy's exact discounted return (`glance solve --policy`) over the solver's best memoryless value for the same rewards and flip probability. Files: emergence.csv (one row per run), summary.csv (one row per cell), solver.csv, and a folder per run under runs/.",
        b.map,
        b.move_reward,
        b.stop_reward,
        b.red_light_reward,
        b.off_road_reward,
        b.attention_reward,
        b.gamma,
        b.episode_steps,
        e.options.seeds,
        b.seed,
        b.eval_episodes,
        b.planning_steps,
    ));
    doc.heading(2, "The exact solver");
    doc.paragraph("Expected discounted return of an evaluation episode; the columns on the right are the best memoryless policy's action in Table 2's states (docs/solver.md).");
    doc.table(solver_table(e));
    doc.heading(2, "Heat maps");
    for map in &HEAT_MAPS {
        doc.image(format!("{}.png", map.stem), map.title);
    }
    doc.heading(2, "Every cell of the grid");
    doc.table(table(e));
    doc
}
