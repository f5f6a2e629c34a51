//! Property tests: random valid maps × random action sequences (fixed seed, so
//! CI always runs the same cases).

use glance_core::action::PaperActions;
use glance_core::config::Config;
use glance_core::critic::{Critic, TABLE2_RULES, parse_rules};
use glance_core::env::Env;
use glance_core::perception::Symbolic;
use glance_core::setup::stream;
use glance_core::state;
use glance_learn::{Agent, AgentParams, Learner, Method, Policy, Schedule, StepSize};
use glance_world::city::CitySpec;
use glance_world::{Action, Location, Map, SignValue, Tile, World, step};
use proptest::prelude::*;
use proptest::test_runner::{Config as ProptestConfig, RngSeed};

/// A city of full road lines (two to four rows, three or four columns, 3–5 cells
/// apart), about a quarter of the inner segments removed, lights on some corners
/// ([`glance_world::city::city`]); whatever the map checks refuse is filtered out.
fn city() -> impl Strategy<Value = Map> {
    (
        prop::collection::vec(3usize..=5, 1..=3),
        prop::collection::vec(3usize..=5, 2..=3),
        any::<u64>(),
        any::<u64>(),
    )
        .prop_filter_map(
            "the map checks refused it",
            |(row_gaps, col_gaps, cut, lights)| {
                glance_world::city::city(&CitySpec {
                    row_gaps,
                    col_gaps,
                    cut,
                    lights,
                })
            },
        )
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 256,
        rng_seed: RngSeed::Fixed(20261213),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn driving_keeps_every_invariant(map in city(), actions in prop::collection::vec(0usize..28, 1..300), seed in any::<u64>()) {
        let world = World::new(map.clone(), 0.3);
        let critic = Critic::traffic(&Config::default(), true);
        let mut env = Env::new(&world, Symbolic, PaperActions, &critic, stream(seed, 1));
        let mut s = env.reset();
        let mut reds = 0;
        for &a in &actions {
            let before = env.world_state().clone();
            let (pos, hd) = world.pose(before.pose);
            let action = Action::from_index(a).unwrap();
            // What the map's geometry says the move enters, judged against the lights now.
            let landing = map.landing(pos, hd, action.motor);
            let expect_red = landing.as_ref().is_some_and(|l| {
                l.entered.iter().any(|&(cell, h)| {
                    let light = step(step(cell, h.forward(), 1), h.right(), 1);
                    map.tile(light) == Tile::Light
                        && map.governed_by(light) == vec![(cell, h)]
                        && world.light_value_at(&before, light) == Some(SignValue::Red)
                })
            });
            let t = env.step(a);
            prop_assert_eq!(t.outcome.off_road, landing.is_none());
            prop_assert_eq!(t.outcome.red_light, expect_red, "move {} from {:?} {}", action, pos, hd);
            reds += t.outcome.red_light as u32;
            // Never on a building, always facing road.
            let (now, h) = world.pose(env.world_state().pose);
            prop_assert!(map.is_road(now));
            prop_assert!(map.is_road(step(now, h.forward(), 1)));
            if let Some(l) = &landing {
                prop_assert_eq!((now, h), l.pose);
            } else {
                prop_assert_eq!((now, h), (pos, hd));
            }
            // The state is a valid code, its occupancy digits are the cells around the agent.
            prop_assert!(t.state < state::N_STATES);
            let code = state::format(t.state);
            prop_assert_eq!(state::parse(&code), Some(t.state));
            for (i, loc) in Location::ALL.iter().enumerate() {
                let cell = world.cell_at(env.world_state().pose, *loc);
                let digit = if map.is_road(cell) { '0' } else { '1' };
                prop_assert_eq!(code.as_bytes()[i] as char, digit);
            }
            if action.attention.0.is_none() {
                prop_assert_eq!(code.as_bytes()[6], b'9');
            }
            s = t.state;
        }
        let _ = (s, reds);
    }

    #[test]
    fn learning_stays_finite_and_replays_identically(map in city(), seed in any::<u64>(), steps in 50usize..400) {
        let world = World::new(map, 0.2);
        let rules = Critic::rules(&parse_rules("t", TABLE2_RULES).unwrap(), &Config::default());
        let traffic = Critic::traffic(&Config::default(), true);
        let methods = [Method::QLearning, Method::Sarsa, Method::ExpectedSarsa, Method::DoubleQ, Method::QLambda { lambda: 0.9 }];
        for (critic, method) in [&rules, &traffic].into_iter().flat_map(|c| methods.map(|m| (c, m))) {
            let run = || {
                let mut env = Env::new(&world, Symbolic, PaperActions, critic, stream(seed, 1));
                let mut agent = stream(seed, 2);
                let policy = Policy::EpsilonGreedy(Schedule::Constant(0.3));
                let params = AgentParams { method, step_size: StepSize::Constant(0.3), gamma: 0.9, policy, ..AgentParams::default() };
                let mut learner = Agent::new(&params, state::N_STATES, Action::COUNT).unwrap();
                let mut trace = Vec::new();
                for ep in 0..3 {
                    learner.begin_episode(ep, 3);
                    let mut s = env.reset();
                    for _ in 0..steps {
                        let a = learner.act(s, &mut agent);
                        let t = env.step(a);
                        learner.learn(s, a, t.reward, t.state, &mut agent);
                        trace.push((s, a, t.reward.to_bits(), t.state));
                        s = t.state;
                    }
                }
                (trace, learner)
            };
            let (one, learner) = run();
            let (two, _) = run();
            prop_assert!(learner.q().all_finite());
            prop_assert!(learner.divergence().is_none());
            prop_assert_eq!(one, two);
        }
    }
}

/// The generator is worth testing with: most of its maps have lights, crosses
/// and removed segments, and they differ from one another.
#[test]
fn the_map_generator_makes_varied_signalised_maps() {
    use proptest::strategy::ValueTree;
    let mut runner = proptest::test_runner::TestRunner::new(config());
    let mut with_lights = 0;
    let mut with_crosses = 0;
    let mut shapes = std::collections::BTreeSet::new();
    for _ in 0..100 {
        let map = city().new_tree(&mut runner).unwrap().current();
        with_lights += !map.lights().is_empty() as u32;
        with_crosses += map.roads().iter().any(|p| map.road_neighbours(*p) == 4) as u32;
        shapes.insert((
            map.width(),
            map.height(),
            map.roads().len(),
            map.lights().len(),
        ));
    }
    assert!(with_lights >= 80, "{with_lights} of 100 maps have lights");
    assert!(
        with_crosses >= 50,
        "{with_crosses} of 100 maps have crosses"
    );
    assert!(shapes.len() >= 40, "{} distinct maps of 100", shapes.len());
}
