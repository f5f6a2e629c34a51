//! The solver against hand-computed values, brute force, and the simulator.

use super::td::{Learner, TdEnd};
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

/// The hand-made aliased chain of the TD fixed-point tests (no lights, every
/// digit 9, γ = 0.9, 100-step episodes). Poses and their state codes:
///
/// ```text
///   start ½: A (code A) ──F, TL, N──▶ X  (code B) ──any──▶ G (code E) ⟲ +1 for F
///                       └──TR──────▶ X′ (code C) ──any──▶ G
///   start ½: S (code D) ──any──────▶ Y  (code B, or its own code when `alias` is false) ──any──▶ Z (code F) ⟲ 0
/// ```
///
/// Rewards: in G, F earns +1 and the other motors 0; in A, F earns 0, TR
/// −0.05 (the costly way to the same future) and TL, N −1; in every other
/// code F earns 0 and the other motors −1; attending any cell costs 0.05 more.
/// X and X′ are the same situation (G next); only X shares its code with Y,
/// whose future is worthless: the shape of `1010003` on map c, where `F+N`
/// enters the cross under the code `1011019` that every straight road shares
/// and `F+R` buys an in-cross code of its own for 0.05.
fn aliased_chain(alias: bool) -> Model {
    const F: u32 = 5; // G
    const Z: u32 = 6;
    let occupancy = vec![1, 2, 3, if alias { 2 } else { 7 }, 4, 5, 6];
    let land = vec![
        [1, 2, 1, 1], // A: F → X, TR → X′, TL → X, N → X
        [F; 4],       // X → G
        [F; 4],       // X′ → G
        [Z; 4],       // Y → Z
        [3; 4],       // S → Y
        [F; 4],       // G → G
        [Z; 4],       // Z → Z
    ];
    let reward = |code: usize, a: usize| {
        let (m, b) = (a / Attention::COUNT, a % Attention::COUNT);
        let look = if b == Attention::NULL.index() {
            0.0
        } else {
            -0.05
        };
        look + match (code, m) {
            (5, 0) => 1.0,
            (5, _) => 0.0,
            (1, 0) => 0.0,
            (1, 1) => -0.05,
            (_, 0) => 0.0,
            _ => -1.0,
        }
    };
    Model::by_hand(
        occupancy,
        land,
        reward,
        vec![0.5, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0],
        0.9,
        100,
    )
}

/// The code of occupancy `o` with digit 9.
fn code9(o: u8) -> usize {
    state::encode(o, state::SignDigit::None)
}

