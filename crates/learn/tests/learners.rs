//! The learners against problems whose answers are known: a chain MDP solved
//! exactly by value iteration, bandits whose means are set, and checkpoints
//! that must continue bit for bit.

use glance_learn::{
    Agent, AgentParams, AgentState, LearnError, Learner, Method, Policy, Schedule, StepSize,
};
use rand::{Rng, RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

type R = Xoshiro256PlusPlus;

const GAMMA: f64 = 0.9;

/// States 0..5 in a row; action 1 goes right, action 0 left, each slipping the
/// other way with probability `slip`; walls clamp. Every step taken in the
/// last state pays 1 (plus uniform noise of half-width `noise`), so the
/// optimal policy is "right" everywhere.
#[derive(Clone, Copy)]
struct Chain {
    slip: f64,
    noise: f64,
}

const CHAIN: usize = 5;

impl Chain {
    fn step(&self, s: usize, a: usize, rng: &mut R) -> (f64, usize) {
        let right = (a == 1) != (self.slip > 0.0 && rng.random_bool(self.slip));
        let next = if right {
            (s + 1).min(CHAIN - 1)
        } else {
            s.saturating_sub(1)
        };
        let mut r = if s == CHAIN - 1 { 1.0 } else { 0.0 };
        if self.noise > 0.0 {
            r += (rng.random::<f64>() * 2.0 - 1.0) * self.noise;
        }
        (r, next)
    }

    /// Q* by value iteration, to 1e-12.
    fn exact(&self) -> Vec<[f64; 2]> {
        let mut q = vec![[0.0f64; 2]; CHAIN];
        loop {
            let v: Vec<f64> = q.iter().map(|r| r[0].max(r[1])).collect();
            let mut change: f64 = 0.0;
            for s in 0..CHAIN {
                let up = v[(s + 1).min(CHAIN - 1)];
                let down = v[s.saturating_sub(1)];
                let r = if s == CHAIN - 1 { 1.0 } else { 0.0 };
                let new = [
                    r + GAMMA * ((1.0 - self.slip) * down + self.slip * up),
                    r + GAMMA * ((1.0 - self.slip) * up + self.slip * down),
                ];
                change = change.max((new[0] - q[s][0]).abs().max((new[1] - q[s][1]).abs()));
                q[s] = new;
            }
            if change < 1e-12 {
                return q;
            }
        }
    }
}

fn params(method: Method, step_size: StepSize, epsilon: f64) -> AgentParams {
    AgentParams {
        method,
        step_size,
        gamma: GAMMA,
        policy: Policy::EpsilonGreedy(Schedule::Constant(epsilon)),
        track_stats: true,
        ..AgentParams::default()
    }
}

/// Learn on `chain` for `episodes` episodes of 50 steps from uniform starts;
/// returns the agent and every (s, a, r, s′) it saw.
fn learn_chain(
    agent: &mut Agent,
    chain: Chain,
    episodes: usize,
    world: &mut R,
    rng: &mut R,
) -> Vec<(usize, usize, u64, usize)> {
    let mut trace = Vec::new();
    for ep in 0..episodes {
        agent.begin_episode(ep, episodes);
        let mut s = world.random_range(0..CHAIN);
        for _ in 0..50 {
            let a = agent.act(s, rng);
            let (r, next) = chain.step(s, a, world);
            agent.learn(s, a, r, next, rng);
            trace.push((s, a, r.to_bits(), next));
            s = next;
        }
    }
    trace
}

/// The largest |Q − Q*| over every pair.
fn worst_error(agent: &Agent, exact: &[[f64; 2]]) -> f64 {
    (0..CHAIN)
        .flat_map(|s| (0..2).map(move |a| (s, a)))
        .map(|(s, a)| (agent.q().get(s, a) - exact[s][a]).abs())
        .fold(0.0, f64::max)
}

const DETERMINISTIC: Chain = Chain {
    slip: 0.0,
    noise: 0.0,
};
const SLIPPERY: Chain = Chain {
    slip: 0.2,
    noise: 0.0,
};
const NOISY: Chain = Chain {
    slip: 0.2,
    noise: 0.5,
};

/// Each step-size schedule and each model-based learner learns the chain: the
/// greedy policy is "right" in every state, and every Q(s, a) is within the
/// stated tolerance of Q* from value iteration (Q* runs from 3.4 to 10).
///
/// On the deterministic chain the fixed point is reached to rounding. On the
/// stochastic ones a constant α never stops jittering, so those cases decay α;
/// each tolerance is at least 1.5 × the worst error over seeds 11–15 when it
/// was set (the test runs seed 11). αₙ = 1/n (ω = 1) is left out: with
/// bootstrapping it converges like n^−(1−γ), still 2.2 off after 250 000 steps.
#[test]
fn each_schedule_and_model_based_learner_learns_the_chain_to_its_exact_values() {
    let q = Method::QLearning;
    let dyna = Method::DynaQ { planning_steps: 10 };
    let sweep = |planning_steps| Method::PrioritizedSweeping {
        planning_steps,
        threshold: 1e-6,
    };
    let per_pair = |omega| StepSize::PerPair { omega };
    let linear = StepSize::Linear {
        start: 0.5,
        end: 0.01,
    };
    let exponential = StepSize::Exponential {
        start: 0.5,
        end: 0.01,
    };
    // (name, chain, method, step size, tolerance); 5000 episodes of 50 steps.
    let cases = [
        (
            "constant α, deterministic",
            DETERMINISTIC,
            q,
            StepSize::Constant(0.3),
            1e-6,
        ),
        ("1/n^0.7, slippery", SLIPPERY, q, per_pair(0.7), 0.1),
        ("linear α, slippery", SLIPPERY, q, linear, 0.3),
        ("exponential α, noisy", NOISY, q, exponential, 0.3),
        (
            "Dyna-Q constant α, deterministic",
            DETERMINISTIC,
            dyna,
            StepSize::Constant(0.1),
            1e-6,
        ),
        ("Dyna-Q 1/n^0.8, noisy", NOISY, dyna, per_pair(0.8), 0.1),
        ("Dyna-Q exponential α, noisy", NOISY, dyna, exponential, 0.2),
        (
            "sweeping constant α, deterministic",
            DETERMINISTIC,
            sweep(5),
            StepSize::Constant(0.5),
            1e-6,
        ),
        (
            "sweeping 1/n^0.8, noisy",
            NOISY,
            sweep(10),
            per_pair(0.8),
            0.1,
        ),
        (
            "sweeping exponential α, slippery",
            SLIPPERY,
            sweep(5),
            exponential,
            0.2,
        ),
    ];
    for (name, chain, method, step, tolerance) in cases {
        let exact = chain.exact();
        let mut agent = Agent::new(&params(method, step, 0.5), CHAIN, 2).unwrap();
        let (mut world, mut rng) = (R::seed_from_u64(11), R::seed_from_u64(111));
        learn_chain(&mut agent, chain, 5000, &mut world, &mut rng);
        for s in 0..CHAIN {
            assert_eq!(
                agent.q().greedy(s),
                1,
                "{name}: state {s}: {:?}",
                agent.q().row(s)
            );
        }
        let err = worst_error(&agent, &exact);
        println!("{name}: worst |Q − Q*| = {err:.2e}");
        assert!(
            err < tolerance,
            "{name}: worst |Q − Q*| = {err} ≥ {tolerance}"
        );
    }
}

/// With no planning, Dyna-Q and prioritized sweeping are Q-learning: the same
/// actions, the same values to the bit, the same random draws.
#[test]
fn model_based_learners_without_planning_are_q_learning_to_the_bit() {
    for step in [
        StepSize::Constant(0.3),
        StepSize::PerPair { omega: 0.7 },
        StepSize::Exponential {
            start: 0.6,
            end: 0.05,
        },
    ] {
        let run = |method| {
            let mut agent = Agent::new(&params(method, step, 0.3), CHAIN, 2).unwrap();
            let (mut world, mut rng) = (R::seed_from_u64(5), R::seed_from_u64(6));
            let trace = learn_chain(&mut agent, NOISY, 200, &mut world, &mut rng);
            let bits: Vec<u64> = agent.q().values().iter().map(|v| v.to_bits()).collect();
            (trace, bits, agent.q().all_visits().to_vec(), rng.next_u64())
        };
        let plain = run(Method::QLearning);
        let dyna = run(Method::DynaQ { planning_steps: 0 });
        let sweep = run(Method::PrioritizedSweeping {
            planning_steps: 0,
            threshold: 0.0,
        });
        assert!(
            plain == dyna,
            "Dyna-Q (0 steps) differs from Q-learning with {step:?}"
        );
        assert!(
            plain == sweep,
            "sweeping (0 steps) differs from Q-learning with {step:?}"
        );
        // And planning does change something, so the comparison could fail.
        let planned = run(Method::DynaQ { planning_steps: 1 });
        assert!(plain.1 != planned.1);
    }
}

/// One state, one action, γ = 0: the target is the reward itself.
fn bandit_agent(step: StepSize, method: Method) -> Agent {
    let p = AgentParams {
        gamma: 0.0,
        ..params(method, step, 1.0)
    };
    Agent::new(&p, 1, 1).unwrap()
}

#[test]
fn one_over_n_on_a_fixed_target_bandit_gives_the_sample_mean() {
    let mut agent = bandit_agent(StepSize::PerPair { omega: 1.0 }, Method::QLearning);
    let mut rng = R::seed_from_u64(3);
    let mut rewards = Vec::new();
    for _ in 0..5000 {
        let r = rng.random::<f64>() * 10.0 - 3.0;
        rewards.push(r);
        agent.learn(0, 0, r, 0, &mut rng);
    }
    let mean = rewards.iter().sum::<f64>() / rewards.len() as f64;
    let var = rewards.iter().map(|r| (r - mean) * (r - mean)).sum::<f64>() / 4999.0;
    // Rounding only: 5000 updates of values near 2 lose a few ulps.
    assert!(
        (agent.q().get(0, 0) - mean).abs() < 1e-12,
        "{} vs {mean}",
        agent.q().get(0, 0)
    );
    let st = agent.pair_stats(0, 0).unwrap();
    assert_eq!(st.n, 5000);
    assert!((st.mean - mean).abs() < 1e-12);
    assert!((st.sum_w2 - 1.0 / 5000.0).abs() < 1e-15, "{}", st.sum_w2);
    assert!((st.sd - var.sqrt()).abs() < 1e-12);
    assert!((st.se - var.sqrt() / 5000f64.sqrt()).abs() < 1e-12);
}

/// Σw² as kept by the recursion against Σ wᵢ² from the weights themselves,
/// wᵢ = αᵢ Πₖ>ᵢ (1 − αₖ), with each αᵢ computed here from the schedule's
/// definition; Q itself must be Σ wᵢ yᵢ, so the weights are the ones the updates used.
#[test]
fn the_sum_of_squared_weights_follows_the_weights_of_every_schedule() {
    let (episodes, per_episode) = (40usize, 7usize);
    // Each schedule, and its αᵢ from (episode, update number n ≥ 1).
    type AlphaOf = Box<dyn Fn(usize, usize) -> f64>;
    let schedules: [(StepSize, AlphaOf); 4] = [
        (StepSize::Constant(0.3), Box::new(|_, _| 0.3)),
        (
            StepSize::PerPair { omega: 0.7 },
            Box::new(|_, n| (n as f64).powf(-0.7)),
        ),
        (
            StepSize::Linear {
                start: 0.9,
                end: 0.05,
            },
            Box::new(|e, _| 0.9 + (0.05 - 0.9) * e as f64 / 39.0),
        ),
        (
            StepSize::Exponential {
                start: 0.9,
                end: 0.05,
            },
            Box::new(|e, _| 0.9 * (0.05f64 / 0.9).powf(e as f64 / 39.0)),
        ),
    ];
    for (step, alpha_of) in schedules {
        let mut agent = bandit_agent(step, Method::QLearning);
        let mut rng = R::seed_from_u64(9);
        let (mut alphas, mut ys) = (Vec::new(), Vec::new());
        for e in 0..episodes {
            agent.begin_episode(e, episodes);
            for _ in 0..per_episode {
                let y = rng.random::<f64>() * 4.0;
                agent.learn(0, 0, y, 0, &mut rng);
                alphas.push(alpha_of(e, alphas.len() + 1));
                ys.push(y);
            }
        }
        let n = alphas.len();
        let weights: Vec<f64> = (0..n)
            .map(|i| alphas[i] * alphas[i + 1..].iter().map(|a| 1.0 - a).product::<f64>())
            .collect();
        let direct: f64 = weights.iter().map(|w| w * w).sum();
        let st = agent.pair_stats(0, 0).unwrap();
        assert!(
            (st.sum_w2 - direct).abs() < 1e-12 * direct.max(1e-3),
            "{step:?}: recursion {} vs direct {direct}",
            st.sum_w2
        );
        let q: f64 = weights.iter().zip(&ys).map(|(w, y)| w * y).sum();
        assert!((agent.q().get(0, 0) - q).abs() < 1e-9, "{step:?}");
    }
    // Constant α: Σw² → α / (2 − α).
    let mut agent = bandit_agent(StepSize::Constant(0.3), Method::QLearning);
    let mut rng = R::seed_from_u64(1);
    for _ in 0..500 {
        agent.learn(0, 0, 1.0, 0, &mut rng);
    }
    let st = agent.pair_stats(0, 0).unwrap();
    assert!((st.sum_w2 - 0.3 / 1.7).abs() < 1e-12, "{}", st.sum_w2);
}

/// Two arms with rewards of unit variance (uniform noise) and means `means`;
/// `pulls` pulls, uniformly at random. The final decision of the one state.
fn two_armed(method: Method, step: StepSize, means: [f64; 2], pulls: usize, seed: u64) -> bool {
    let p = AgentParams {
        gamma: 0.0,
        ..params(method, step, 1.0)
    };
    let mut agent = Agent::new(&p, 1, 2).unwrap();
    let mut rng = R::seed_from_u64(seed);
    let mut world = R::seed_from_u64(seed ^ 0xABCD);
    agent.begin_episode(0, 1);
    for _ in 0..pulls {
        let a = agent.act(0, &mut rng);
        let r = means[a] + (world.random::<f64>() * 2.0 - 1.0) * 3f64.sqrt();
        agent.learn(0, a, r, 0, &mut rng);
    }
    agent.decision(0).unwrap().decided
}

fn learners_for_bandits() -> [(&'static str, Method, StepSize, f64); 5] {
    [
        // Constant α keeps a se of √(α / (2 − α)) ≈ 0.23 per arm: the gap must be wide.
        (
            "Q-learning, α = 0.1",
            Method::QLearning,
            StepSize::Constant(0.1),
            2.0,
        ),
        (
            "Q-learning, 1/n",
            Method::QLearning,
            StepSize::PerPair { omega: 1.0 },
            0.5,
        ),
        (
            "SARSA, 1/n",
            Method::Sarsa,
            StepSize::PerPair { omega: 1.0 },
            0.5,
        ),
        // Its real steps' sample updates leave Q up to ~0.15 from the model's value.
        (
            "Dyna-Q, α = 0.1",
            Method::DynaQ { planning_steps: 5 },
            StepSize::Constant(0.1),
            1.0,
        ),
        (
            "sweeping, α = 0.5",
            Method::PrioritizedSweeping {
                planning_steps: 3,
                threshold: 1e-9,
            },
            StepSize::Constant(0.5),
            0.5,
        ),
    ]
}

/// A clear gap is decided after 2000 pulls, for every one of 20 seeds.
#[test]
fn a_two_armed_bandit_with_clearly_different_means_is_decided() {
    for (name, method, step, gap) in learners_for_bandits() {
        let decided = (0..20)
            .filter(|&seed| two_armed(method, step, [0.0, gap], 2000, seed))
            .count();
        assert_eq!(decided, 20, "{name}: decided on {decided} of 20 seeds");
        // Before it has seen enough, it is not.
        assert!(!two_armed(method, step, [0.0, gap], 2, 0), "{name}");
    }
}

/// Equal means: a 2-se rule is fooled about 5% of the time when the se is
/// right; over 200 seeds it may be decided on at most 30 (15%).
#[test]
fn a_two_armed_bandit_with_equal_means_stays_mostly_undecided() {
    for (name, method, step, _) in learners_for_bandits() {
        let decided = (0..200)
            .filter(|&seed| two_armed(method, step, [0.5, 0.5], 2000, seed))
            .count();
        println!("{name}: decided on {decided} of 200 seeds with equal means");
        assert!(decided <= 30, "{name}: decided on {decided} of 200 seeds");
    }
}

fn every_learner() -> Vec<(Method, StepSize)> {
    let methods = [
        Method::QLearning,
        Method::Sarsa,
        Method::ExpectedSarsa,
        Method::DoubleQ,
        Method::QLambda { lambda: 0.8 },
        Method::DynaQ { planning_steps: 4 },
        Method::PrioritizedSweeping {
            planning_steps: 4,
            threshold: 1e-3,
        },
    ];
    let steps = [
        StepSize::Constant(0.3),
        StepSize::PerPair { omega: 0.8 },
        StepSize::Linear {
            start: 0.5,
            end: 0.1,
        },
    ];
    methods
        .iter()
        .flat_map(|&m| steps.iter().map(move |&s| (m, s)))
        .collect()
}

/// A state through JSON (as a checkpoint stores it), then into a fresh agent.
fn through_json(params: &AgentParams, st: &AgentState) -> Agent {
    let text = serde_json::to_string(st).unwrap();
    let back: AgentState = serde_json::from_str(&text).unwrap();
    Agent::new(params, CHAIN, 2).unwrap().restore(back).unwrap()
}

/// Stop after 30 episodes, store, restore into a new agent, and go on for 30
/// more: the same actions and the same state, to the bit, as never stopping.
#[test]
fn checkpoints_continue_bit_identically_for_every_learner() {
    for ((method, step), track_stats) in every_learner()
        .into_iter()
        .flat_map(|l| [(l, true), (l, false)])
    {
        let p = AgentParams {
            track_stats,
            ..params(method, step, 0.3)
        };
        let mut agent = Agent::new(&p, CHAIN, 2).unwrap();
        let (mut world, mut rng) = (R::seed_from_u64(21), R::seed_from_u64(22));
        learn_chain(&mut agent, NOISY, 30, &mut world, &mut rng);
        let mut restored = through_json(&p, &agent.state());
        assert_eq!(restored.state(), agent.state(), "{method:?} {step:?}");
        let (mut world2, mut rng2) = (world.clone(), rng.clone());
        let go_on = |agent: &mut Agent, world: &mut R, rng: &mut R| {
            let mut trace = Vec::new();
            for ep in 30..60 {
                agent.begin_episode(ep, 60);
                let mut s = world.random_range(0..CHAIN);
                for _ in 0..50 {
                    let a = agent.act(s, rng);
                    let (r, next) = NOISY.step(s, a, world);
                    agent.learn(s, a, r, next, rng);
                    trace.push(a);
                    s = next;
                }
            }
            trace
        };
        let one = go_on(&mut agent, &mut world, &mut rng);
        let two = go_on(&mut restored, &mut world2, &mut rng2);
        assert_eq!(one, two, "{method:?} {step:?}");
        let json = |a: &Agent| serde_json::to_string(&a.state()).unwrap();
        assert_eq!(json(&agent), json(&restored), "{method:?} {step:?}");
        assert_eq!(rng.next_u64(), rng2.next_u64());
        let has_stats = track_stats || method.is_model_based();
        assert_eq!(
            agent.state().moments.is_empty(),
            !track_stats || method.is_model_based()
        );
        if method.is_model_based() {
            assert!(agent.state().model.is_some_and(|m| !m.pairs.is_empty()));
        }
        let decisions = |a: &Agent| (0..CHAIN).map(|s| a.decision(s)).collect::<Vec<_>>();
        assert_eq!(decisions(&agent), decisions(&restored));
        assert_eq!(decisions(&agent)[0].is_some(), has_stats, "{method:?}");
    }
}

/// A learned state of `method` with a per-pair step size, for the corruptions below.
fn learned(method: Method) -> (AgentParams, AgentState) {
    let p = params(method, StepSize::PerPair { omega: 0.8 }, 0.3);
    let mut agent = Agent::new(&p, CHAIN, 2).unwrap();
    let (mut world, mut rng) = (R::seed_from_u64(31), R::seed_from_u64(32));
    learn_chain(&mut agent, SLIPPERY, 10, &mut world, &mut rng);
    (p, agent.state())
}

fn refusal(p: &AgentParams, st: AgentState) -> String {
    match Agent::new(p, CHAIN, 2).unwrap().restore(st) {
        Ok(_) => "restored".into(),
        Err(e) => e.to_string(),
    }
}

#[test]
fn malformed_states_are_refused_with_a_message() {
    let sweep = Method::PrioritizedSweeping {
        planning_steps: 4,
        threshold: 1e-3,
    };
    let (p, good) = learned(sweep);
    let model = good.model.clone().unwrap();
    assert!(!model.queue.is_empty(), "the sweep left a queue to store");
    let seen = model.pairs[0].pair;
    let visited = (0..10).find(|&i| good.tables[0].1[i] > 0).unwrap();
    type Edit = Box<dyn Fn(&mut AgentState)>;
    let cases: Vec<(Edit, &str)> = vec![
        (
            Box::new(|s| s.n_states = 4),
            "its tables are 4 × 2, this agent's 5 × 2",
        ),
        (
            Box::new(|s| s.model = None),
            "it holds no model; this agent's method PrioritizedSweeping",
        ),
        (
            Box::new(|s| s.model.as_mut().unwrap().pairs[0].pair = 99),
            "its model names pair 99; this agent has pairs 0..10",
        ),
        (
            Box::new(|s| s.model.as_mut().unwrap().pairs[0].next[0].0 = 7),
            "leads to state 7; this agent has states 0..5",
        ),
        (
            Box::new(|s| s.model.as_mut().unwrap().pairs[0].n += 1),
            "transitions but its next states",
        ),
        (
            Box::new(|s| {
                let pair = &mut s.model.as_mut().unwrap().pairs[0];
                pair.n += pair.next[0].1;
                let first = pair.next[0];
                pair.next.push(first);
            }),
            "lists next state",
        ),
        (
            Box::new(|s| s.model.as_mut().unwrap().pairs[1].reward_mean = f64::NAN),
            "they must be finite",
        ),
        (
            Box::new(|s| s.model.as_mut().unwrap().pairs.swap(0, 1)),
            "must be ascending and unique",
        ),
        (
            // The model and the table must count the same real transitions.
            Box::new(|s| {
                let pair = &mut s.model.as_mut().unwrap().pairs[0];
                pair.n += 1;
                pair.next[0].1 += 1;
            }),
            "transitions of pair",
        ),
        (
            Box::new(move |s| s.model.as_mut().unwrap().queue = vec![(seen, 1e-4)]),
            "priorities are finite and above the threshold 0.001",
        ),
        (
            Box::new(|s| s.step_counts.clear()),
            "it holds no per-pair step counts",
        ),
        (Box::new(move |s| s.step_counts[visited] = 0), "updates but"),
        (Box::new(|s| s.tables[0].0[3] = f64::INFINITY), "not finite"),
        (
            Box::new(|s| s.moments = vec![Default::default(); 10]),
            "it holds target statistics",
        ),
    ];
    for (edit, want) in cases {
        let mut st = good.clone();
        edit(&mut st);
        let got = refusal(&p, st);
        assert!(got.contains(want), "want {want:?}, got {got:?}");
    }
    assert_eq!(refusal(&p, good.clone()), "restored");

    // A queue naming a pair the model never saw.
    let mut st = good.clone();
    let unseen = (0..10).find(|i| {
        !st.model
            .as_ref()
            .unwrap()
            .pairs
            .iter()
            .any(|p| p.pair == *i)
    });
    if let Some(i) = unseen {
        st.model.as_mut().unwrap().queue = vec![(i, 1.0)];
        assert!(refusal(&p, st).contains("never seen"));
    }

    // Model-free: statistics and models where they do not belong.
    let (p, good) = learned(Method::QLearning);
    let mut st = good.clone();
    st.moments[0].m2 = -1.0;
    assert!(refusal(&p, st).contains("M₂ ≥ 0"));
    let mut st = good.clone();
    st.moments.pop();
    assert!(refusal(&p, st).contains("target statistics for 9 pairs"));
    let mut st = good.clone();
    st.model = learned(Method::DynaQ { planning_steps: 1 }).1.model;
    assert!(refusal(&p, st).contains("it holds a model; this agent's method QLearning keeps none"));
    let (dp, dyna) = learned(Method::DynaQ { planning_steps: 1 });
    let mut st = dyna.clone();
    st.model.as_mut().unwrap().queue = vec![(dyna.model.as_ref().unwrap().pairs[0].pair, 1.0)];
    assert!(refusal(&dp, st).contains("holds a priority queue"));
}

/// A checkpoint written before statistics, step counts and models existed reads,
/// and restores with statistics off rather than with zeros that would lie.
#[test]
fn a_state_from_before_statistics_restores_with_them_off() {
    let old = r#"{"n_states":2,"n_actions":2,"tables":[[[0.5,0.0,0.0,1.0],[3,0,0,1]]],"traces":[],"next":null,"updates":4}"#;
    let st: AgentState = serde_json::from_str(old).unwrap();
    let p = AgentParams {
        track_stats: true,
        ..AgentParams::default()
    };
    let agent = Agent::new(&p, 2, 2).unwrap().restore(st).unwrap();
    assert_eq!(agent.q().get(0, 0), 0.5);
    assert_eq!(agent.pair_stats(0, 0), None);
    assert_eq!(agent.decision(0), None);
    // And a state without statistics is written as before.
    let off = AgentParams {
        track_stats: false,
        ..p
    };
    let text = serde_json::to_string(&Agent::new(&off, 2, 2).unwrap().state()).unwrap();
    assert_eq!(
        text,
        r#"{"n_states":2,"n_actions":2,"tables":[[[0.0,0.0,0.0,0.0],[0,0,0,0]]],"traces":[],"next":null,"updates":0}"#
    );
}

#[test]
fn shapes_that_cannot_learn_are_refused() {
    let p = AgentParams::default();
    for (ns, na) in [(0, 4), (4, 0), (1 << 20, 1 << 13)] {
        match Agent::new(&p, ns, na) {
            Err(LearnError::Shape { .. }) => {}
            other => panic!("{ns} × {na}: {other:?}"),
        }
    }
    let e = Agent::new(&AgentParams { gamma: -0.1, ..p }, 2, 2).unwrap_err();
    assert_eq!(e.to_string(), "gamma = -0.1 is outside [0, 1)");
}

/// One walk along a deterministic line 0 → 1 → 2 → 3 → 4 that pays 1 on its
/// last move: with α = 1, the real step that sees the reward sets Q(3) = 1, and
/// sweeping, following predecessors, carries it back to Q(0) = γ³ within that
/// same step. Q-learning alone leaves Q(0) at 0.
#[test]
fn prioritized_sweeping_carries_a_new_reward_back_along_the_predecessors_at_once() {
    let walk = |method| {
        let p = params(method, StepSize::Constant(1.0), 0.0);
        let mut agent = Agent::new(&p, 5, 1).unwrap();
        let mut rng = R::seed_from_u64(1);
        for s in 0..4 {
            agent.learn(s, 0, if s == 3 { 1.0 } else { 0.0 }, s + 1, &mut rng);
        }
        (0..4).map(|s| agent.q().get(s, 0)).collect::<Vec<f64>>()
    };
    let swept = walk(Method::PrioritizedSweeping {
        planning_steps: 3,
        threshold: 1e-9,
    });
    assert_eq!(
        swept,
        vec![GAMMA * GAMMA * GAMMA, GAMMA * GAMMA, GAMMA, 1.0]
    );
    // Two planning steps reach one pair less far.
    let short = walk(Method::PrioritizedSweeping {
        planning_steps: 2,
        threshold: 1e-9,
    });
    assert_eq!(short, vec![0.0, GAMMA * GAMMA, GAMMA, 1.0]);
    assert_eq!(walk(Method::QLearning), vec![0.0, 0.0, 0.0, 1.0]);
}

/// Target statistics are bookkeeping: with them on or off every model-free
/// learner takes the same actions, learns the same values to the bit and
/// leaves its generator in the same place.
#[test]
fn statistics_change_no_value_and_no_draw() {
    for (method, step) in every_learner()
        .into_iter()
        .filter(|(m, _)| !m.is_model_based())
    {
        let run = |track_stats| {
            let p = AgentParams {
                track_stats,
                ..params(method, step, 0.3)
            };
            let mut agent = Agent::new(&p, CHAIN, 2).unwrap();
            let (mut world, mut rng) = (R::seed_from_u64(41), R::seed_from_u64(42));
            let trace = learn_chain(&mut agent, NOISY, 40, &mut world, &mut rng);
            let bits: Vec<u64> = agent.q().values().iter().map(|v| v.to_bits()).collect();
            (
                trace,
                bits,
                rng.next_u64(),
                agent.pair_stats(0, 1).is_some(),
            )
        };
        let (on, off) = (run(true), run(false));
        assert!(on.3 && !off.3);
        assert_eq!(on.0, off.0, "{method:?} {step:?}");
        assert_eq!(on.1, off.1, "{method:?} {step:?}");
        assert_eq!(on.2, off.2, "{method:?} {step:?}");
    }
}
