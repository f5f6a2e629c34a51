//! The state on a map with road users (issue #15): the content digit of an
//! attended car, pedestrian, light and empty cell, one digit per attended cell
//! with sets, the paper's timing rule (the look chosen with a motor action
//! filters the percept after the move), and the paper's maps untouched.

use glance_core::action::{ActionSpace, SetActions, Sight};
use glance_core::config::{Config, CriticKind};
use glance_core::critic::Critic;
use glance_core::env::Env;
use glance_core::perception::{Perception, RoadView};
use glance_core::setup::{Preset, Rng, Setup, stream};
use glance_world::{Heading, SignValue, Traffic, World, builtin};

/// Map `e` with its cars and pedestrians, but none running a red light and
/// none arriving on their own: every road user a test needs it places itself.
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
/// The light that governs heading N into the cross (cross + forward + right).
const LIGHT_N: (i32, i32) = (4, 6);

struct Bench<'a> {
    env: Env<'a, RoadView, SetActions, Rng>,
}

impl<'a> Bench<'a> {
    fn new(world: &'a World, critic: &'a Critic, sight: Sight) -> Bench<'a> {
        let mut env = Env::new(
            world,
            RoadView::new(sight),
            SetActions::new(sight),
            critic,
            stream(3, 1),
        );
        env.reset();
        let ws = env.world_state_mut();
        world.freeze_lights(ws);
        world.clear_road_users(ws);
        env.place(world.pose_id(TWO_BEFORE, Heading::N).unwrap());
        Bench { env }
    }

    /// Take the action named `name`; the state after it, printed.
    fn step(&mut self, name: &str) -> String {
        let a = self.env.actions().parse(name).unwrap();
        let t = self.env.step(a);
        self.env.perception().format(t.state)
    }
}

#[test]
fn content_digit_of_an_attended_empty_cell_light_car_and_pedestrian() {
    let world = world_e();
    let critic = Critic::traffic(&Config::default(), true);
    // Empty: the crossing ahead holds nobody; nothing attended.
    let mut b = Bench::new(&world, &critic, Sight::Cells(1));
    assert_eq!(b.step("N+F"), "0001019@F");
    assert_eq!(b.step("N+N"), "0001019");
    // A light: red, then green, read at FR after driving onto the crossing.
    for (value, want) in [
        (SignValue::Red, "1010002@FR"),
        (SignValue::Green, "1010003@FR"),
    ] {
        let mut b = Bench::new(&world, &critic, Sight::Cells(1));
        world.set_light(b.env.world_state_mut(), LIGHT_N, value);
        assert_eq!(b.step("F+FR"), want);
    }
    // A car waiting at the red light on the crossing ahead, in the agent's lane.
    let mut b = Bench::new(&world, &critic, Sight::Cells(1));
    let ws = b.env.world_state_mut();
    world.set_light(ws, LIGHT_N, SignValue::Red);
    assert!(world.add_car(ws, world.pose_id(CROSSING, Heading::N).unwrap()));
    assert_eq!(b.step("N+F"), "0001014@F");
    // Driving into it is a collision: the agent stays, and sees the car still.
    let a = b.env.actions().parse("F+F").unwrap();
    let t = b.env.step(a);
    assert!(t.outcome.collision);
    assert_eq!(t.reward, Config::default().collision_reward);
    assert_eq!(b.env.perception().format(t.state), "0001014@F");
    // A pedestrian on the crossing ahead.
    let mut b = Bench::new(&world, &critic, Sight::Cells(1));
    assert!(world.add_pedestrian(b.env.world_state_mut(), CROSSING));
    assert_eq!(b.step("N+F"), "0001015@F");
}

