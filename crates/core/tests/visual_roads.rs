//! The visual world on maps with other road users (issue #15): higher
//! vision's accuracy on the new classes against the renderer's ground truth,
//! the same states from pixels as the symbolic world's, and visual runs on
//! map `e` through the one trainer.

use std::sync::{Arc, OnceLock};

use glance_core::action::{ActionSpace, Look, SetActions, Sight};
use glance_core::config::{Config, CriticKind, PerceptionKind};
use glance_core::critic::Critic;
use glance_core::env::Env;
use glance_core::perception::visual::{Accuracy, AttentionMode, Classifiers, Visual, VisualParams};
use glance_core::perception::{Perception, RoadView};
use glance_core::setup::{Preset, Rng, Setup, stream};
use glance_core::trainer::{RunResult, train};
use glance_vision::render::{RenderParams, SignClass};
use glance_world::{Heading, Location, SignValue, Traffic, World, builtin};
use rand::RngExt as _;

/// Scenes higher vision is trained on for these tests: the configuration's default.
const TRAIN_IMAGES: usize = 1500;

fn road_params() -> VisualParams {
    VisualParams {
        road_users: true,
        train_images: TRAIN_IMAGES,
        ..VisualParams::default()
    }
}

fn classifiers() -> Arc<Classifiers> {
    static C: OnceLock<Arc<Classifiers>> = OnceLock::new();
    C.get_or_init(|| Arc::new(Classifiers::train(&road_params(), 1).unwrap()))
        .clone()
}

fn print(name: &str, a: &Accuracy) {
    println!(
        "{name}: {} scenes, {:.2}% of AOIs, occupancy digits {:.2}%, whole layouts {:.2}%",
        a.images,
        100.0 * a.sign,
        100.0 * a.digits,
        100.0 * a.layouts
    );
    for (class, n, f) in a.per_class() {
        println!("  {:>10}: {:.2}% of {n}", class.name(), 100.0 * f);
    }
    println!("  confusion [truth][recognised]: {:?}", a.confusion);
}

/// Every class, the new ones (car, pedestrian) among them, is recognised on
/// at least 98% of its AOIs in fresh scenes (1000 scenes, six AOIs each),
/// noise-free and with the sensor's noise. A parked car on a building is a
/// distractor (class none), a car on the road a road user (class car).
#[test]
fn higher_vision_reads_cars_and_pedestrians_on_fresh_renders() {
    let vp = road_params();
    let c = classifiers();
    let clean = c.accuracy(&vp, &RenderParams::clean(32), 1000, 77).unwrap();
    let noisy = c.accuracy(&vp, &vp.render, 1000, 78).unwrap();
    print("noise-free", &clean);
    print("default noise", &noisy);
    for a in [&clean, &noisy] {
        assert_eq!(a.classes, SignClass::COUNT);
        for (class, n, f) in a.per_class() {
            assert!(n >= 300, "{}: only {n} test AOIs", class.name());
            assert!(f >= 0.98, "{}: {:.4} of {n} AOIs", class.name(), f);
        }
    }
}

/// Map `e` with one car, none running a red light and no pedestrian arriving
/// on its own (the road-view tests' bench).
fn world_e() -> World {
    let map = builtin("e").unwrap().unwrap();
    World::with_traffic(
        map,
        0.1,
        Traffic {
            cars: 1,
            car_red_run_p: 0.0,
            pedestrian_p: 0.0,
        },
    )
    .unwrap()
}

/// Cross (5, 5) of map e; heading N the agent comes up column 5 from row 7.
const TWO_BEFORE: (i32, i32) = (7, 5);
const CROSSING: (i32, i32) = (6, 5);
/// The light that governs heading N into the cross.
const LIGHT_N: (i32, i32) = (4, 6);

fn visual(mode: AttentionMode) -> Visual {
    let vp = VisualParams {
        mode,
        ..road_params()
    };
    Visual::new(vp, classifiers(), 5).unwrap()
}

