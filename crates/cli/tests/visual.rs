//! The visual loop (issue 3): higher vision's accuracy against the renderer's
//! ground truth, and an agent that learns Table 2 from pixels.

mod common;

use std::sync::{Arc, OnceLock};

use glance_core::config::{Config, PerceptionKind};
use glance_core::critic::{Rule, table2};
use glance_core::perception::visual::{AttentionMode, Classifiers, VisualParams};
use glance_core::readout::{RowMatch, check_rules};
use glance_core::setup::Setup;
use glance_core::trainer::{RunResult, VisionStats, train};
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
const DISTRACTORS: f64 = 1.0;

/// A visual run and what its attention did.
struct VisualRun {
    run: RunResult,
    stats: VisionStats,
}

fn check_table2(q: &glance_learn::QTable) -> Vec<RowMatch> {
    let rules: Vec<Rule> = table2();
    check_rules(&rules, q).unwrap()
}

fn runs(mode: AttentionMode, seeds: u64) -> Vec<VisualRun> {
    let c = classifiers();
    let perception = match mode {
        AttentionMode::TopDown => PerceptionKind::Visual,
        AttentionMode::BottomUp => PerceptionKind::VisualBottomUp,
    };
    (1..=seeds)
        .into_par_iter()
        .map(|seed| {
            // Every plain building carries a distractor, so that the unbiased
            // winner is often not the light.
            let config = Config {
                map: "a".into(),
                episodes: EPISODES,
                episode_steps: STEPS,
                eval_episodes: 20,
                seed,
                perception,
                distractor_p: DISTRACTORS,
                ..Config::default()
            };
            let setup = Setup::with_classifiers(config, c.clone()).unwrap();
            let vp = setup.visual_params();
            assert_eq!(
                vp,
                VisualParams {
                    mode,
                    distractor_p: DISTRACTORS as f32,
                    ..VisualParams::default()
                }
            );
            let run = train(&setup, &|| {}).unwrap();
            let stats = run
                .vision
                .expect("a visual run keeps its attention's statistics");
            VisualRun { run, stats }
        })
        .collect()
}

#[test]
fn the_visual_agent_learns_table2_top_down_and_bottom_up_alike_on_its_own_scenes() {
    let top = runs(AttentionMode::TopDown, SEEDS);
    let mut full = 0;
    for r in &top {
        let m = check_table2(&r.run.q);
        println!(
            "top-down seed {}: {:?} stats {:?}",
            r.run.config.seed,
            m.iter().map(|m| m.full()).collect::<Vec<_>>(),
            r.stats.learning
        );
        full += m.iter().all(|m| m.full()) as usize;
    }
    assert!(full >= 8, "all Table 2 rows on {full} of {SEEDS} seeds");
    let bottom = runs(AttentionMode::BottomUp, 5);
    let rows = |rs: &[VisualRun]| -> usize {
        rs.iter()
            .map(|r| check_table2(&r.run.q).iter().filter(|m| m.full()).count())
            .sum()
    };
    let reds = |rs: &[VisualRun]| -> f64 {
        rs.iter().map(|r| r.run.eval.red_lights as f64).sum::<f64>() / rs.len() as f64
    };
    let (rt, rb) = (
        rows(&top) as f64 / top.len() as f64,
        rows(&bottom) as f64 / bottom.len() as f64,
    );
    // Of the greedy looks with a readable light in view, the fraction whose AOI held it.
    let aoi = |rs: &[VisualRun]| -> f64 {
        let on: u64 = rs.iter().map(|r| r.stats.evaluation.aoi_on_light).sum();
        let looks: u64 = rs.iter().map(|r| r.stats.evaluation.looks_with_light).sum();
        on as f64 / looks.max(1) as f64
    };
    let reward = |rs: &[VisualRun]| -> f64 {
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
    // With the Gabor orientation channel (issue 16) the lit light is the
    // unbiased winner in almost every scene the agent meets at a crossing
    // (the tiles around it are road), so the bottom-up-only agent learns
    // Table 2 too. Measured 2026-12-18: on its 5 seeds all four rows, 1.0 red
    // lights per seed, its AOI on the light in 99.9% of the looks (top-down:
    // all four rows on 10 of 10 seeds, 0.7 red lights, 99.8%).
    // What top-down attention buys when distractors do compete is measured
    // without learning in glance-vision's tests/saliency.rs. Stated margins:
    // the bottom-up agent still learns at least three rows per seed, and its
    // AOI never holds the light more often than top-down's beyond half a
    // percentage point.
    assert!(rb >= 3.0, "bottom-up rows per seed {rb}");
    assert!(
        aoi(&bottom) <= aoi(&top) + 0.005,
        "AOI on the light: bottom-up {}, top-down {}",
        aoi(&bottom),
        aoi(&top)
    );
}