#[test]
fn the_look_chosen_with_a_move_filters_the_percept_after_it() {
    let world = world_e();
    let critic = Critic::traffic(&Config::default(), true);
    let mut b = Bench::new(&world, &critic, Sight::Cells(1));
    world.set_light(b.env.world_state_mut(), LIGHT_N, SignValue::Red);
    // Before the move FR is the crossing east of the cross (a road, empty);
    // the look at FR chosen with F reads the light at FR after the move.
    assert_eq!(b.env.perception().format(b.env.state()), "0001019");
    assert_eq!(b.step("F+FR"), "1010002@FR");
    // And a look chosen now does not change the state it was chosen in.
    let before = b.env.state();
    let a = b.env.actions().parse("N+F").unwrap();
    let t = b.env.step(a);
    assert_ne!(t.state, before);
    assert_eq!(b.env.perception().format(t.state), "1010009@F");
}

#[test]
fn with_sets_one_content_digit_per_attended_cell() {
    let world = world_e();
    let critic = Critic::traffic(&Config::default(), true);
    let mut b = Bench::new(&world, &critic, Sight::Cells(2));
    let ws = b.env.world_state_mut();
    world.set_light(ws, LIGHT_N, SignValue::Green);
    assert!(world.add_pedestrian(ws, (5, 4)));
    // From the crossing: FR is the light, L the crossing west of the cross.
    assert_eq!(b.step("F+FR+L"), "1010003@FR,5@L");
    let mut o = Bench::new(&world, &critic, Sight::Oracle);
    world.set_light(o.env.world_state_mut(), LIGHT_N, SignValue::Red);
    // The oracle: six digits in field-of-view order FL FF FR L F R.
    let s = o.step("F");
    assert_eq!(&s[..6], "101000");
    assert_eq!(&s[8..9], "2", "{s}");
}

#[test]
fn maps_without_road_users_keep_the_papers_seven_digits() {
    for map in ["a", "b", "c", "d"] {
        let setup = Setup::new(Config {
            map: map.into(),
            ..Config::default()
        })
        .unwrap();
        assert_eq!(setup.preset(), Preset::Paper);
        assert_eq!(setup.n_states(), 192);
        assert_eq!(setup.format_state(0), "0000009");
    }
    let e = Setup::new(Config {
        map: "e".into(),
        ..Config::default()
    })
    .unwrap();
    assert_eq!(e.preset(), Preset::Roads(Sight::Cells(1)));
    assert_eq!(e.n_states(), RoadView::new(Sight::Cells(1)).n_states());
    let traffic = Setup::new(Config {
        map: "e".into(),
        critic: CriticKind::Traffic,
        attention_cells: 3,
        ..Config::default()
    })
    .unwrap();
    assert_eq!(traffic.preset(), Preset::Roads(Sight::Cells(3)));
}

#[test]
fn the_visual_world_perceives_road_view_states_on_a_map_with_road_users() {
    use glance_core::config::PerceptionKind;
    use glance_core::perception::visual::AttentionMode;
    for (perception, mode) in [
        (PerceptionKind::Visual, AttentionMode::TopDown),
        (PerceptionKind::VisualBottomUp, AttentionMode::BottomUp),
    ] {
        let config = |map: &str| Config {
            map: map.into(),
            perception,
            train_images: 10,
            ..Config::default()
        };
        let e = Setup::new(config("e")).unwrap();
        assert_eq!(e.preset(), Preset::VisualRoads(mode));
        assert!(e.visual_params().road_users);
        let view = RoadView::new(Sight::Cells(1));
        assert_eq!(e.n_states(), view.n_states());
        assert_eq!(e.n_actions(), 28);
        let s = view.parse("0001014@F").unwrap();
        assert_eq!(e.format_state(s), "0001014@F");
        assert_eq!(e.visual(1).unwrap().n_states(), view.n_states());
        // The paper's maps keep the paper's visual world.
        let c = Setup::new(config("c")).unwrap();
        assert_eq!(c.preset(), Preset::Visual(mode));
        assert!(!c.visual_params().road_users);
        assert_eq!(c.n_states(), 192);
    }
}
