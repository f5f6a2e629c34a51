//! States as the paper prints them, and the timing rule of Table 1 (SPEC §3–4).

use glance_core::action::PaperActions;
use glance_core::config::Config;
use glance_core::critic::{Critic, TABLE2_RULES, parse_rules};
use glance_core::env::Env;
use glance_core::perception::Symbolic;
use glance_core::setup::stream;
use glance_core::state;
use glance_world::{Action, Heading, SignValue, World, builtin};

fn a(name: &str) -> usize {
    Action::parse(name).unwrap().index()
}

/// Map `a` without light flips; the cross is at row 4, column 4 and the
/// northbound approach's light at row 3, column 5.
fn setup() -> (World, Critic) {
    let world = World::new(builtin("a").unwrap().unwrap(), 0.0);
    let critic = Critic::rules(&parse_rules("t", TABLE2_RULES).unwrap(), &Config::default());
    (world, critic)
}

#[test]
fn states_two_before_one_before_and_in_a_cross() {
    let (world, critic) = setup();
    let mut env = Env::new(&world, Symbolic, PaperActions, &critic, stream(1, 1));
    env.reset();
    let two_before = world.pose_id((6, 4), Heading::N).unwrap();
    assert_eq!(state::format(env.place(two_before)), "0001019");

    // Attending FR two cells before shows the light's colour one cell before.
    world.set_light(env.world_state_mut(), (3, 5), SignValue::Red);
    let t = env.step(a("F+FR"));
    assert_eq!(state::format(t.state), "1010002");
    assert_eq!(t.reward, 3.0, "rule 1 pays F+FR");
    // Waiting and watching: still red, then green.
    assert_eq!(state::format(env.step(a("N+FR")).state), "1010002");
    world.set_light(env.world_state_mut(), (3, 5), SignValue::Green);
    let t = env.step(a("N+FR"));
    assert_eq!(state::format(t.state), "1010003");
    assert_eq!(t.reward, 3.0, "rule 2 pays N+FR at red");
    // Go at green, attending nothing: in the cross the sign digit is 9.
    let t = env.step(a("F+N"));
    assert_eq!(state::format(t.state), "1011019");
    assert_eq!(t.reward, 2.0, "rule 3 pays F+N at green");
    assert!(!t.outcome.red_light);
    assert_eq!(
        env.step(a("F+N")).reward,
        2.0,
        "rule 4–5 pays F+N in the cross"
    );
}

#[test]
fn attending_nothing_or_late_yields_nine() {
    let (world, critic) = setup();
    let mut env = Env::new(&world, Symbolic, PaperActions, &critic, stream(1, 1));
    env.reset();
    let two_before = world.pose_id((6, 4), Heading::N).unwrap();
    env.place(two_before);
    world.set_light(env.world_state_mut(), (3, 5), SignValue::Green);
    // Attending nothing: one cell before, the light is unknown.
    let t = env.step(a("F+N"));
    assert_eq!(state::format(t.state), "1010009");
    assert_eq!(t.reward, -1.0, "rule 1 wants F+FR");
    // Attending the cell that will hold the light only after the move is not the light now:
    // FF two cells before is the cross itself, and one cell before FF is a road.
    env.place(two_before);
    assert_eq!(state::format(env.step(a("F+FF")).state), "1010009");
    // Looking late (one cell before) shows the colour a step later.
    assert_eq!(state::format(env.step(a("N+FR")).state), "1010003");
}

#[test]
fn off_road_stays_and_earns_minus_two_under_both_critics() {
    let (world, rules) = setup();
    let traffic = Critic::traffic(&Config::default(), true);
    for critic in [&rules, &traffic] {
        let mut env = Env::new(&world, Symbolic, PaperActions, critic, stream(1, 1));
        env.reset();
        // Heading N at (2, 4) the corner is ahead: F would face a wall.
        let pose = world.pose_id((2, 4), Heading::N).unwrap();
        let s = env.place(pose);
        let t = env.step(a("F+FR"));
        assert!(t.outcome.off_road);
        assert_eq!(t.reward, -2.0);
        assert_eq!(
            t.state, s,
            "the agent stayed; the attended cell holds no sign"
        );
        assert_eq!(env.world_state().pose, pose);
    }
}

#[test]
fn traffic_critic_punishes_running_the_red() {
    let (world, _) = setup();
    let traffic = Critic::traffic(&Config::default(), true);
    let mut env = Env::new(&world, Symbolic, PaperActions, &traffic, stream(1, 1));
    env.reset();
    env.place(world.pose_id((5, 4), Heading::N).unwrap());
    world.set_light(env.world_state_mut(), (3, 5), SignValue::Red);
    let t = env.step(a("F+N"));
    assert!(t.outcome.red_light);
    assert_eq!(t.reward, 1.0 - 10.0);
    assert_eq!(
        world.pose(env.world_state().pose),
        ((4, 4), Heading::N),
        "the move still happens"
    );
}