fn bench<'a>(world: &'a World, critic: &'a Critic) -> Env<'a, Visual, SetActions, Rng> {
    let sight = Sight::Cells(1);
    let mut env = Env::new(
        world,
        visual(AttentionMode::TopDown),
        SetActions::new(sight),
        critic,
        stream(3, 1),
    );
    env.reset();
    let ws = env.world_state_mut();
    world.freeze_lights(ws);
    world.clear_road_users(ws);
    env.place(world.pose_id(TWO_BEFORE, Heading::N).unwrap());
    env
}

fn step(env: &mut Env<'_, Visual, SetActions, Rng>, name: &str) -> String {
    let a = env.actions().parse(name).unwrap();
    let t = env.step(a);
    env.perception().format(t.state)
}

/// From pixels, the content digits of an attended empty cell, light, car and
/// pedestrian are the symbolic world's (`road_view.rs` checks the same
/// strings against `RoadView`).
#[test]
fn the_pixels_give_the_content_digit_of_an_empty_cell_light_car_and_pedestrian() {
    let world = world_e();
    let critic = Critic::traffic(&Config::default(), true);
    let mut b = bench(&world, &critic);
    assert_eq!(step(&mut b, "N+F"), "0001019@F");
    assert_eq!(step(&mut b, "N+N"), "0001019");
    for (value, want) in [
        (SignValue::Red, "1010002@FR"),
        (SignValue::Green, "1010003@FR"),
    ] {
        let mut b = bench(&world, &critic);
        world.set_light(b.world_state_mut(), LIGHT_N, value);
        assert_eq!(step(&mut b, "F+FR"), want);
    }
    let mut cars = 0;
    for heading in Heading::ALL {
        // A car ahead on the crossing, driving away, oncoming or across,
        // perceived where it stands (no step: cars move after the agent).
        let mut b = bench(&world, &critic);
        world.clear_road_users(b.world_state_mut());
        let ws = b.world_state_mut();
        world.place(ws, world.pose_id(TWO_BEFORE, Heading::N).unwrap());
        let Some(pose) = world.pose_id(CROSSING, heading) else {
            continue;
        };
        assert!(world.add_car(ws, pose), "{heading:?}");
        let ws = b.world_state().clone();
        let s = b
            .perception_mut()
            .perceive(&world, &ws, Look::of(Location::F));
        assert_eq!(b.perception().format(s), "0001014@F", "{heading:?}");
        cars += 1;
    }
    assert!(cars >= 2, "both lanes of the crossing");
    let mut b = bench(&world, &critic);
    assert!(world.add_pedestrian(b.world_state_mut(), CROSSING));
    assert_eq!(step(&mut b, "N+F"), "0001015@F");
}

/// Along random drives on map `e` (its cars and pedestrians as they come,
/// random looks), the state read from pixels with top-down attention is the
/// symbolic `RoadView` state of the same world and look at least 98% of the
/// time, and its content digit is right on at least 98% of the looks.
#[test]
fn top_down_the_pixels_give_the_symbolic_state() {
    let setup = Setup::with_classifiers(
        Config {
            map: "e".into(),
            perception: PerceptionKind::Visual,
            train_images: TRAIN_IMAGES,
            ..Config::default()
        },
        classifiers(),
    )
    .unwrap();
    let world = &setup.world;
    let mut env = Env::new(
        world,
        setup.visual(1).unwrap(),
        setup.set_actions(),
        &setup.critic,
        stream(11, 1),
    );
    let mut symbolic = RoadView::new(Sight::Cells(1));
    let mut rng = stream(11, 2);
    let (mut same, mut steps) = (0u32, 0u32);
    for episode in 0..20 {
        env.reset();
        for _ in 0..50 {
            // Legal moves mostly, so that the drive goes somewhere.
            let a = rng.random_range(0..env.actions().n_actions());
            let t = env.step(a);
            let want = symbolic.perceive(world, env.world_state(), t.look);
            same += (t.state == want) as u32;
            steps += 1;
            if t.state != want && episode < 2 {
                println!(
                    "pixels {} symbolic {}",
                    env.perception().format(t.state),
                    symbolic.format(want)
                );
            }
        }
    }
    let st = env.perception().stats;
    println!("{same} of {steps} states the symbolic ones; {st:?}");
    assert!(
        f64::from(same) >= 0.98 * f64::from(steps),
        "{same} of {steps}"
    );
    assert!(st.looks > 500, "{st:?}");
    assert!(
        (st.looks - st.sign_errors) as f64 >= 0.98 * st.looks as f64,
        "{st:?}"
    );
    assert!(st.road_user_reads >= 20, "{st:?}");
    assert!(
        st.road_user_reads_right as f64 >= 0.98 * st.road_user_reads as f64,
        "{st:?}"
    );
    // Top-down, the AOI stays on the attended tile.
    assert!(st.aoi_elsewhere * 50 <= st.looks, "{st:?}");
}

