//! The report of `glance experiment road-users`: the answer first (worked out
//! from the numbers), then the arms side by side, where each agent looked in
//! each situation, and the learning curves.

use glance_core::metrics::SITUATIONS;
use glance_lab::folder::write_file;
use glance_lab::road_users::{Agent, ArmSummary, RoadUsers, collision_curve, curve, share};
use glance_lab::stats::{Band, Estimate, MA_WINDOW, moving_average};

use super::reproduce::band_series;
use crate::plot::{self, Panel};
use crate::render::{Document, Markdown, Renderer, Table, Terminal};
use crate::{Result, error::draw_error};

/// The comparison table: one row per arm, intervals as `mean ± half-width`.
pub fn table(r: &RoadUsers) -> Table {
    let mut t = Table::new([
        "arm",
        "seeds",
        "eval reward/step",
        "collisions /100 ep",
        "red lights /100 ep",
        "light entries /100 ep",
        "final reward (last tenth)",
    ]);
    for a in &r.arms {
        t.row([
            a.agent.name(),
            a.runs.len().to_string(),
            a.eval_reward.to_string(),
            one(a.collisions),
            one(a.red_lights),
            one(a.entries),
            a.final_reward.to_string(),
        ]);
    }
    t
}

/// Where each arm looked: situation × attended location, as shares of the
/// situation's steps, and the shares of looks that found the light or traffic.
pub fn looks_table(r: &RoadUsers) -> Table {
    let mut t = Table::new([
        "arm",
        "in view",
        "steps",
        "FL",
        "FF",
        "FR",
        "L",
        "F",
        "R",
        "N",
        "looks on light",
        "looks on traffic",
    ]);
    for a in &r.arms {
        for (s, name) in SITUATIONS.iter().enumerate() {
            let steps = a.looks.steps[s];
            let mut row = vec![a.agent.name(), name.to_string(), steps.to_string()];
            row.extend(a.looks.at[s].iter().map(|&c| pct(share(c, steps))));
            let looks: u64 = a.looks.at[s][..6].iter().sum();
            row.push(pct(share(a.looks.on_light[s], looks)));
            row.push(pct(share(a.looks.on_traffic[s], looks)));
            t.row(row);
        }
    }
    t
}

fn pct(x: f64) -> String {
    format!("{:.0}%", 100.0 * x)
}

fn one(e: Estimate) -> String {
    if e.ci95.is_finite() {
        format!("{:.1} ± {:.1}", e.mean, e.ci95)
    } else {
        format!("{:.1}", e.mean)
    }
}

/// `a` is below `b` by more than both intervals together.
fn clearly_below(a: Estimate, b: Estimate) -> bool {
    let slack = a.ci95.max(0.0) + b.ci95.max(0.0);
    a.mean + if slack.is_finite() { slack } else { 0.0 } < b.mean
}

/// The answer to the experiment's three questions, worked out from its numbers.
pub fn answer(r: &RoadUsers) -> Vec<String> {
    let mut out = Vec::new();
    let k1 = r.arm(Agent::Learned(1));
    let oracle = r.arm(Agent::Oracle);
    let never = r.arm(Agent::AlwaysN);
    let light = r.fixed_light();
    if let (Some(k1), Some(oracle)) = (k1, oracle) {
        let trade = clearly_below(k1.eval_reward, oracle.eval_reward);
        let mut s = format!(
            "**Does one attended cell force a trade-off between the light and the traffic?** {} With one cell the learned agent earns {} per step against the oracle's {}, collides {} times per 100 evaluation episodes (oracle {}), runs {} red lights (oracle {}) and drives into a signalised cross {} times (oracle {}).",
            if trade {
                "Yes: one cell costs reward that seeing everything would earn."
            } else {
                "Not measurably at this budget: one cell earns as much as seeing everything, within the intervals."
            },
            k1.eval_reward,
            oracle.eval_reward,
            one(k1.collisions),
            one(oracle.collisions),
            one(k1.red_lights),
            one(oracle.red_lights),
            one(k1.entries),
            one(oracle.entries),
        );
        if let (Some(never), Some(light)) = (never, light) {
            let _ = std::fmt::Write::write_fmt(
                &mut s,
                format_args!(
                    " Never looking collides {} times and runs {} red lights; always looking at the light's location ({}) collides {} times and runs {} red lights.",
                    one(never.collisions),
                    one(never.red_lights),
                    light.agent.name(),
                    one(light.collisions),
                    one(light.red_lights),
                ),
            );
        }
        out.push(s);
    }
    if let Some(k1) = k1 {
        let both = 3;
        let looks: u64 = k1.looks.at[both][..6].iter().sum();
        let main = |s: usize| {
            let (i, n) = k1.looks.at[s]
                .iter()
                .enumerate()
                .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(&a.0)))
                .map_or((6, 0), |(i, n)| (i, *n));
            let name = glance_world::Attention::from_index(i).map_or("?", |a| a.name());
            format!("{} ({})", name, pct(share(n, k1.looks.steps[s])))
        };
        out.push(format!(
            "**What does the agent learn to look at first?** With one cell, when both a light and a road user are in view its looks find the light {} of the time and the road user {} ({} looks); the location it attends most is {} with a light and a road user in view, {} with a light only, {} with traffic only and {} with neither.",
            pct(share(k1.looks.on_light[both], looks)),
            pct(share(k1.looks.on_traffic[both], looks)),
            looks,
            main(3),
            main(1),
            main(2),
            main(0),
        ));
    }
    let learned: Vec<(usize, &ArmSummary)> = r
        .arms
        .iter()
        .filter_map(|a| match a.agent {
            Agent::Learned(k) => Some((k, a)),
            _ => None,
        })
        .collect();
    if learned.len() > 1 {
        let mut s = String::from("**How much is a second slot worth?**");
        for w in learned.windows(2) {
            let ((ka, a), (kb, b)) = (w[0], w[1]);
            let d = b.eval_reward.mean - a.eval_reward.mean;
            let verdict = if clearly_below(a.eval_reward, b.eval_reward) {
                "clearly more"
            } else if clearly_below(b.eval_reward, a.eval_reward) {
                "clearly less (more states to learn in the same budget)"
            } else {
                "no clear difference"
            };
            let _ = std::fmt::Write::write_fmt(
                &mut s,
                format_args!(
                    " From k = {ka} to k = {kb}: {d:+.3} reward per step ({verdict}; {} → {}), collisions {} → {}, red lights {} → {} per 100 episodes.",
                    a.eval_reward,
                    b.eval_reward,
                    one(a.collisions),
                    one(b.collisions),
                    one(a.red_lights),
                    one(b.red_lights),
                ),
            );
        }
        out.push(s);
    }
    out
}