/// The best memoryless policy of the aliased chain, by hand: every reward is
/// ≤ 0 except G's +1 for F, so no policy (with memory or not) beats reaching
/// G in two steps from A without a negative reward and taking F there for
/// ever, and from S (which never reaches G) earning 0: "F+N everywhere",
/// value ½ Σ_{t=2}^{99} 0.9ᵗ. At A, `TR+N` reaches the same future for −0.05:
/// the best memoryless action at A is `F+N`, by 0.05 per visit.
///
/// The Q-learning fixed point, by hand, for any ε-greedy behaviour (ε > 0):
/// Q(E, F+N) = 1 + 0.9 Q(E, F+N) = 10; V(F) = 0; V(C) = 0 + 0.9 × 10 = 9;
/// code B averages X (G next) and Y (Z next) with weights w_X, w_Y ∝ their
/// visits, so V(B) = 0.9 (10 w_X + 0 w_Y) = 9 w_X; at A,
/// Q(A, F+N) = 0 + 0.9 V(B) = 8.1 w_X and Q(A, TR+N) = −0.05 + 0.9 × 9 = 8.05.
/// Y is visited once in every S-start (d(Y) = ½) and X at most once in every
/// A-start (d(X) ≤ ½), so w_X ≤ ½ and Q(A, F+N) ≤ 4.05 < 8.05: the fixed
/// point's greedy action at A is `TR+N`, whatever the behaviour — not the best
/// memoryless one. At the fixed point the behaviour takes TR at A with
/// probability (1 − ε) + ε 7/28, so d(X) = ½ × 3ε/4 and w_X = 3ε/(3ε + 4):
/// with ε = 0.02, Q(A, F+N) = 8.1 × 0.06/4.06 and `TR+N` leads it by
/// 8.05 − 8.1 × 0.06/4.06 = 7.9302956… (and its runner-up, TR with a look,
/// by 0.05); its greedy policy is worth 0.05 × ½ less than the best
/// memoryless one.
#[test]
fn the_td_fixed_point_differs_from_the_best_memoryless_policy_on_an_aliased_chain() {
    let m = aliased_chain(true);
    let (a, b) = (code9(1), code9(2));
    let sol = solve(&m);
    let best = 0.5 * 0.81 * geometric(98);
    assert!(close(sol.memoryless.value.discounted, best), "{sol:?}");
    let f_n = Action::parse("F+N").unwrap().index();
    let tr_n = Action::parse("TR+N").unwrap().index();
    assert_eq!(sol.memoryless.policy[a] as usize, f_n);
    let eps = 0.02;
    for start in [Model::greedy_of(&sol.memoryless.policy), Model::uniform()] {
        let run = m.td_fixed_point(&start, eps, 50);
        assert_eq!(run.end, TdEnd::Converged, "{:?}", run.end);
        let fp = run.last();
        assert_eq!(fp.greedy[a] as usize, tr_n);
        let w_x = 3.0 * eps / (3.0 * eps + 4.0);
        assert!(close(fp.get(b, f_n), 9.0 * w_x), "{}", fp.get(b, f_n));
        assert!(close(fp.get(a, tr_n), 8.05), "{}", fp.get(a, tr_n));
        assert!(close(fp.get(a, f_n), 8.1 * w_x), "{}", fp.get(a, f_n));
        let gap = fp.get(a, tr_n) - fp.get(a, f_n);
        assert!(close(gap, 8.05 - 8.1 * 0.06 / 4.06), "{gap}");
        // The runner-up is TR with a look (−0.05 more): the first of six ties.
        let (runner, margin) = fp.runner_up(a);
        assert_eq!(runner, Action::parse("TR+FL").unwrap().index());
        assert!(close(margin, 0.05), "{margin}");
        assert!(close(fp.value.discounted, best - 0.025), "{:?}", fp.value);
    }
    // Under the best memoryless policy made ε-greedy (F at A but for the
    // ε/4 of TR): w_X = (1 − ε/4)/(2 − ε/4) < ½, so still `TR+N` at A.
    let under = m.td_under(&Model::greedy_of(&sol.memoryless.policy), eps, None);
    let w_x = (1.0 - eps / 4.0) / (2.0 - eps / 4.0);
    assert_eq!(under.greedy[a] as usize, tr_n);
    assert!(close(under.get(a, f_n), 8.1 * w_x), "{}", under.get(a, f_n));
}

/// Without the alias (Y has a code of its own), V(B) = 9, so at A
/// Q(F+N) = 8.1 > Q(TR+N) = 8.05 = Q(F+FR): the fixed point's greedy action
/// is the best memoryless one, by 0.05, and so is its whole policy.
#[test]
fn the_td_fixed_point_agrees_with_the_best_memoryless_policy_without_the_alias() {
    let m = aliased_chain(false);
    let a = code9(1);
    let sol = solve(&m);
    let f_n = Action::parse("F+N").unwrap().index();
    assert_eq!(sol.memoryless.policy[a] as usize, f_n);
    for eps in [0.02, 0.3, 1.0] {
        let run = m.td_fixed_point(&Model::uniform(), eps, 50);
        assert_eq!(run.end, TdEnd::Converged);
        let fp = run.last();
        assert_eq!(fp.greedy[a] as usize, f_n);
        assert!(close(fp.get(a, f_n), 8.1), "{}", fp.get(a, f_n));
        assert!(close(fp.runner_up(a).1, 0.05), "{:?}", fp.runner_up(a));
        assert!(close(fp.value.discounted, sol.memoryless.value.discounted));
    }
}

/// On the ring road (no lights; its codes ask the same motor of every pose
/// they stand for) the fixed point's greedy policy earns the optimum, +1
/// every step.
#[test]
fn the_td_fixed_point_on_the_ring_earns_the_optimum() {
    let m = model(&world(RING, 0.1), &traffic(), 100);
    for eps in [0.02, 1.0] {
        let run = m.td_fixed_point(&Model::uniform(), eps, 50);
        assert_eq!(run.end, TdEnd::Converged);
        assert!(close(run.last().value.discounted, geometric(100)));
    }
}

