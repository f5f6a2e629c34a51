//! The report of `glance reproduce --visual` and a visual run's `vision.md`:
//! the three agents side by side, higher vision's accuracy, the curves and the
//! search arrays.

use std::path::Path;

use glance_core::perception::visual::{Accuracy, VisualParams};
use glance_core::trainer::VisionStats;
use glance_lab::folder::write_file;
use glance_lab::stats::MA_WINDOW;
use glance_lab::visual::VisualSection;
use glance_vision::render::SignClass;

use super::reproduce::band_series;
use super::search::{self, SLOPES_IMAGE};
use crate::plot::{self, Panel};
use crate::{Result, error::draw_error};

fn confusion_md(a: &Accuracy) -> String {
    let classes = &SignClass::ALL[..a.classes.clamp(3, SignClass::COUNT)];
    let mut s = String::from("| truth \\ recognised |");
    for c in classes {
        s.push_str(&format!(" {} |", c.name()));
    }
    s.push_str(&format!("\n|---|{}\n", "---|".repeat(classes.len())));
    for (i, c) in classes.iter().enumerate() {
        s.push_str(&format!("| {} |", c.name()));
        for j in 0..classes.len() {
            s.push_str(&format!(" {} |", a.confusion[i][j]));
        }
        s.push('\n');
    }
    s
}

/// Per class, the share of its test AOIs recognised as it (maps with road users).
fn per_class_md(clean: &Accuracy, noisy: &Accuracy) -> String {
    let mut s = String::from("| class | noise-free | default noise |\n|---|---|---|\n");
    for ((c, n, f), (_, m, g)) in clean.per_class().into_iter().zip(noisy.per_class()) {
        s.push_str(&format!(
            "| {} | {:.2}% of {n} | {:.2}% of {m} |\n",
            c.name(),
            100.0 * f,
            100.0 * g
        ));
    }
    s
}

/// The accuracy paragraph shared by the report and a run's `vision.md`.
pub fn accuracy_md(clean: &Accuracy, noisy: &Accuracy) -> String {
    format!(
        "Higher vision on fresh renders ({} scenes each, six AOIs per scene):\n\n\
         | | sign recognised | occupancy digits | whole layouts |\n|---|---|---|---|\n\
         | noise-free | {:.2}% | {:.2}% | {:.2}% |\n| default noise | {:.2}% | {:.2}% | {:.2}% |\n\n\
         Confusion matrix, noise-free:\n\n{}\nConfusion matrix, default noise:\n\n{}",
        clean.images,
        100.0 * clean.sign,
        100.0 * clean.digits,
        100.0 * clean.layouts,
        100.0 * noisy.sign,
        100.0 * noisy.digits,
        100.0 * noisy.layouts,
        confusion_md(clean),
        confusion_md(noisy)
    )
}

/// `vision.md` of a visual training run.
pub fn run_note(
    world: &str,
    vp: &VisualParams,
    clean: &Accuracy,
    noisy: &Accuracy,
    run: &VisionStats,
) -> String {
    let mut note = format!(
        "# Visual world: {world}\n\nTile {} px ({}×{} image), noise s.d. {}, brightness ×{}–{}, distractor probability {}, prior weight outside the attended tile {}.\n\n{}\n\
         Learning: {} percepts, {} sign digits and {} layouts read differently from the world; the AOI held the light in {} of {} looks with a readable light in view.\n\
         Evaluation: the AOI held the light in {} of {} such looks.\n",
        vp.render.tile,
        vp.render.size().0,
        vp.render.size().1,
        vp.render.noise,
        vp.render.brightness.0,
        vp.render.brightness.1,
        vp.distractor_p,
        vp.outside,
        accuracy_md(clean, noisy),
        run.learning.percepts,
        run.learning.sign_errors,
        run.learning.layout_errors,
        run.learning.aoi_on_light,
        run.learning.looks_with_light,
        run.evaluation.aoi_on_light,
        run.evaluation.looks_with_light,
    );
    if vp.road_users {
        let (l, e) = (&run.learning, &run.evaluation);
        note.push_str(&format!(
            "\n## Road users\n\nThe sensor draws cars (each in the right-hand half of its tile for its direction of travel), crossings and pedestrians;              higher vision tells car and pedestrian besides none, red and green, and a car parked in front of a building is none.              Per class, the share of the test AOIs recognised as it:\n\n{}\n             Content digits read right (against what is on the tile the AOI lay on): learning {} of {} looks, evaluation {} of {};              cars and pedestrians read right: learning {} of {}, evaluation {} of {};              the AOI lay on a car or pedestrian in {} of {} looks with one in view (learning), and on another tile than the attended one in {} of {} looks.\n",
            per_class_md(clean, noisy),
            l.looks - l.sign_errors,
            l.looks,
            e.looks - e.sign_errors,
            e.looks,
            l.road_user_reads_right,
            l.road_user_reads,
            e.road_user_reads_right,
            e.road_user_reads,
            l.aoi_on_road_user,
            l.looks_with_road_user,
            l.aoi_elsewhere,
            l.looks,
        ));
    }
    note
}

