//! The asymmetric learners through the one trainer: the world's hidden state
//! reaches the learner (and only a learner that asks for it), a run resumed
//! from a checkpoint ends with the table, critic and checkpoint of the run
//! never stopped, the outcomes of a step's light flips are every phase the
//! lights read could have come to, with their probabilities, and the
//! settings it cannot serve are refused by name.

use std::collections::HashMap;

use glance_core::action::{ActionSpace, PaperActions};
use glance_core::checkpoint::Checkpoint;
use glance_core::config::{Config, LearnerKind};
use glance_core::critic::Critic;
use glance_core::env::Env;
use glance_core::perception::{Perception, Symbolic};
use glance_core::setup::{Setup, stream};
use glance_core::trainer::Trainer;
use glance_learn::{Outcome, Outcomes};
use glance_world::World;
use rand::{RngExt, SeedableRng};

fn config(pairs: &[&str]) -> Config {
    let mut config = Config {
        episodes: 30,
        episode_steps: 40,
        eval_episodes: 2,
        ..Config::default()
    };
    for kv in ["map=c", "critic=traffic", "decision_stats=true"]
        .iter()
        .chain(pairs)
    {
        config.set(kv).unwrap();
    }
    config
}

#[test]
fn asymmetric_learners_resume_to_the_same_table_and_critic() {
    for learner in ["asymmetric", "asymmetric-looks"] {
        for radius in [None, Some("hidden_radius=3")] {
            for flips in [None, Some("expected_flips=true")] {
                let mut pairs = vec![
                    format!("learner={learner}"),
                    "alpha_schedule=per-pair".into(),
                    "omega=0.6".into(),
                ];
                pairs.extend(radius.map(String::from));
                pairs.extend(flips.map(String::from));
                let refs: Vec<&str> = pairs.iter().map(String::as_str).collect();
                let setup = Setup::new(config(&refs)).unwrap();
                let mut whole = Trainer::new(&setup).unwrap();
                while !whole.finished() {
                    whole.episode().unwrap();
                }
                let st = whole.learner().state();
                let critic = st.hidden.as_ref().expect("the run keeps its critic");
                assert!(
                    !critic.rows.is_empty(),
                    "{learner}: the critic met no state"
                );
                // Every look of the step's motor is learned when the learner asks for
                // them: 7 updates a step with the paper's actions, else 1.
                let per_step = if learner == "asymmetric-looks" { 7 } else { 1 };
                assert_eq!(st.updates, 30 * 40 * per_step, "{learner}");

                let mut cut = Trainer::new(&setup).unwrap();
                for _ in 0..11 {
                    cut.episode().unwrap();
                }
                let bytes = cut.checkpoint().encode();
                let ckpt = Checkpoint::decode("checkpoint.json", &bytes).unwrap();
                let mut resumed = Trainer::resume(&setup, &ckpt).unwrap();
                while !resumed.finished() {
                    resumed.episode().unwrap();
                }
                assert_eq!(
                    resumed.checkpoint().encode(),
                    whole.checkpoint().encode(),
                    "{learner} {radius:?}"
                );
                let (a, b) = (resumed.finish().unwrap(), whole.finish().unwrap());
                assert!(a.q == b.q);
                assert_eq!(format!("{:?}", a.decisions), format!("{:?}", b.decisions));
            }
        }
    }
}

#[test]
fn expected_flips_change_the_critic_and_nothing_for_a_learner_that_does_not_ask() {
    let run = |pairs: &[&str]| {
        let setup = Setup::new(config(pairs)).unwrap();
        let mut trainer = Trainer::new(&setup).unwrap();
        while !trainer.finished() {
            trainer.episode().unwrap();
        }
        // What was learned (the checkpoint also holds the configuration).
        format!("{:?}", trainer.learner().state())
    };
    let looks = ["learner=asymmetric-looks", "hidden_radius=3"];
    assert!(
        run(&looks) != run(&[looks[0], looks[1], "expected_flips=true"]),
        "the expectation changes the critic's targets"
    );
    assert!(
        run(&["learner=q-learning"]) == run(&["learner=q-learning", "expected_flips=true"]),
        "Q-learning is not given outcomes"
    );
}

