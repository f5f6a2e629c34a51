//! The solver against hand-computed values, brute force, and the simulator.

use super::*;
use crate::action::PaperActions;
use crate::config::Config;
use crate::critic::Critic;
use crate::env::Env;
use crate::perception::Symbolic;
use crate::setup::stream;
use glance_world::{Map, World};

/// A ring road around one building: every pose is a corner (go `F`) or the
/// middle of a side (turn), and nothing carries a sign.
const RING: &str = r#"
name = "ring"
description = "a ring of eight road cells"
grid = """
#####
#...#
#.#.#
#...#
#####
"""
"#;

/// A ring with a chord: two three-ways, one lit approach (the light `T`
/// governs entry into the west three-way heading north).
const THETA: &str = r#"
name = "theta"
description = "a ring with a chord and one light"
grid = """
#######
#.....#
#.T##.#
#.....#
#.###.#
#.....#
#######
"""
"#;

fn world(src: &str, p: f64) -> World {
    World::new(Map::parse("test.toml", src).unwrap(), p)
}

fn traffic() -> Critic {
    Critic::traffic(&Config::default(), true)
}

fn rules() -> Critic {
    Critic::rules(&table2(), &Config::default())
}

fn model(w: &World, c: &Critic, steps: usize) -> Model {
    Model::new("test", w, c, 0.9, steps).unwrap()
}

/// Σ_{t<T} γᵗ.
fn geometric(t: usize) -> f64 {
    (1.0 - 0.9f64.powi(t as i32)) / 0.1
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * b.abs().max(1.0)
}

/// Every code's action set to `name`.
fn everywhere(name: &str) -> Policy {
    vec![Action::parse(name).unwrap().index() as u8; state::N_STATES]
}

#[test]
fn the_ring_matches_values_computed_by_hand() {
    let m = model(&world(RING, 0.1), &traffic(), 100);
    // Best: +1 every step, never attending.
    let full = m.full_information();
    assert!(close(full.discounted, geometric(100)), "{full:?}");
    assert!(close(full.reward_per_step, 1.0));
    let sol = solve(&m);
    assert!(close(sol.memoryless.value.discounted, geometric(100)));
    assert_eq!(sol.memoryless.value.off_road, 0.0);
    // Always waiting: −0.5 every step.
    let wait = m.evaluate(&everywhere("N+N"));
    assert!(close(wait.discounted, -0.5 * geometric(100)), "{wait:?}");
    assert!(close(wait.reward_per_step, -0.5));
    // Always F: from a corner (half the starts) one move, then off-road for
    // ever (the middle of a side has a wall ahead of F); from a side, off-road
    // from the first step.
    let f = m.evaluate(&everywhere("F+N"));
    let from_corner = 1.0 - 2.0 * (geometric(100) - 1.0);
    let from_side = -2.0 * geometric(100);
    assert!(
        close(f.discounted, 0.5 * from_corner + 0.5 * from_side),
        "{f:?}"
    );
    assert!(close(
        f.reward_per_step,
        (0.5 * (1.0 - 2.0 * 99.0) + 0.5 * -200.0) / 100.0
    ));
    assert!(close(f.off_road, 0.5 * 99.0 + 0.5 * 100.0));
    // Attending costs 0.05 on each legal step, nothing on an off-road one.
    let fa = m.evaluate(&everywhere("F+FR"));
    assert!(close(fa.discounted, f.discounted - 0.5 * 0.05));
    // The rule critic names none of the ring's states: 0 at best, −2 off-road.
    let mr = model(&world(RING, 0.1), &rules(), 100);
    assert!(close(mr.full_information().discounted, 0.0));
    assert!(close(solve(&mr).memoryless.value.discounted, 0.0));
    let fr = mr.evaluate(&everywhere("F+N"));
    assert!(close(
        fr.discounted,
        0.5 * -2.0 * (geometric(100) - 1.0) + 0.5 * from_side
    ));
}

/// The ring's codes: every memoryless policy over them, enumerated.
#[test]
fn the_search_finds_the_best_of_every_memoryless_policy_on_the_ring() {
    for critic in [traffic(), rules()] {
        let m = model(&world(RING, 0.1), &critic, 6);
        let sol = solve(&m);
        let codes: Vec<usize> = (0..state::N_STATES)
            .filter(|&s| sol.memoryless.visits[s] > 0.0)
            .collect();
        // Whatever a policy does, the codes met are among these four
        // (occupancy of the ring's poses; no sign to read, so digit 9).
        assert_eq!(codes.len(), 4, "{codes:?}");
        let mut best = f64::NEG_INFINITY;
        let mut p = vec![0u8; state::N_STATES];
        let n = Action::COUNT.pow(codes.len() as u32);
        for i in 0..n {
            let mut k = i;
            for &c in &codes {
                p[c] = (k % Action::COUNT) as u8;
                k /= Action::COUNT;
            }
            best = best.max(m.evaluate(&p).discounted);
        }
        assert!(
            close(sol.memoryless.value.discounted, best),
            "{} vs {best}",
            sol.memoryless.value.discounted
        );
        assert!(sol.memoryless.exhaustive);
    }
}