/// `visual.md`: the section in Markdown.
pub fn markdown(v: &VisualSection) -> String {
    let mut s = format!(
        "# Visual section: map {}, rule critic, {} seeds × {} episodes\n\n\
             (a) the symbolic agent; (b) the visual agent: rendered field of view → saliency biased by the learned attention → AOI → recogniser, GIST → layout; \
             (c) the bottom-up-only agent: the AOI is at the winner of the unbiased saliency map (attention only says whether to look). \
             Distractor probability {} on plain buildings.\n\n",
        v.map, v.seeds, v.episodes, v.params.distractor_p
    );
    s.push_str("| agent | all Table 2 rows (seeds) |");
    for row in &v.rules {
        s.push_str(&format!(
            " row {} `{}` |",
            row.label,
            glance_core::state::format(row.state)
        ));
    }
    s.push_str(" red lights per seed (eval) | eval reward per step | AOI on the light |\n|");
    s.push_str(&"---|".repeat(5 + v.rules.len()));
    s.push('\n');
    for a in &v.agents {
        s.push_str(&format!(
            "| {} | {} of {} |",
            a.name,
            a.all_rows(&v.rules),
            a.runs.len()
        ));
        for r in a.rows(&v.rules) {
            s.push_str(&format!(" {r} |"));
        }
        s.push_str(&format!(
            " {:.1} | {:.3} | {} |\n",
            a.mean_red_lights(),
            a.mean_eval_reward(),
            a.aoi_on_light()
                .map_or("—".into(), |f| format!("{:.1}%", 100.0 * f))
        ));
    }
    s.push_str("\n![curves](visual-curves.png)\n\n");
    s.push_str(&accuracy_md(&v.clean, &v.noisy));
    s.push_str("\n## Search arrays\n\n");
    s.push_str(&search::markdown(&v.search));
    s.push_str(&format!("\n{SLOPES_IMAGE}\n"));
    s
}

/// What the terminal shows.
pub fn terminal(v: &VisualSection) -> String {
    let mut s = format!(
        "\nvisual section (map {}, rule critic, {} seeds × {} episodes):\n",
        v.map, v.seeds, v.episodes
    );
    for a in &v.agents {
        s.push_str(&format!(
                "  {:<22} all Table 2 rows on {} of {} seeds; rows {:?}; {:.1} red lights per seed; AOI on the light {}\n",
                a.name,
                a.all_rows(&v.rules),
                a.runs.len(),
                a.rows(&v.rules),
                a.mean_red_lights(),
                a.aoi_on_light().map_or("—".into(), |f| format!("{:.1}%", 100.0 * f))
            ));
    }
    s.push_str(&format!(
        "  recogniser {:.2}% noise-free, {:.2}% noisy; occupancy digits {:.2}% / {:.2}%\n",
        100.0 * v.clean.sign,
        100.0 * v.noisy.sign,
        100.0 * v.clean.digits,
        100.0 * v.noisy.digits
    ));
    for r in &v.search.rows {
        s.push_str(&format!(
            "  search, {} target: first fixation on it {:.1}% [{:.1}, {:.1}]; slope {:.3} [{:.3}, {:.3}] fixations per item\n",
            r.kind.name(),
            100.0 * r.rate,
            100.0 * r.rate_ci.0,
            100.0 * r.rate_ci.1,
            r.slope,
            r.slope_ci.0,
            r.slope_ci.1
        ));
    }
    s
}

/// Draw `visual-curves.png`/`.svg` and the search plot, and write
/// `visual.md` and `search.md` (the lab wrote `visual-runs.csv` and `search.csv`).
pub fn write(v: &VisualSection, out: &Path) -> Result<()> {
    let panel = |ma: bool, title: String| Panel {
        title,
        y_label: "avg reward".into(),
        series: v
            .agents
            .iter()
            .enumerate()
            .map(|(i, a)| band_series(a.name, &a.band(ma), i))
            .collect(),
    };
    plot::write_curves(
        &out.join("visual-curves.png"),
        &out.join("visual-curves.svg"),
        &format!(
            "map {} with distractors, rule critic: mean over {} seeds, ±1 s.d.",
            v.map, v.seeds
        ),
        &[
            panel(false, "Average reward per step in each episode".into()),
            panel(true, format!("Average over a {MA_WINDOW}-episode window")),
        ],
    )
    .map_err(|e| {
        draw_error(
            format!("{}: cannot draw the visual curves", out.display()),
            e,
        )
    })?;
    search::write(&v.search, out)?;
    write_file(out, "visual.md", markdown(v).as_bytes())?;
    Ok(())
}
