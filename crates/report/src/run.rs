//! The rendered files of a run folder: `rules.md` (the learned rule table,
//! the rules checked, the evaluation) and `curve.png`/`curve.svg` (Fig. 4 for
//! one run), drawn from the run the lab trained or read back.

use std::path::Path;

use glance_core::critic::Rule;
use glance_core::layout::Layout;
use glance_core::readout::{self, check_rule_in};
use glance_core::trainer::RunResult;
use glance_lab::stats::{MA_WINDOW, curve, moving_average};
use glance_learn::{Decision, QTable};

use crate::plot::{self, PALETTE, Panel, Series};
use crate::render::{Document, Markdown, Renderer, Table};
use crate::{Result, error::draw_error};

/// The learned rule table (the greedy action of every visited state, lowest
/// action index on ties) with the rows of `rules` marked, as a table. Each
/// state shows its greedy action's margin over the runner-up and, when the
/// run kept decision statistics (`decisions`, by state; empty when none),
/// whether that choice is decided or noise: a rule matched by noise is marked so.
pub fn rule_table_of(q: &QTable, decisions: &[Option<Decision>], rules: &[Rule]) -> Result<Table> {
    rule_table_in(&Layout::Paper, q, decisions, rules)
}

/// [`rule_table_of`] for a table of any layout: on a map with road users the
/// states are printed as `1010002@FR` and the last column names the rules
/// file's rules (`Rule`) instead of Table 2.
pub fn rule_table_in(
    layout: &Layout,
    q: &QTable,
    decisions: &[Option<Decision>],
    rules: &[Rule],
) -> Result<Table> {
    let mut t = Table::new([
        "State",
        "Action",
        "Attention",
        "Q-value",
        "Margin",
        "Decided",
        "Visits",
        rules_column(layout),
    ]);
    let cells: Vec<Option<(usize, usize)>> = rules.iter().map(|r| layout.rule_cell(r)).collect();
    for line in readout::rule_table_in(layout, q, decisions)? {
        let code = layout.format_state(line.state);
        let ruled = rules
            .iter()
            .zip(&cells)
            .find(|(_, c)| c.is_some_and(|(s, _)| s == line.state));
        let mark = match ruled {
            Some((rule, _)) => {
                if !check_rule_in(layout, rule, q)?.full() {
                    format!("rule {}: not matched (expects {})", rule.label, rule.action)
                } else if line.decided == Some(false) {
                    format!("rule {}: matched by noise (undecided)", rule.label)
                } else {
                    format!("rule {}: matched", rule.label)
                }
            }
            None => String::new(),
        };
        let decided = match line.decided {
            Some(true) => "yes",
            Some(false) => "no",
            None => "–",
        };
        t.row([
            code,
            line.motor.to_string(),
            line.look.name(),
            format!("{:.3}", line.q),
            format!("{:.3}", line.margin),
            decided.to_string(),
            line.visits.to_string(),
            mark,
        ]);
    }
    for (rule, cell) in rules.iter().zip(&cells) {
        if !check_rule_in(layout, rule, q)?.visited {
            let why = if cell.is_some() {
                "never visited"
            } else {
                "not a state of this sight"
            };
            t.row([
                rule_state(layout, rule),
                "–".into(),
                "–".into(),
                "–".into(),
                "–".into(),
                "–".into(),
                "0".into(),
                format!("rule {}: not matched ({why})", rule.label),
            ]);
        }
    }
    Ok(t)
}

/// The header of a rule table's last column: `Table 2` on the paper's states.
pub fn rules_column(layout: &Layout) -> &'static str {
    if layout.is_paper() { "Table 2" } else { "Rule" }
}

/// A rule's state as the rules file writes it.
pub fn rule_state(layout: &Layout, rule: &Rule) -> String {
    layout.rules_format().format(rule.state)
}

/// `rules.md` of a run as a document.
pub fn rules_document(run: &RunResult, rules: &[Rule]) -> Result<Document> {
    rules_document_in(&Layout::Paper, run, rules)
}

/// `rules.md` of a run of any layout: the learned rule table, the rules
/// checked (Table 2, or the rules file of a map with road users) and the
/// evaluation (with its collisions on a map with road users).
pub fn rules_document_in(layout: &Layout, run: &RunResult, rules: &[Rule]) -> Result<Document> {
    let c = &run.config;
    let mut doc = Document::new();
    doc.heading(
        1,
        format!(
            "Learned rules: map {}, {} critic, seed {}",
            c.map,
            c.critic.name(),
            c.seed
        ),
    );
    if layout.fits(run.q.n_states(), run.q.n_actions()) {
        doc.paragraph("The greedy action of every visited state (lowest action index on ties).")
            .table(rule_table_in(layout, &run.q, &run.decisions, rules)?);
        if layout.is_paper() {
            doc.heading(2, "Table 2");
        } else {
            doc.heading(2, "Rules").paragraph(
                "The rules file's rules (by default rules/road-users.toml), over the states of a map with road users: six occupancy digits, then the attended cell and what is on it (2 red, 3 green, 4 car, 5 pedestrian, 9 nothing).",
            );
        }
        let mut t = Table::new(["Rule", "State", "Expected", "Motor", "Attention"]);
        let yes = |b: bool| if b { "matched" } else { "not matched" };
        for rule in rules {
            let m = check_rule_in(layout, rule, &run.q)?;
            t.row([
                rule.label.clone(),
                rule_state(layout, rule),
                rule.action.to_string(),
                yes(m.motor).into(),
                yes(m.attention).into(),
            ]);
        }
        doc.table(t);
    }
    let collisions = if layout.is_paper() {
        String::new()
    } else {
        format!(", collisions with road users {}", run.eval.collisions)
    };
    doc.heading(2, "Evaluation").paragraph(format!(
        "{} greedy episodes: average reward per step {:.4}, off-road moves {}, red lights run {} in {} entries into signalised intersections{collisions}.",
        run.eval.episodes, run.eval.avg_reward, run.eval.off_road, run.eval.red_lights, run.eval.signal_entries
    ));
    Ok(doc)
}