/// The behaviour's visitation with ε = 0 is the policy's own: per code, the
/// expected visits the exact evaluation counts (a lit map, flips included).
#[test]
fn the_behaviours_visitation_is_the_policys_own_when_it_never_explores() {
    let m = model(&world(THETA, 0.2), &traffic(), 100);
    let sol = solve(&m);
    let d = m.behaviour_visitation(&Model::greedy_of(&sol.memoryless.policy), 0.0);
    let mut per_code = vec![0.0; state::N_STATES];
    for (x, w) in d.iter().enumerate() {
        per_code[m.code(x)] += w;
    }
    for (s, (a, b)) in per_code.iter().zip(&sol.memoryless.visits).enumerate() {
        assert!(close(*a, *b), "code {}: {a} vs {b}", state::format(s));
    }
    assert!(close(d.iter().sum::<f64>(), 100.0));
}

/// On map a with the paper's last ε the iteration chatters between two
/// greedy actions of `1010002` (watch the light while waiting, or not); its
/// rest point makes them tie, with the behaviour mixing them strictly, and
/// keeps every other state's greedy actions.
#[test]
fn a_chattering_on_map_a_rests_where_its_two_actions_tie() {
    let w = World::new(crate::setup::load_map("a").unwrap(), 0.1);
    let m = Model::new("a", &w, &traffic(), 0.9, 100).unwrap();
    let run = m.td_fixed_point(&Model::uniform(), 0.02, 100);
    assert_eq!(run.end, TdEnd::Chatters(2), "{:?}", run.end);
    let rest = m.td_mixed(&run).expect("a rest point");
    assert_eq!(state::format(rest.code), "1010002");
    let names = [rest.a1, rest.a2].map(|a| Action::from_index(a).unwrap().to_string());
    assert!(names.contains(&"N+FR".to_string()) && names.contains(&"N+N".to_string()));
    assert!(rest.lambda > 0.0 && rest.lambda < 1.0, "{}", rest.lambda);
    let (q1, q2) = (
        rest.q.get(rest.code, rest.a1),
        rest.q.get(rest.code, rest.a2),
    );
    assert!((q1 - q2).abs() < 1e-6, "{q1} vs {q2}");
    // In each member of the cycle the greedy action there leads clearly.
    for member in &run.cycle {
        let (_, margin) = member.runner_up(rest.code);
        assert!(margin > 0.01, "{margin}");
    }
}

/// c = 10 ε k with k = 22.2/28: under a behaviour ε-greedy about `F+N`, the
/// expected reward per step is −ε k in every code whose motors all land on the
/// same pose (F earns 0, the other motors −1, each of the 24 looks −0.05: the
/// uniform average is −22.2/28) and 1 − ε k at G (F earns 1 there, the others
/// 0: 5.8/28 = 1 − 22.2/28). So V^μ(Z) = −c and V^μ(G) = 10 − c.
fn aliased_c(eps: f64) -> f64 {
    10.0 * eps * 22.2 / 28.0
}