/// Every phase the lights read after a step could have come to, derived
/// here from the world alone: per hidden key, how it comes about and the
/// percept of each action with the step's motor.
fn outcomes_by_hand(
    world: &World,
    before: &glance_world::WorldState,
    after: &glance_world::WorldState,
    actions: &[usize],
) -> HashMap<u64, (Outcome, Vec<usize>)> {
    let read: Vec<usize> = (0..after.phase.len())
        .filter(|&j| world.hidden_bit(after.pose, j).is_some())
        .collect();
    let mut out = HashMap::new();
    for mask in 0u32..1 << read.len() {
        let mut ws = after.clone();
        let mut o = Outcome::default();
        for (i, &j) in read.iter().enumerate() {
            if mask >> i & 1 == 1 {
                ws.phase[j] ^= 1;
            }
            if world.hidden_bit(before.pose, j).is_none() {
                o.new += 1;
            } else if ws.phase[j] == before.phase[j] {
                o.stayed += 1;
            } else {
                o.flipped += 1;
            }
        }
        o.key = world.hidden_key(&ws);
        let states = actions
            .iter()
            .map(|&b| Symbolic.perceive(world, &ws, PaperActions.decode(b).1))
            .collect();
        out.insert(o.key, (o, states));
    }
    out
}

#[test]
fn the_outcomes_of_a_step_are_every_phase_the_lights_read_could_have_come_to() {
    let map = glance_world::builtin("c").unwrap().unwrap();
    let critic = Critic::traffic(&Config::default(), true);
    for radius in [None, Some(3), Some(1)] {
        let world = World::new(map.clone(), 0.1).with_hidden_radius(radius);
        let mut env = Env::new(&world, Symbolic, PaperActions, &critic, stream(7, 1));
        env.reset();
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
        let mut out = Outcomes::default();
        let (mut flipped, mut newly_read) = (0, 0);
        for _ in 0..3000 {
            let before = env.world_state().clone();
            // Mostly forward, so that the agent drives through the junctions.
            let a = if rng.random_bool(0.7) {
                rng.random_range(0..7)
            } else {
                rng.random_range(0..28)
            };
            let t = env.step(a);
            let after = env.world_state().clone();
            env.outcomes(before.pose, &before.phase, t.motor, &mut out);
            assert_eq!(env.world_state(), &after, "the world is left as it is");
            let m = out.actions.len();
            assert_eq!(m, 7, "the seven looks of the step's motor");
            assert!(out.actions.contains(&a));
            // The first outcome is the one that happened.
            assert_eq!(out.worlds[0].key, env.hidden_key());
            for (k, &b) in out.actions.iter().enumerate() {
                assert_eq!(out.states[k], env.would_see(b));
            }
            for p in [0.1, 0.37] {
                let total: f64 = out.worlds.iter().map(|o| o.probability(p)).sum();
                assert!((total - 1.0).abs() < 1e-12, "probabilities sum to {total}");
            }
            let expected = outcomes_by_hand(&world, &before, &after, &out.actions);
            assert_eq!(out.worlds.len(), expected.len());
            for (o, world) in out.worlds.iter().enumerate() {
                let (want, states) = &expected[&world.key];
                assert_eq!(world, want);
                assert_eq!(&out.states[o * m..(o + 1) * m], &states[..]);
            }
            flipped += out.worlds[0].flipped as u32;
            newly_read += (out.worlds[0].new > 0) as u32;
        }
        assert!(flipped > 0, "radius {radius:?}: some light read flips");
        if radius.is_some() {
            assert!(
                newly_read > 0,
                "radius {radius:?}: some step starts reading a light"
            );
        }
    }
}

