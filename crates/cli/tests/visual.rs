//! The visual loop (issue 3): higher vision's accuracy against the renderer's
//! ground truth, and an agent that learns Table 2 from pixels.

mod common;

use std::sync::{Arc, OnceLock};

use glance::config::Config;
use glance::readout::check_table2;
use glance::run::Setup;
use glance::visual::{AttentionMode, Classifiers, VisualParams, train};
use glance_vision::render::RenderParams;
use rayon::prelude::*;

fn classifiers() -> Arc<Classifiers> {
    static C: OnceLock<Arc<Classifiers>> = OnceLock::new();
    C.get_or_init(|| Arc::new(Classifiers::train(&VisualParams::default(), 1).unwrap()))
        .clone()
}

#[test]
fn recogniser_and_layout_are_accurate_on_fresh_renders() {
    let vp = VisualParams::default();
    let c = classifiers();
    let clean = c.accuracy(&vp, &RenderParams::clean(32), 400, 77).unwrap();
    let noisy = c.accuracy(&vp, &vp.render, 400, 78).unwrap();
    println!("noise-free {clean:?}\ndefault noise {noisy:?}");
    assert!(clean.sign >= 0.99, "{clean:?}");
    assert!(noisy.sign >= 0.95, "{noisy:?}");
    assert!(clean.digits >= 0.99 && clean.layouts >= 0.95, "{clean:?}");
    assert!(noisy.digits >= 0.95, "{noisy:?}");
}

/// Small budget on map a: (episodes, seeds).
const EPISODES: usize = 400;
const STEPS: usize = 60;
const SEEDS: u64 = 10;
/// Probability that a plain building carries a billboard or a car.
const DISTRACTORS: f32 = 1.0;

fn runs(mode: AttentionMode, seeds: u64) -> Vec<glance::visual::VisualRun> {
    let c = classifiers();
    // Every plain building carries a distractor, so that the unbiased
    // winner is often not the light.
    let vp = VisualParams {
        mode,
        distractor_p: DISTRACTORS,
        ..VisualParams::default()
    };
    (1..=seeds)
        .into_par_iter()
        .map(|seed| {
            let config = Config {
                map: "a".into(),
                episodes: EPISODES,
                episode_steps: STEPS,
                eval_episodes: 20,
                seed,
                ..Config::default()
            };
            let setup = Setup::new(config).unwrap();
            train(&setup, &vp, &c, &|| {}).unwrap()
        })
        .collect()
}

#[test]
fn the_visual_agent_learns_table2_and_bottom_up_attention_does_worse() {
    let top = runs(AttentionMode::TopDown, SEEDS);
    let mut full = 0;
    for r in &top {
        let m = check_table2(&r.run.q);
        println!(
            "top-down seed {}: {:?} stats {:?}",
            r.run.config.seed,
            m.iter().map(|m| m.full()).collect::<Vec<_>>(),
            r.stats
        );
        full += m.iter().all(|m| m.full()) as usize;
    }
    assert!(full >= 8, "all Table 2 rows on {full} of {SEEDS} seeds");
    let bottom = runs(AttentionMode::BottomUp, 5);
    let rows = |rs: &[glance::visual::VisualRun]| -> usize {
        rs.iter()
            .map(|r| check_table2(&r.run.q).iter().filter(|m| m.full()).count())
            .sum()
    };
    let reds = |rs: &[glance::visual::VisualRun]| -> f64 {
        rs.iter().map(|r| r.run.eval.red_lights as f64).sum::<f64>() / rs.len() as f64
    };
    let (rt, rb) = (
        rows(&top) as f64 / top.len() as f64,
        rows(&bottom) as f64 / bottom.len() as f64,
    );
    // Of the greedy looks with a readable light in view, the fraction whose AOI held it.
    let aoi = |rs: &[glance::visual::VisualRun]| -> f64 {
        let on: u64 = rs.iter().map(|r| r.eval_stats.aoi_on_light).sum();
        let looks: u64 = rs.iter().map(|r| r.eval_stats.looks_with_light).sum();
        on as f64 / looks.max(1) as f64
    };
    let reward = |rs: &[glance::visual::VisualRun]| -> f64 {
        rs.iter().map(|r| r.run.eval.avg_reward).sum::<f64>() / rs.len() as f64
    };
    println!(
        "Table 2 rows per seed: top-down {rt:.2}, bottom-up {rb:.2}; red lights per seed in evaluation: top-down {:.2}, bottom-up {:.2}; \
         AOI on the light: top-down {:.3}, bottom-up {:.3}; eval reward per step: top-down {:.3}, bottom-up {:.3}",
        reds(&top),
        reds(&bottom),
        aoi(&top),
        aoi(&bottom),
        reward(&top),
        reward(&bottom)
    );
    // The stated margins, with a distractor on every plain building: the
    // bottom-up-only agent recovers at least one Table 2 row fewer per seed,
    // or runs at least one more red light per seed (20 greedy episodes),
    // than the top-down agent; and its AOI holds the light in at least one
    // percentage point fewer of the looks with a readable light in view.
    assert!(
        common::bottom_up_does_worse((rt, reds(&top)), (rb, reds(&bottom))),
        "bottom-up rows {rb}, red lights {}; top-down rows {rt}, red lights {}",
        reds(&bottom),
        reds(&top)
    );
    assert!(
        aoi(&bottom) <= aoi(&top) - 0.01,
        "AOI on the light: bottom-up {}, top-down {}",
        aoi(&bottom),
        aoi(&top)
    );
}