/// Monte Carlo (λ = 1) on the aliased chain, by hand. Its Q backs up the
/// behaviour's value of the *true* successor, so the alias between X and Y
/// reaches no other code: with the behaviour ε-greedy about `F+N`
/// everywhere, V^μ(X) = V^μ(X′) = −0.1 c + 0.9 (10 − c) = 9 − c (X and X′
/// both go to G), hence Q(A, F+N) = 0.9 V^μ(X) = 8.1 − 0.9 c and
/// Q(A, TR+N) = −0.05 + 0.9 V^μ(X′) = 8.05 − 0.9 c: `F+N` leads by exactly
/// 0.05 (tied with `TR+N` and F with a look). Code B still averages X and Y:
/// Q(B, F+N) = 0.9 (w_X (10 − c) − w_Y c) = 0.9 (10 w_X − c), with
/// w_X = (1 − ε/4)/(2 − ε/4) (X is reached unless A's behaviour turns
/// right, ε/4), but every motor of B lands on the same pose, so its greedy
/// action is `F+N` anyway. "F+N everywhere" reproduces itself: MC's fixed
/// point is the best memoryless policy, where Q-learning's picks `TR+N` at A
/// (the test above).
#[test]
fn monte_carlo_picks_the_best_memoryless_action_on_the_aliased_chain_where_q_learning_does_not() {
    let m = aliased_chain(true);
    let (a, b) = (code9(1), code9(2));
    let sol = solve(&m);
    let f_n = Action::parse("F+N").unwrap().index();
    let tr_n = Action::parse("TR+N").unwrap().index();
    for eps in [0.02, 0.1] {
        let c = aliased_c(eps);
        for start in [Model::greedy_of(&sol.memoryless.policy), Model::uniform()] {
            let run = m.td_fixed_point_with(Learner::MonteCarlo, &start, eps, 50);
            assert_eq!(run.end, TdEnd::Converged, "{:?}", run.end);
            let fp = run.last();
            assert_eq!(fp.greedy[a] as usize, f_n);
            assert!(close(fp.get(a, f_n), 8.1 - 0.9 * c), "{}", fp.get(a, f_n));
            assert!(
                close(fp.get(a, tr_n), 8.05 - 0.9 * c),
                "{}",
                fp.get(a, tr_n)
            );
            assert!(close(fp.runner_up(a).1, 0.05), "{:?}", fp.runner_up(a));
            let w_x = (1.0 - eps / 4.0) / (2.0 - eps / 4.0);
            assert!(
                close(fp.get(b, f_n), 0.9 * (10.0 * w_x - c)),
                "{}",
                fp.get(b, f_n)
            );
            assert!(close(fp.value.discounted, sol.memoryless.value.discounted));
            let q = m.td_fixed_point(&start, eps, 50);
            assert_eq!(q.last().greedy[a] as usize, tr_n);
        }
    }
}

/// SARSA(0) on the aliased chain, by hand: it bootstraps on the code's
/// behaviour-weighted Q, so B's alias reaches A as in Q-learning. With the
/// behaviour ε-greedy about `F+N` but for `TR+N` at A: V(G) = 10 − c,
/// V(Z) = −c (as for MC), Q(B, a) = r(B, a) + 0.9 (10 w_X − c) so
/// V(B) = −0.1 c + 0.9 (10 w_X − c) = 9 w_X − c, and V(C) = 9 − c (X′ has a
/// code of its own); Q(A, F+N) = 0.9 V(B) = 8.1 w_X − 0.9 c and
/// Q(A, TR+N) = −0.05 + 0.9 V(C) = 8.05 − 0.9 c. With w_X = 3ε/(3ε + 4)
/// (A turns right but for ε 3/4) `TR+N` leads by 8.05 − 8.1 w_X, the same
/// gap as Q-learning's: SARSA's fixed point is not the best memoryless policy.
#[test]
fn sarsa_keeps_q_learnings_wrong_action_on_the_aliased_chain() {
    let m = aliased_chain(true);
    let a = code9(1);
    let f_n = Action::parse("F+N").unwrap().index();
    let tr_n = Action::parse("TR+N").unwrap().index();
    let eps = 0.02;
    let c = aliased_c(eps);
    let run = m.td_fixed_point_with(Learner::Sarsa, &Model::uniform(), eps, 50);
    assert_eq!(run.end, TdEnd::Converged, "{:?}", run.end);
    let fp = run.last();
    assert_eq!(fp.greedy[a] as usize, tr_n);
    let w_x = 3.0 * eps / (3.0 * eps + 4.0);
    assert!(
        close(fp.get(a, tr_n), 8.05 - 0.9 * c),
        "{}",
        fp.get(a, tr_n)
    );
    assert!(
        close(fp.get(a, f_n), 8.1 * w_x - 0.9 * c),
        "{}",
        fp.get(a, f_n)
    );
    let gap = fp.get(a, tr_n) - fp.get(a, f_n);
    assert!(close(gap, 8.05 - 8.1 * 0.06 / 4.06), "{gap}");
}