#[test]
fn a_learner_that_does_not_ask_is_not_told_the_hidden_state() {
    let setup = Setup::new(config(&["learner=q-learning"])).unwrap();
    let mut trainer = Trainer::new(&setup).unwrap();
    trainer.episode().unwrap();
    assert!(trainer.learner().state().hidden.is_none());
    assert_eq!(setup.config.learner, LearnerKind::QLearning);
}

#[test]
fn the_hidden_key_names_pose_and_the_lights_read() {
    let map = glance_world::builtin("c").unwrap().unwrap();
    let world = World::new(map.clone(), 0.1);
    assert!(world.hidden_key_fits());
    let mut ws = world.initial_state();
    let before = world.hidden_key(&ws);
    assert_eq!(before & 0xff_ffff, u64::from(ws.pose));
    ws.phase[0] ^= 1;
    let flipped = world.hidden_key(&ws);
    assert_ne!(before, flipped, "every light is read by default");
    // A radius that reaches every light reads them all, in the same bits.
    let far = World::new(map.clone(), 0.1).with_hidden_radius(Some(1000));
    let near = World::new(map, 0.1).with_hidden_radius(Some(0));
    let mut ws = world.initial_state();
    let mut at_a_light = 0;
    let m = world.map();
    let poses: Vec<u32> = (0..m.height() as i32)
        .flat_map(|r| (0..m.width() as i32).map(move |c| (r, c)))
        .flat_map(|cell| glance_world::Heading::ALL.map(|h| world.pose_id(cell, h)))
        .flatten()
        .collect();
    for &pose in &poses {
        ws.pose = pose;
        assert_eq!(far.hidden_key(&ws), world.hidden_key(&ws));
        // Radius 0 reads only the junction the agent stands in.
        let k = near.hidden_key(&ws);
        let mut flipped = ws.clone();
        flipped.phase.iter_mut().for_each(|p| *p ^= 1);
        let on_signal = world.signals().contains(&world.pose(pose).0);
        assert_eq!(k != near.hidden_key(&flipped), on_signal, "pose {pose}");
        at_a_light += on_signal as u32;
    }
    assert_eq!(near.hidden_lights(), 1);
    assert!(at_a_light > 0, "some pose stands in a signalised junction");
}

#[test]
fn settings_the_asymmetric_learners_cannot_serve_are_refused_by_name() {
    let refused = |pairs: &[&str]| match Setup::new(config(pairs)) {
        Ok(_) => panic!("{pairs:?} was accepted"),
        Err(e) => e.to_string(),
    };
    let e = refused(&["learner=asymmetric", "map=e"]);
    assert!(
        e.contains("learner = \"asymmetric\"") && e.contains("road users"),
        "{e}"
    );
    let e = refused(&["learner=asymmetric-looks", "perception=visual"]);
    assert!(
        e.contains("learner = \"asymmetric-looks\"") && e.contains("perception = \"visual\""),
        "{e}"
    );
    let e = refused(&[
        "learner=asymmetric",
        "perception=visual",
        "expected_flips=true",
    ]);
    assert!(
        e.contains("expected_flips = true") && e.contains("perception = \"visual\""),
        "{e}"
    );
    // A city whose every approach carries a light: 12 signalised
    // intersections in reach of every pose, more than the expectation takes.
    let dir = tempfile::tempdir().unwrap();
    let spec = glance_world::city::CitySpec {
        row_gaps: vec![4, 4, 4],
        col_gaps: vec![4, 4, 4],
        cut: u64::MAX,
        lights: u64::MAX,
    };
    let (src, _) = glance_world::city::city_with_source(&spec).unwrap();
    let path = dir.path().join("city.toml");
    std::fs::write(&path, src).unwrap();
    let map = format!("map={}", path.display());
    let e = refused(&["learner=asymmetric-looks", "expected_flips=true", &map]);
    assert!(
        e.contains("expected_flips = true") && e.contains("set hidden_radius lower"),
        "{e}"
    );
    Setup::new(config(&[
        "learner=asymmetric-looks",
        "expected_flips=true",
        "hidden_radius=3",
        &map,
    ]))
    .expect("a radius makes it fit");
}
