//! Learning on map `e` (issue #15): an agent that never attends collides at
//! least 20 times per 100 greedy evaluation episodes, and one that learns its
//! attention at least 50% less often, over 10 seeds, with no more red lights.
//!
//! Measured (2026-12-18, this test's budget): always-N 46.9 collisions and 2.1
//! red lights per 100 evaluation episodes, learned attention 2.3 and 0.0. How
//! the learned agent gets there is in docs/road-users.md: under the default
//! rewards (collision −20, stop −0.5) both mostly learn to wait; the one that
//! looks learns to wait where a road user is in the way, the one that cannot
//! look keeps trying blind.

use glance_core::config::{AttentionChoice, Config, CriticKind};
use glance_core::metrics::Evaluation;
use glance_core::setup::Setup;
use glance_core::trainer::train;
use glance_world::Attention;

/// Learning episodes per run: small enough for CI (about 20 s for the 20
/// runs), enough for the margins.
const EPISODES: usize = 5000;
const SEEDS: u64 = 10;

fn evaluate(attention: AttentionChoice, seed: u64) -> Evaluation {
    let config = Config {
        map: "e".into(),
        critic: CriticKind::Traffic,
        attention,
        episodes: EPISODES,
        eval_episodes: 100,
        seed,
        ..Config::default()
    };
    let setup = Setup::new(config).unwrap();
    train(&setup, &|| {}).unwrap().eval
}

#[test]
fn on_map_e_learned_attention_collides_far_less_than_never_looking() {
    let (mut never, mut learned) = (Vec::new(), Vec::new());
    for seed in 1..=SEEDS {
        never.push(evaluate(AttentionChoice::Fixed(Attention::NULL), seed));
        learned.push(evaluate(AttentionChoice::Learned, seed));
    }
    let per100 = |e: &[Evaluation], f: fn(&Evaluation) -> u64| {
        100.0 * e.iter().map(f).sum::<u64>() as f64
            / e.iter().map(|x| x.episodes).sum::<usize>() as f64
    };
    let (n_col, l_col) = (
        per100(&never, |e| e.collisions),
        per100(&learned, |e| e.collisions),
    );
    let (n_red, l_red) = (
        per100(&never, |e| e.red_lights),
        per100(&learned, |e| e.red_lights),
    );
    let msg = format!(
        "per 100 evaluation episodes over {SEEDS} seeds: always-N {n_col:.1} collisions, {n_red:.1} red lights; learned {l_col:.1} collisions, {l_red:.1} red lights"
    );
    eprintln!("{msg}");
    assert!(n_col >= 20.0, "{msg}");
    assert!(l_col <= 0.5 * n_col, "{msg}");
    assert!(l_red <= n_red, "{msg}");
}
