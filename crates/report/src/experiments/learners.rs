//! The report of `glance experiment learners`: every learner and baseline
//! side by side (the table first), and their curves.

use std::fmt::Write as _;

use glance_core::config::{CriticKind, LearnerKind};
use glance_lab::learners::Learners;
use glance_lab::stats::{Estimate, MA_WINDOW, final_reward};

use super::{reproduce::band_series, write_reports};
use crate::Result;
use crate::plot::Panel;
use crate::render::{Document, Renderer, Table, Terminal};

/// The comparison table: one row per (learner, critic).
pub fn table(l: &Learners) -> Table {
    Table {
        head: head(l),
        rows: rows(l),
    }
}

/// One row per (learner, critic): rewards with 95% intervals, evaluation,
/// Table 2 recovery; with the visual arms, how often the AOI held the light.
fn rows(l: &Learners) -> Vec<Vec<String>> {
    l.every_arm()
        .into_iter()
        .map(|(kind, c, aoi)| {
            let finals: Vec<f64> = c.runs.iter().map(final_reward).collect();
            let evals: Vec<f64> = c.runs.iter().map(|r| r.eval.avg_reward).collect();
            let reds: Vec<f64> = c.runs.iter().map(|r| r.eval.red_lights as f64).collect();
            let mut row = vec![
                kind.to_string(),
                c.critic.name().to_string(),
                c.runs.len().to_string(),
                Estimate::of(&finals).to_string(),
                Estimate::of(&evals).to_string(),
                Estimate::of(&reds).to_string(),
                format!("{}/{}", c.no_red_seeds, c.runs.len()),
                format!("{:.0}", c.mean_signal_entries),
            ];
            for rec in &c.recovery {
                // No seed on the paper's states (the oracle): Table 2 does not apply.
                if rec.seeds == 0 {
                    row.extend(["–".to_string(), "–".to_string()]);
                } else {
                    row.push(format!("{}/{}", rec.motor, rec.seeds));
                    row.push(format!("{}/{}", rec.attention, rec.seeds));
                }
            }
            if l.visual.is_some() {
                row.push(match aoi {
                    None => "–".into(),
                    Some((_, 0)) => "no looks".into(),
                    Some((f, looks)) => format!("{:.1}% of {looks}", 100.0 * f),
                });
            }
            row
        })
        .collect()
}

fn head(l: &Learners) -> Vec<String> {
    let mut h: Vec<String> = [
        "learner",
        "critic",
        "seeds",
        "final reward",
        "eval reward",
        "eval red lights",
        "seeds with no red",
        "light entries",
    ]
    .map(String::from)
    .to_vec();
    for row in &l.rules {
        h.push(format!("rule {} motor", row.label));
        h.push(format!("rule {} attention", row.label));
    }
    if l.visual.is_some() {
        h.push("AOI on the light".into());
    }
    h
}

/// The table for the terminal.
pub fn terminal(l: &Learners) -> String {
    let mut doc = Document::new();
    doc.table(table(l));
    Terminal::default().render(&doc)
}

/// Which panel of the curves an arm is drawn in.
#[derive(Clone, Copy, PartialEq, Eq)]
enum ArmGroup {
    Learner,
    Baseline,
    Visual,
}

impl ArmGroup {
    fn of(kind: &str) -> ArmGroup {
        if kind.starts_with("visual") {
            ArmGroup::Visual
        } else if LearnerKind::ALL.iter().any(|k| k.name() == kind) {
            ArmGroup::Learner
        } else {
            ArmGroup::Baseline
        }
    }
}

