//! The asymmetric learners through the one trainer: the world's hidden state
//! reaches the learner (and only a learner that asks for it), a run resumed
//! from a checkpoint ends with the table, critic and checkpoint of the run
//! never stopped, and the settings it cannot serve are refused by name.

use glance_core::checkpoint::Checkpoint;
use glance_core::config::{Config, LearnerKind};
use glance_core::setup::Setup;
use glance_core::trainer::Trainer;
use glance_world::World;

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
            let mut pairs = vec![
                format!("learner={learner}"),
                "alpha_schedule=per-pair".into(),
                "omega=0.6".into(),
            ];
            pairs.extend(radius.map(String::from));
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
}