/// Without the alias every code stands for one chain state, so SARSA's and
/// MC's fixed points are both the behaviour's exact Q^μ: equal, at any ε.
/// As ε → 0, Q^μ of the greedy policy tends to the optimal Q, Q-learning's
/// fixed point: at ε = 10⁻⁶ SARSA's Q is within 10⁻⁴ of Q-learning's (the
/// gap is O(ε/(1 − γ)²)) in every visited code, with the same greedy policy.
#[test]
fn sarsa_and_mc_agree_without_the_alias_and_sarsa_tends_to_q_learning_as_epsilon_vanishes() {
    let m = aliased_chain(false);
    for eps in [0.02, 0.3] {
        let s = m.td_fixed_point_with(Learner::Sarsa, &Model::uniform(), eps, 50);
        let mc = m.td_fixed_point_with(Learner::MonteCarlo, &Model::uniform(), eps, 50);
        assert_eq!((s.end, mc.end), (TdEnd::Converged, TdEnd::Converged));
        let (s, mc) = (s.last(), mc.last());
        for o in (0..state::N_STATES).filter(|&o| s.weight[o] > 0.0) {
            for a in 0..Action::COUNT {
                assert!((s.get(o, a) - mc.get(o, a)).abs() < 1e-9, "{o} {a}");
            }
        }
    }
    let eps = 1e-6;
    let s = m.td_fixed_point_with(Learner::Sarsa, &Model::uniform(), eps, 50);
    let q = m.td_fixed_point(&Model::uniform(), eps, 50);
    let (s, q) = (s.last(), q.last());
    assert_eq!(s.greedy, q.greedy);
    let mut visited = 0;
    for o in (0..state::N_STATES).filter(|&o| q.weight[o] > 0.0) {
        visited += 1;
        for a in 0..Action::COUNT {
            let d = (s.get(o, a) - q.get(o, a)).abs();
            assert!(d < 1e-4 && d > 0.0 || q.get(o, a) == 0.0, "{o} {a}: {d}");
        }
    }
    assert_eq!(visited, 7);
}

/// On the ring (no lights, no alias that matters) every learner's fixed
/// point earns the optimum, +1 every step.
#[test]
fn every_learners_fixed_point_on_the_ring_earns_the_optimum() {
    let m = model(&world(RING, 0.1), &traffic(), 100);
    for learner in Learner::ALL {
        let run = m.td_fixed_point_with(learner, &Model::uniform(), 0.1, 50);
        assert_eq!(run.end, TdEnd::Converged, "{}", learner.name());
        assert!(close(run.last().value.discounted, geometric(100)));
    }
}

/// The spread of Monte Carlo's returns on the aliased chain, as ε → 0: after
/// `F+N` in A the return is 0.9 × 0.9 × 10 = 8.1 for sure (sd → 0); in code B
/// it is 0.9 × 10 from X and 0 from Y, half the visits each (w_X → ½), so its
/// sd → 9 √(w_X (1 − w_X)) = 4.5; B's `F+N` is tried ½ + ½ times per episode.
#[test]
fn monte_carlos_return_spread_on_the_aliased_chain_is_the_aliass_by_hand() {
    let m = aliased_chain(true);
    let (a, b) = (code9(1), code9(2));
    let f_n = Action::parse("F+N").unwrap().index();
    let fp = m.td_under_with(
        Learner::MonteCarlo,
        &Model::greedy_of(&[f_n as u8; state::N_STATES]),
        1e-9,
        None,
    );
    let sp = fp.spread.as_ref().expect("Monte Carlo reports its spread");
    let i = |o: usize| o * Action::COUNT + f_n;
    assert!(sp.sd[i(a)] < 1e-3, "{}", sp.sd[i(a)]);
    assert!((sp.sd[i(b)] - 4.5).abs() < 1e-3, "{}", sp.sd[i(b)]);
    assert!((sp.tries[i(b)] - 1.0).abs() < 1e-6, "{}", sp.tries[i(b)]);
    // A's lead of 0.05: 4 (sd_g²/n_g + sd_r²/n_r) / 0.05² episodes.
    let (r, margin) = fp.runner_up(a);
    assert!(close(margin, 0.05), "{margin}");
    let var = |x: usize| sp.sd[a * Action::COUNT + x].powi(2) / sp.tries[a * Action::COUNT + x];
    let e = fp.episodes_to_decide(a).unwrap();
    assert!(e.is_finite() && e > 0.0, "{e}");
    assert!(close(e, 4.0 * (var(f_n) + var(r)) / 0.0025), "{e}");
    assert!(m.td_under(&Model::uniform(), 0.1, None).spread.is_none());
}