/// A small visual training run on map `e` through the one trainer.
fn visual_run(mode: AttentionMode, seed: u64) -> RunResult {
    let perception = match mode {
        AttentionMode::TopDown => PerceptionKind::Visual,
        AttentionMode::BottomUp => PerceptionKind::VisualBottomUp,
    };
    let config = Config {
        map: "e".into(),
        perception,
        critic: CriticKind::Traffic,
        episodes: 60,
        episode_steps: 50,
        eval_episodes: 10,
        train_images: TRAIN_IMAGES,
        seed,
        ..Config::default()
    };
    let setup = Setup::with_classifiers(config, classifiers()).unwrap();
    assert_eq!(setup.preset(), Preset::VisualRoads(mode));
    train(&setup, &|| {}).unwrap()
}

/// Top-down and bottom-up visual runs on map `e`: the trainer runs them,
/// counts the collisions, keeps where the agent looked, and higher vision
/// reads the content of at least 98% of the attended steps right, learning
/// and in evaluation. Bottom-up, the AOI goes where the saliency peaks, off
/// the attended tile far more often than top-down.
#[test]
fn visual_runs_on_map_e_top_down_and_bottom_up() {
    let top = visual_run(AttentionMode::TopDown, 1);
    let bottom = visual_run(AttentionMode::BottomUp, 1);
    for (name, run) in [("top-down", &top), ("bottom-up", &bottom)] {
        let v = run.vision.expect("a visual run keeps its statistics");
        let learned: u32 = run.episodes.iter().map(|m| m.collisions).sum();
        println!(
            "{name}: collisions {learned} while learning, {} in {} evaluation episodes; red lights {}; eval reward/step {:.3}; {v:?}",
            run.eval.collisions, run.eval.episodes, run.eval.red_lights, run.eval.avg_reward
        );
        assert!(learned > 0, "{name}: an exploring agent on map e collides");
        assert!(run.looks.is_some(), "{name}");
        assert_eq!(run.q.n_states(), RoadView::new(Sight::Cells(1)).n_states());
        for st in [v.learning, v.evaluation] {
            if st.looks > 0 {
                assert!(
                    (st.looks - st.sign_errors) as f64 >= 0.98 * st.looks as f64,
                    "{name}: {st:?}"
                );
                assert!(st.layout_errors * 50 <= st.percepts, "{name}: {st:?}");
            }
        }
        assert!(v.learning.looks > 1000, "{name}: {v:?}");
    }
    let (t, b) = (
        top.vision.unwrap().learning,
        bottom.vision.unwrap().learning,
    );
    let share = |s: glance_core::perception::visual::AttentionStats| {
        s.aoi_elsewhere as f64 / s.looks.max(1) as f64
    };
    assert!(share(b) > share(t) + 0.2, "bottom-up {b:?}, top-down {t:?}");
    // Same seed, same run.
    let again = visual_run(AttentionMode::TopDown, 1);
    assert_eq!(again.q, top.q);
    assert_eq!(again.vision, top.vision);
}