/// The answer and the table for the terminal.
pub fn terminal(r: &RoadUsers) -> String {
    let mut doc = Document::new();
    for p in answer(r) {
        doc.paragraph(p.replace("**", ""));
    }
    doc.table(table(r));
    Terminal::default().render(&doc)
}

/// Draw the learning curves (PNG and SVG) and write `report.md` (the lab wrote the CSV files).
pub fn write(r: &RoadUsers) -> Result<()> {
    let out = &r.options.out;
    let band = |f: fn(&glance_lab::files::SightRun) -> Vec<f64>, a: &ArmSummary| {
        let ma: Vec<Vec<f64>> = a
            .runs
            .iter()
            .map(|run| moving_average(&f(run), MA_WINDOW))
            .collect();
        Band::of(&ma)
    };
    let panels = [
        Panel {
            title: format!("{MA_WINDOW}-episode average reward per step, mean ± 1 s.d. over seeds"),
            y_label: "avg reward".into(),
            series: r
                .arms
                .iter()
                .enumerate()
                .map(|(i, a)| band_series(&a.agent.name(), &band(curve, a), i))
                .collect(),
        },
        Panel {
            title: format!("{MA_WINDOW}-episode average of collisions per episode while learning"),
            y_label: "collisions".into(),
            series: r
                .arms
                .iter()
                .enumerate()
                .map(|(i, a)| band_series(&a.agent.name(), &band(collision_curve, a), i))
                .collect(),
        },
    ];
    plot::write_curves(
        &out.join("curves.png"),
        &out.join("curves.svg"),
        &format!("road users: learning curves, {} seeds", r.options.seeds),
        &panels,
    )
    .map_err(|e| draw_error(format!("{}: cannot draw the curves", out.display()), e))?;
    write_file(out, "report.md", Markdown.render(&document(r)).as_bytes())?;
    Ok(())
}

/// `report.md` as a document: the answer first, then the tables and the curves.
fn document(r: &RoadUsers) -> Document {
    let b = &r.options.base;
    let mut doc = Document::new();
    doc.heading(
        1,
        "Road users: one attended cell between the light and the traffic",
    );
    for p in answer(r) {
        doc.paragraph(p);
    }
    doc.paragraph(format!(
        "Map `{}`, traffic critic (collision_reward {}, red_light_reward {}, attention_reward {} per attended cell), {} learner, {} seeds per arm, {} episodes of {} steps, {} greedy evaluation episodes per seed. The state on a map with road users is the six occupancy digits, the attended cells and what is on each (9 nothing, 2 red, 3 green, 4 car, 5 pedestrian). learned-kK: the agent chooses sets of at most K cells; always-N never looks; random draws one of the seven attentions each step; fixed-LOC always attends the location where a light facing the agent is most often in view; the oracle sees every cell at no cost. ± is a 95% confidence interval over seeds (Student's t). Files: road-users.csv, runs.csv, looks.csv, curves.csv.",
        b.map,
        b.collision_reward,
        b.red_light_reward,
        b.attention_reward,
        b.learner.name(),
        r.options.seeds,
        b.episodes,
        b.episode_steps,
        b.eval_episodes,
    ));
    doc.table(table(r));
    doc.heading(2, "Where the greedy agents looked");
    doc.paragraph("Per situation (what the field of view held after the move, by ground truth: a light facing the agent, a car or a pedestrian, both, or neither), the share of steps each location was attended (N: nothing), summed over seeds; then the share of attended cells that held the light or a road user.");
    doc.table(looks_table(r));
    doc.image("curves.png", "learning curves");
    doc
}