/// The two panels of Fig. 4 for one run.
pub fn run_panels(run: &RunResult) -> Vec<Panel> {
    let avg = curve(run);
    let ma = moving_average(&avg, MA_WINDOW);
    let series = |label: &str, mean: Vec<f64>| Series {
        label: label.into(),
        mean,
        band: None,
        color: PALETTE[0],
    };
    vec![
        Panel {
            title: "Average reward per step in each episode".into(),
            y_label: "avg reward".into(),
            series: vec![series(&format!("seed {}", run.config.seed), avg)],
        },
        Panel {
            title: format!("Average over a {MA_WINDOW}-episode window"),
            y_label: "avg reward".into(),
            series: vec![series(&format!("seed {}", run.config.seed), ma)],
        },
    ]
}

/// Write `rules.md` and `curve.png`/`curve.svg` of a run of `layout` into its folder.
pub fn write_run(dir: &Path, layout: &Layout, run: &RunResult, rules: &[Rule]) -> Result<()> {
    let md = Markdown.render(&rules_document_in(layout, run, rules)?);
    glance_lab::folder::write_file(dir, "rules.md", md.as_bytes())?;
    let title = format!(
        "map {}, {} critic, seed {}",
        run.config.map,
        run.config.critic.name(),
        run.config.seed
    );
    plot::write_curves(
        &dir.join("curve.png"),
        &dir.join("curve.svg"),
        &title,
        &run_panels(run),
    )
    .map_err(|e| {
        draw_error(
            format!("{}: cannot draw the learning curve", dir.display()),
            e,
        )
    })
}

/// Draw `rules.md` and the curve of every finished Q-table run folder at or
/// below `dir` that lacks them (the lab writes the data as each run finishes;
/// this adds what people read), in parallel. Returns how many were drawn.
pub fn render_runs(dir: &Path) -> Result<usize> {
    use rayon::prelude::*;
    let todo: Vec<std::path::PathBuf> = crate::html::find_runs(dir)
        .into_iter()
        .map(|rel| dir.join(rel))
        .filter(|run| {
            !["rules.md", "curve.png", "curve.svg"]
                .iter()
                .all(|f| run.join(f).exists())
        })
        .collect();
    todo.par_iter()
        .map(|run_dir| -> Result<()> {
            let config = glance_core::config::Config::from_file(&run_dir.join("config.toml"))?;
            let (run, layout) = glance_lab::files::read_run_layout(run_dir, &config)?;
            let rules = glance_core::setup::load_rules_for(&config.rules, layout.rules_format())?;
            write_run(run_dir, &layout, &run, &rules)
        })
        .collect::<Result<Vec<()>>>()?;
    Ok(todo.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use glance_core::readout::decisions_of;
    use glance_core::setup::stream;
    use glance_core::state;
    use glance_learn::{Agent, AgentParams, Learner};
    use glance_world::Action;

    /// A rule whose state's greedy action equals it only because the lights'
    /// (here: a generator's) noise put it on top reads "matched by noise
    /// (undecided)"; a rule with a clear lead reads "matched", decided.
    #[test]
    fn a_rule_matched_by_noise_is_shown_undecided() {
        let params = AgentParams {
            track_stats: true,
            ..AgentParams::default()
        };
        let mut agent = Agent::new(&params, state::N_STATES, Action::COUNT).unwrap();
        let mut rng = stream(7, 1);
        let noisy = state::parse("0001019").unwrap();
        let clear = state::parse("1010002").unwrap();
        let sink = state::parse("0000009").unwrap();
        // Rewards of mean 0 and sd ≈ 0.58 for every action of the noisy state.
        let mut lcg: u64 = 12345;
        let mut noise = || {
            lcg = lcg
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (lcg >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for _ in 0..40 {
            for a in 0..Action::COUNT {
                agent.learn(noisy, a, noise(), sink, &mut rng);
                let good = Action::parse("N+FR").unwrap().index();
                agent.learn(clear, a, if a == good { 1.0 } else { 0.0 }, sink, &mut rng);
            }
        }
        let q = agent.q().clone();
        let by_noise = Action::from_index(q.greedy(noisy)).unwrap();
        let rule = |label: &str, s: usize, action: Action| Rule {
            label: label.into(),
            state: s,
            action,
            reward: 3.0,
            comment: String::new(),
        };
        let rules = [
            rule("1", noisy, by_noise),
            rule("2", clear, Action::parse("N+FR").unwrap()),
        ];
        let decisions = decisions_of(&agent);
        let t = rule_table_of(&q, &decisions, &rules).unwrap();
        let row = |code: &str| {
            t.rows
                .iter()
                .find(|r| r[0] == code)
                .cloned()
                .unwrap_or_default()
        };
        let n = row("0001019");
        assert_eq!(n[5], "no", "{n:?}");
        assert_eq!(n[7], "rule 1: matched by noise (undecided)", "{n:?}");
        let c = row("1010002");
        assert_eq!(c[5], "yes", "{c:?}");
        assert_eq!(c[7], "rule 2: matched", "{c:?}");
        // Without statistics the same table cannot say.
        let t = rule_table_of(&q, &[], &rules).unwrap();
        assert!(t.rows.iter().all(|r| r[5] == "–"));
        assert!(t.rows[0][7].ends_with("matched"));
    }
}