/// Draw the curves and write `report.md` (the lab wrote `learners.csv`).
pub fn write(l: &Learners) -> Result<()> {
    let out = &l.options.out;
    // Small multiples: per critic, the learners in one panel and the
    // baselines (and the visual arms) each in their own, with Q-learning
    // repeated as the reference, so that no panel overlays more than five
    // curves; an arm keeps its colour in every panel.
    let mut panels: Vec<Panel> = Vec::new();
    for critic in [CriticKind::Rules, CriticKind::Traffic] {
        let arms: Vec<_> = l
            .every_arm()
            .into_iter()
            .filter(|(_, c, _)| c.critic == critic)
            .collect();
        for (group, wanted) in [
            ("learners", ArmGroup::Learner),
            ("baselines against Q-learning", ArmGroup::Baseline),
            ("visual arms against Q-learning", ArmGroup::Visual),
        ] {
            let series: Vec<_> = arms
                .iter()
                .enumerate()
                .filter(|(_, (kind, _, _))| {
                    let g = ArmGroup::of(kind);
                    g == wanted || (wanted != ArmGroup::Learner && *kind == "q-learning")
                })
                .map(|(i, (kind, c, _))| band_series(kind, &c.curve_ma, i))
                .collect();
            if series.len() > usize::from(wanted != ArmGroup::Learner) {
                panels.push(Panel {
                    title: format!(
                        "{} critic: {group} (mean ± 1 s.d. over seeds)",
                        critic.name()
                    ),
                    y_label: format!("{MA_WINDOW}-episode avg reward"),
                    series,
                });
            }
        }
    }
    let title = format!(
        "every learner on map {}, {} seeds",
        l.options.base.map, l.options.seeds
    );
    let mut intro = format!(
        "Every learner on map `{}` under both critics, {} seeds each (α = {}, γ = {}, λ = {} for Q(λ), {} episodes of {} steps). Rewards are average reward per step: the final one over the last tenth of the episodes, the evaluation one over {} greedy episodes; ± is a 95% confidence interval over seeds (Student's t). Rule columns count the seeds whose greedy policy matches Table 2's motor action and attention. The oracle (Q-learning that reads every sign in view, with no attention to choose or pay for) runs under the traffic critic only, and its rule columns are – : Table 2 names the paper's seven-digit states, which it does not have.",
        l.options.base.map,
        l.options.seeds,
        l.options.base.alpha,
        l.options.base.gamma,
        l.options.base.lambda,
        l.options.base.episodes,
        l.options.base.episode_steps,
        l.options.base.eval_episodes
    );
    if let Some(v) = &l.visual {
        let _ = write!(
            intro,
            " The visual arms (`--visual`) are Q-learning from rendered pixels of the same map, a distractor (billboard or car) on a plain building with probability {}: `visual-top-down` biases the saliency map toward the attended location (the paper's model), `visual-bottom-up` puts the AOI at the winner of the unbiased map (its attention only says whether to look); {} seeds × {} episodes each (their own budget, so their final reward is over the last tenth of {} episodes), evaluated over the same {} greedy episodes. AOI on the light: of the greedy looks with a readable light in view (their number after “of”), the share whose AOI held it.",
            v.params.distractor_p,
            v.budget.seeds,
            v.budget.episodes,
            v.budget.episodes,
            l.options.base.eval_episodes
        );
    }
    write_reports(
        out,
        &panels,
        &title,
        "glance experiment learners",
        &intro,
        table(l),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_panel_of_the_curves_overlays_more_than_five_arms() {
        // Every arm the experiment can have, with --visual.
        let kinds: Vec<&str> = LearnerKind::ALL
            .iter()
            .map(|k| k.name())
            .chain([
                "random-attention",
                "always-FR",
                "always-N",
                "oracle",
                "visual-top-down",
                "visual-bottom-up",
            ])
            .collect();
        for wanted in [ArmGroup::Learner, ArmGroup::Baseline, ArmGroup::Visual] {
            let n = kinds
                .iter()
                .filter(|k| {
                    ArmGroup::of(k) == wanted
                        || (wanted != ArmGroup::Learner && **k == "q-learning")
                })
                .count();
            assert!((2..=5).contains(&n), "a panel of {n} curves");
        }
    }
}