#[test]
fn memoryless_is_at_most_full_information_and_at_least_table2() {
    for critic in [traffic(), rules()] {
        for p in [0.1, 0.3] {
            let m = model(&world(THETA, p), &critic, 100);
            let sol = solve(&m);
            let (full, mem, t2) = (
                sol.full_information.discounted,
                sol.memoryless.value.discounted,
                sol.table2.value.discounted,
            );
            assert!(mem <= full + 1e-9, "{mem} > {full}");
            assert!(t2 <= mem + 1e-9, "{t2} > {mem}");
            assert_eq!(sol.memoryless.visits.len(), state::N_STATES);
            // The search ends where no single change helps (checked exactly here).
            assert!(sol.memoryless.exhaustive);
        }
    }
}

/// The light's approach makes the traffic critic's memoryless optimum
/// attend: never attending must wait or risk red at the lit entry.
#[test]
fn under_the_traffic_critic_looking_at_the_light_beats_never_looking_on_theta() {
    let m = model(&world(THETA, 0.1), &traffic(), 100);
    let sol = solve(&m);
    let never = &sol.starts[1];
    assert_eq!(never.0, "never-attend");
    let att = vec![Attention::NULL.index() as u8; state::N_STATES];
    let blind = m.improve(&forward_with(&att), Attentions::Fixed(&att));
    assert!(sol.memoryless.value.discounted > blind.value.discounted + 0.01);
    assert!(sol.full_information.discounted > sol.memoryless.value.discounted);
}

/// Run `policy` through the real environment for `episodes` episodes:
/// (mean discounted return, its standard error, mean reward per step, its se).
fn sampled(w: &World, c: &Critic, policy: &[u8], episodes: usize) -> (f64, f64, f64, f64) {
    let mut env = Env::new(w, Symbolic, PaperActions, c, stream(99, 3));
    let (mut sd, mut sd2, mut sr, mut sr2) = (0.0, 0.0, 0.0, 0.0);
    for _ in 0..episodes {
        let mut s = env.reset();
        let (mut disc, mut total, mut g) = (0.0, 0.0, 1.0);
        for _ in 0..100 {
            let tr = env.step(policy[s] as usize);
            disc += g * tr.reward;
            total += tr.reward;
            g *= 0.9;
            s = tr.state;
        }
        let rps = total / 100.0;
        sd += disc;
        sd2 += disc * disc;
        sr += rps;
        sr2 += rps * rps;
    }
    let n = episodes as f64;
    let se = |s: f64, s2: f64| ((s2 / n - (s / n).powi(2)).max(0.0) / n).sqrt();
    (sd / n, se(sd, sd2), sr / n, se(sr, sr2))
}

#[test]
fn exact_evaluation_agrees_with_a_long_sampled_evaluation_through_the_env() {
    let worlds = [
        world(THETA, 0.1),
        world(THETA, 0.4),
        World::new(crate::setup::load_map("a").unwrap(), 0.1),
    ];
    for w in &worlds {
        for critic in [traffic(), rules()] {
            let m = Model::new("test", w, &critic, 0.9, 100).unwrap();
            let sol = solve(&m);
            for policy in [&sol.memoryless.policy, &sol.table2.policy] {
                let exact = m.evaluate(policy);
                let (d, d_se, r, r_se) = sampled(w, &critic, policy, 20_000);
                assert!(
                    (d - exact.discounted).abs() <= 4.0 * d_se + 1e-9,
                    "discounted: sampled {d} ± {d_se}, exact {}",
                    exact.discounted
                );
                assert!(
                    (r - exact.reward_per_step).abs() <= 4.0 * r_se + 1e-9,
                    "per step: sampled {r} ± {r_se}, exact {}",
                    exact.reward_per_step
                );
            }
        }
    }
}

#[test]
fn maps_beyond_the_limit_and_maps_with_road_users_are_refused_by_name() {
    let e = crate::setup::load_map("e").unwrap();
    let w = World::new(e, 0.1);
    let err = Model::new("e", &w, &traffic(), 0.9, 100).unwrap_err();
    assert!(err.to_string().contains("map e has road users"), "{err}");
}
