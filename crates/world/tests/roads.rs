//! Other road users (issue #15): cars at lights, in queues and oncoming,
//! turning and re-spawning; pedestrians on crossings; each kind of collision;
//! and long random runs that never lock up or put two road users in one slot.

use std::collections::BTreeSet;

use glance_world::{
    CAR_PATIENCE, Content, Heading, Location, Map, Motor, PEDESTRIAN_STAY, RoadUsers, SignValue,
    World, WorldState, builtin,
};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// Map `a` (a figure eight through one signalised cross at row 4, column 4,
/// lights on its four corners), crossings `=` on the four arms of the cross,
/// and the given road-user keys.
fn map_a(keys: &str) -> Map {
    let grid = "\
#########
####....#
####.##.#
###T=T#.#
#..=.=..#
#.#T=T###
#.##.####
#....####
#########
";
    let src = format!(
        "name = \"a+\"\ndescription = \"map a with crossings\"\n{keys}\ngrid = \"\"\"\n{grid}\"\"\"\n"
    );
    Map::parse("a+.toml", &src).unwrap()
}

/// The cross of map `a`.
const X: (i32, i32) = (4, 4);
/// The light governing heading N into the cross (X + f + r).
const LIGHT_N: (i32, i32) = (3, 5);
/// The light governing heading E into the cross.
const LIGHT_E: (i32, i32) = (5, 5);

/// A state with the lights frozen, no road user, and the agent parked on the
/// west lobe's bottom road heading W, out of every test's way.
fn quiet(world: &World) -> (WorldState, Xoshiro256PlusPlus) {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
    let mut ws = world.reset(&mut rng);
    world.freeze_lights(&mut ws);
    world.clear_road_users(&mut ws);
    world.place(&mut ws, pose(world, (7, 3), Heading::W));
    (ws, rng)
}

fn pose(world: &World, pos: (i32, i32), h: Heading) -> u32 {
    world
        .pose_id(pos, h)
        .unwrap_or_else(|| panic!("{pos:?} {h} is a pose"))
}

/// The road users of a state of a world that has them.
fn users(ws: &WorldState) -> &RoadUsers {
    ws.road_users.as_deref().expect("a world with road users")
}

fn cars(world: &World, ws: &WorldState) -> Vec<((i32, i32), Heading)> {
    world.car_poses(ws).collect()
}

#[test]
fn a_car_stops_at_red_and_goes_at_green() {
    let w = World::new(map_a("cars = 1"), 0.0);
    let (mut ws, mut rng) = quiet(&w);
    assert!(w.add_car(&mut ws, pose(&w, (5, 4), Heading::N)));
    w.set_light(&mut ws, LIGHT_N, SignValue::Red);
    for _ in 0..10 {
        w.step(&mut ws, Motor::N, &mut rng);
        assert_eq!(cars(&w, &ws), vec![((5, 4), Heading::N)], "it waits at red");
    }
    w.set_light(&mut ws, LIGHT_N, SignValue::Green);
    w.step(&mut ws, Motor::N, &mut rng);
    let after = cars(&w, &ws)[0];
    assert!(
        [(X, Heading::N), ((4, 5), Heading::E), ((4, 3), Heading::W)].contains(&after),
        "at green it goes on: {after:?}"
    );
}

#[test]
fn cars_run_a_red_light_at_the_set_rate() {
    // One draw per red met: 4000 cars meeting red, p = 0.3. The standard error
    // is 0.0072; the margin of 0.035 is nearly five of them.
    let w = World::new(map_a("cars = 1\ncar_red_run_p = 0.3"), 0.0);
    let (base, mut rng) = quiet(&w);
    let trials = 4000;
    let mut runs = 0;
    for _ in 0..trials {
        let mut ws = base.clone();
        w.add_car(&mut ws, pose(&w, (5, 4), Heading::N));
        w.set_light(&mut ws, LIGHT_N, SignValue::Red);
        w.step(&mut ws, Motor::N, &mut rng);
        runs += (cars(&w, &ws)[0].0 != (5, 4)) as u32;
        // A car that decided to wait keeps waiting: it does not draw again.
        if cars(&w, &ws)[0].0 == (5, 4) {
            for _ in 0..3 {
                w.step(&mut ws, Motor::N, &mut rng);
            }
            assert_eq!(cars(&w, &ws)[0].0, (5, 4));
        }
    }
    let rate = runs as f64 / trials as f64;
    assert!((rate - 0.3).abs() < 0.035, "red-run rate {rate}");
    // And with the rate 0, no car ever runs.
    let w = World::new(map_a("cars = 1"), 0.0);
    let (mut ws, mut rng) = quiet(&w);
    w.add_car(&mut ws, pose(&w, (5, 4), Heading::N));
    w.set_light(&mut ws, LIGHT_N, SignValue::Red);
    for _ in 0..CAR_PATIENCE {
        w.step(&mut ws, Motor::N, &mut rng);
        assert_eq!(cars(&w, &ws)[0].0, (5, 4));
    }
}

#[test]
fn a_car_queues_behind_another_and_never_rear_ends_a_waiting_agent() {
    let w = World::new(map_a("cars = 2"), 0.0);
    let (mut ws, mut rng) = quiet(&w);
    w.add_car(&mut ws, pose(&w, (5, 4), Heading::N));
    w.add_car(&mut ws, pose(&w, (6, 4), Heading::N));
    w.set_light(&mut ws, LIGHT_N, SignValue::Red);
    for _ in 0..5 {
        w.step(&mut ws, Motor::N, &mut rng);
        assert_eq!(
            cars(&w, &ws),
            vec![((5, 4), Heading::N), ((6, 4), Heading::N)],
            "the second car queues"
        );
    }
    w.set_light(&mut ws, LIGHT_N, SignValue::Green);
    w.step(&mut ws, Motor::N, &mut rng);
    // The first goes; the second moves later in the same step into the lane it left.
    let now = cars(&w, &ws);
    assert_ne!(now[0].0, (5, 4));
    assert_eq!(now[1], ((5, 4), Heading::N));

    // The agent waiting at red with a car behind it: the car waits too.
    let (mut ws, mut rng) = quiet(&w);
    w.place(&mut ws, pose(&w, (5, 4), Heading::N));
    w.add_car(&mut ws, pose(&w, (6, 4), Heading::N));
    w.set_light(&mut ws, LIGHT_N, SignValue::Red);
    for _ in 0..CAR_PATIENCE {
        let out = w.step(&mut ws, Motor::N, &mut rng);
        assert!(!out.collision);
        assert_eq!(cars(&w, &ws), vec![((6, 4), Heading::N)]);
    }
}

#[test]
fn oncoming_cars_pass_each_other_in_their_own_lanes() {
    let w = World::new(map_a("cars = 2"), 0.0);
    let (mut ws, mut rng) = quiet(&w);
    let (north, south) = (pose(&w, (6, 4), Heading::N), pose(&w, (5, 4), Heading::S));
    assert_ne!(w.slot_of(north), w.slot_of(pose(&w, (6, 4), Heading::S)));
    assert!(w.add_car(&mut ws, north));
    assert!(w.add_car(&mut ws, south));
    w.step(&mut ws, Motor::N, &mut rng);
    assert_eq!(
        cars(&w, &ws),
        vec![((5, 4), Heading::N), ((6, 4), Heading::S)],
        "they swapped cells"
    );
    // A junction cell holds one road user at all: whatever the heading, one slot.
    let slots: BTreeSet<_> = Heading::ALL
        .iter()
        .map(|&h| w.slot_of(pose(&w, X, h)))
        .collect();
    assert_eq!(slots.len(), 1);
}

#[test]
fn cars_choose_uniformly_among_the_legal_moves() {
    // From one cell before the cross, heading N, F, TR and TL are legal.
    let w = World::new(map_a("cars = 1"), 0.0);
    let (base, mut rng) = quiet(&w);
    let trials = 3000;
    let mut seen = std::collections::BTreeMap::new();
    for _ in 0..trials {
        let mut ws = base.clone();
        w.add_car(&mut ws, pose(&w, (5, 4), Heading::N));
        w.set_light(&mut ws, LIGHT_N, SignValue::Green);
        w.step(&mut ws, Motor::N, &mut rng);
        *seen.entry(cars(&w, &ws)[0]).or_insert(0u32) += 1;
    }
    assert_eq!(seen.len(), 3, "{seen:?}");
    for (landing, n) in &seen {
        // Standard error 0.0086; margin about five of them.
        let share = *n as f64 / trials as f64;
        assert!((share - 1.0 / 3.0).abs() < 0.045, "{landing:?}: {share}");
    }
}

/// Whether a car went from `a` to `b` by one legal move (never a U-turn:
/// there is none among F, TR and TL).
fn legal_move(map: &Map, a: ((i32, i32), Heading), b: ((i32, i32), Heading)) -> bool {
    [Motor::F, Motor::TR, Motor::TL]
        .into_iter()
        .any(|m| map.landing(a.0, a.1, m).is_some_and(|l| l.pose == b))
}

#[test]
fn cars_move_only_by_legal_moves_and_never_turn_back() {
    let w = World::new(builtin("e").unwrap().unwrap(), 0.1);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let mut policy = Xoshiro256PlusPlus::seed_from_u64(6);
    let (mut moves, mut turns) = (0, 0);
    for _ in 0..50 {
        let mut ws = w.reset(&mut rng);
        for _ in 0..200 {
            let before = users(&ws).cars.clone();
            w.step(&mut ws, Motor::ALL[policy.random_range(0..4)], &mut rng);
            for (old, new) in before.iter().zip(&users(&ws).cars) {
                let (a, b) = (w.pose(old.pose), w.pose(new.pose));
                if a == b {
                    continue;
                }
                let respawned = ws.t >= old.since + CAR_PATIENCE as u64;
                assert!(
                    legal_move(w.map(), a, b) || respawned,
                    "a car jumped from {a:?} to {b:?}"
                );
                if !respawned {
                    assert_ne!(b.1, a.1.turned_right().turned_right(), "a U-turn");
                    moves += 1;
                    turns += (a.1 != b.1) as u32;
                }
            }
        }
    }
    assert!(
        moves > 10_000 && turns > 1_000,
        "{moves} moves, {turns} turns"
    );
}

#[test]
fn a_car_blocked_longer_than_its_patience_is_re_spawned_on_a_free_lane() {
    let w = World::new(map_a("cars = 1"), 0.0);
    let (mut ws, mut rng) = quiet(&w);
    // The agent waits at red in front of the car for good.
    w.place(&mut ws, pose(&w, (5, 4), Heading::N));
    w.set_light(&mut ws, LIGHT_N, SignValue::Red);
    w.add_car(&mut ws, pose(&w, (6, 4), Heading::N));
    for _ in 0..CAR_PATIENCE {
        w.step(&mut ws, Motor::N, &mut rng);
        assert_eq!(cars(&w, &ws), vec![((6, 4), Heading::N)]);
    }
    w.step(&mut ws, Motor::N, &mut rng);
    let (cell, h) = cars(&w, &ws)[0];
    assert_ne!(
        (cell, h),
        ((6, 4), Heading::N),
        "re-spawned after {CAR_PATIENCE} steps"
    );
    let slot = w.slot_of(pose(&w, cell, h)).unwrap();
    assert_ne!(Some(slot), w.slot_of(ws.pose), "never on the agent's lane");
    assert!(!w.map().is_intersection(cell), "on a lane, not a junction");
}

#[test]
fn a_pedestrian_crosses_and_leaves() {
    let w = World::new(map_a("pedestrian_p = 0"), 0.0);
    assert!(
        !w.has_road_users(),
        "pedestrian_p = 0 puts nobody on the map"
    );
    let w = World::new(map_a("cars = 1"), 0.0);
    let (mut ws, mut rng) = quiet(&w);
    // Seen from one cell before the cross heading N: FF is the north arm.
    w.place(&mut ws, pose(&w, (5, 4), Heading::N));
    assert!(w.add_pedestrian(&mut ws, (3, 4)));
    assert!(!w.add_pedestrian(&mut ws, (3, 4)), "one at a time");
    assert!(!w.add_pedestrian(&mut ws, (2, 4)), "not a crossing");
    let mut seen = 0;
    for _ in 0..10 {
        seen += (w.content(&ws, Location::FF) == Content::Pedestrian) as u64;
        w.step(&mut ws, Motor::N, &mut rng);
    }
    assert_eq!(
        seen, PEDESTRIAN_STAY,
        "in exactly {PEDESTRIAN_STAY} percepts"
    );
    assert_eq!(w.pedestrian_cells(&ws).count(), 0);
    assert_eq!(w.content(&ws, Location::FF), Content::Nothing);
}

#[test]
fn pedestrians_step_onto_free_crossings_at_the_set_rate() {
    // Four crossings, p = 0.2, 20,000 steps: about 16,000 chances, each free
    // crossing-step an arrival with probability 0.2 (standard error 0.003).
    let w = World::new(map_a("pedestrian_p = 0.2"), 0.0);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(12);
    let mut ws = w.reset(&mut rng);
    w.place(&mut ws, pose(&w, (7, 3), Heading::W));
    let (mut chances, mut arrivals) = (0u32, 0u32);
    for _ in 0..20_000 {
        let free: Vec<bool> = users(&ws).pedestrians.iter().map(|&l| l == 0).collect();
        w.step(&mut ws, Motor::N, &mut rng);
        for (was_free, now) in free.iter().zip(&users(&ws).pedestrians) {
            if *was_free {
                chances += 1;
                arrivals += (*now != 0) as u32;
            }
        }
    }
    let rate = arrivals as f64 / chances as f64;
    assert!(
        (rate - 0.2).abs() < 0.015,
        "arrival rate {rate} over {chances}"
    );
}

#[test]
fn collision_into_a_car_in_the_agents_lane_and_none_with_an_oncoming_one() {
    let w = World::new(map_a("cars = 1"), 0.0);
    let (base, mut rng) = quiet(&w);
    // A car waiting at red ahead, in the agent's lane.
    let mut ws = base.clone();
    w.place(&mut ws, pose(&w, (6, 4), Heading::N));
    w.add_car(&mut ws, pose(&w, (5, 4), Heading::N));
    w.set_light(&mut ws, LIGHT_N, SignValue::Red);
    let out = w.step(&mut ws, Motor::F, &mut rng);
    assert!(out.collision && !out.off_road && !out.red_light && !out.signal_entry);
    assert_eq!(w.pose(ws.pose), ((6, 4), Heading::N), "the agent stays");
    // Waiting is no collision.
    assert!(!w.step(&mut ws, Motor::N, &mut rng).collision);
    // The same move with nobody ahead.
    let mut ws = base.clone();
    w.place(&mut ws, pose(&w, (6, 4), Heading::N));
    let out = w.step(&mut ws, Motor::F, &mut rng);
    assert!(!out.collision);
    assert_eq!(w.pose(ws.pose), ((5, 4), Heading::N));
    // An oncoming car on that cell: they pass.
    let mut ws = base.clone();
    w.place(&mut ws, pose(&w, (6, 4), Heading::N));
    w.add_car(&mut ws, pose(&w, (5, 4), Heading::S));
    let out = w.step(&mut ws, Motor::F, &mut rng);
    assert!(!out.collision);
    assert_eq!(w.pose(ws.pose), ((5, 4), Heading::N));
    assert_eq!(cars(&w, &ws), vec![((6, 4), Heading::S)]);
}

#[test]
fn collision_into_a_car_in_the_junction_a_turn_passes() {
    let w = World::new(map_a("cars = 1"), 0.0);
    let (mut ws, mut rng) = quiet(&w);
    w.place(&mut ws, pose(&w, (5, 4), Heading::N));
    w.set_light(&mut ws, LIGHT_N, SignValue::Green);
    // A westbound car in the cross, on its way out (no light governs leaving).
    w.add_car(&mut ws, pose(&w, X, Heading::W));
    let out = w.step(&mut ws, Motor::TR, &mut rng);
    assert!(out.collision, "TR passes the cross, which holds a car");
    assert_eq!(w.pose(ws.pose), ((5, 4), Heading::N));
}

#[test]
fn collision_into_a_pedestrian_on_a_turns_landing() {
    let w = World::new(map_a("cars = 1"), 0.0);
    let (base, mut rng) = quiet(&w);
    let mut ws = base.clone();
    w.place(&mut ws, pose(&w, (5, 4), Heading::N));
    w.set_light(&mut ws, LIGHT_N, SignValue::Green);
    assert!(w.add_pedestrian(&mut ws, (4, 5)));
    assert_eq!(w.content(&ws, Location::R), Content::Pedestrian);
    let out = w.step(&mut ws, Motor::TR, &mut rng);
    assert!(out.collision && !out.signal_entry);
    assert_eq!(w.pose(ws.pose), ((5, 4), Heading::N));
    // TL lands on the other arm, where nobody is.
    let out = w.step(&mut ws, Motor::TL, &mut rng);
    assert!(!out.collision && out.signal_entry);
    assert_eq!(w.pose(ws.pose), ((4, 3), Heading::W));
}

#[test]
fn collision_when_a_red_running_car_enters_the_agents_junction() {
    for (p, expect) in [(1.0, true), (0.0, false)] {
        let w = World::new(map_a(&format!("cars = 1\ncar_red_run_p = {p}")), 0.0);
        let (mut ws, mut rng) = quiet(&w);
        // The agent in the cross heading N (its green); a car approaching from
        // the west, heading E, against red.
        w.place(&mut ws, pose(&w, X, Heading::N));
        w.set_light(&mut ws, LIGHT_N, SignValue::Green);
        assert_eq!(w.light_value_at(&ws, LIGHT_E), Some(SignValue::Red));
        w.add_car(&mut ws, pose(&w, (4, 3), Heading::E));
        let out = w.step(&mut ws, Motor::N, &mut rng);
        assert_eq!(out.collision, expect, "car_red_run_p = {p}");
        assert_eq!(cars(&w, &ws), vec![((4, 3), Heading::E)], "it stops short");
        // Once: the car has braked and waits for green.
        assert!(!w.step(&mut ws, Motor::N, &mut rng).collision);
    }
}

#[test]
fn content_shows_lights_cars_and_pedestrians_where_they_are() {
    let w = World::new(map_a("cars = 1"), 0.0);
    let (mut ws, _) = quiet(&w);
    w.place(&mut ws, pose(&w, (5, 4), Heading::N));
    w.set_light(&mut ws, LIGHT_N, SignValue::Red);
    assert_eq!(w.content(&ws, Location::FR), Content::Sign(SignValue::Red));
    assert_eq!(
        w.content(&ws, Location::FL),
        Content::Nothing,
        "a light facing away"
    );
    w.add_car(&mut ws, pose(&w, X, Heading::E));
    w.add_pedestrian(&mut ws, (4, 3));
    assert_eq!(w.content(&ws, Location::F), Content::Car);
    assert_eq!(w.content(&ws, Location::L), Content::Pedestrian);
    assert_eq!(w.content(&ws, Location::R), Content::Nothing);
    assert_eq!(w.road_user_at(&ws, X), Content::Car);
    assert_eq!(w.road_user_at(&ws, (-3, 99)), Content::Nothing);
    // The paper maps have no road users: content is the sign alone.
    for name in ["a", "b", "c", "d"] {
        assert!(!World::new(builtin(name).unwrap().unwrap(), 0.1).has_road_users());
    }
    assert!(World::new(builtin("e").unwrap().unwrap(), 0.1).has_road_users());
}

#[test]
fn cars_start_on_distinct_free_lanes_never_the_agents() {
    let w = World::new(builtin("e").unwrap().unwrap(), 0.1);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    for _ in 0..500 {
        let ws = w.reset(&mut rng);
        assert_eq!(users(&ws).cars.len(), 8);
        let slots: BTreeSet<u32> = users(&ws)
            .cars
            .iter()
            .map(|c| w.slot_of(c.pose).unwrap())
            .collect();
        assert_eq!(slots.len(), 8, "distinct lanes");
        assert!(
            !slots.contains(&w.slot_of(ws.pose).unwrap()),
            "not the agent's"
        );
        for c in &users(&ws).cars {
            assert!(!w.map().is_intersection(w.pose(c.pose).0));
        }
        assert!(users(&ws).pedestrians.iter().all(|&l| l == 0));
    }
}

/// Every slot holds what the cars and pedestrians say, nobody shares a slot,
/// and the agent's slot is nobody else's.
fn assert_consistent(w: &World, ws: &WorldState) {
    let mut expect = vec![0u8; users(ws).slots.len()];
    for c in &users(ws).cars {
        let s = w.slot_of(c.pose).unwrap() as usize;
        assert_eq!(expect[s], 0, "two road users in slot {s}");
        expect[s] = glance_world::roads::CAR;
    }
    for cell in w.pedestrian_cells(ws) {
        let s = w
            .slot_of(w.pose_id(cell, heading_along(w, cell)).unwrap())
            .unwrap() as usize;
        let first = s & !1;
        for lane in [first, first + 1] {
            assert_eq!(expect[lane], 0, "a pedestrian shares slot {lane}");
            expect[lane] = glance_world::roads::PEDESTRIAN;
        }
    }
    assert_eq!(expect, users(ws).slots);
    let agent = w.slot_of(ws.pose).unwrap() as usize;
    assert_eq!(users(ws).slots[agent], 0, "a road user in the agent's slot");
}

/// A heading with road ahead on `cell` (a crossing is on a straight arm).
fn heading_along(w: &World, cell: (i32, i32)) -> Heading {
    Heading::ALL
        .into_iter()
        .find(|&h| w.pose_id(cell, h).is_some())
        .unwrap()
}

/// Run `episodes` × `steps` under a random motor policy; check consistency
/// every step; return (car moves, the longest stretch of steps without one).
fn drive(w: &World, seed: u64, episodes: usize, steps: usize) -> (u64, usize) {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut policy = Xoshiro256PlusPlus::seed_from_u64(!seed);
    let (mut moves, mut longest) = (0u64, 0usize);
    for _ in 0..episodes {
        let mut ws = w.reset(&mut rng);
        let mut since = 0;
        for _ in 0..steps {
            let before = users(&ws).cars.clone();
            w.step(&mut ws, Motor::ALL[policy.random_range(0..4)], &mut rng);
            assert_consistent(w, &ws);
            let moved = before
                .iter()
                .zip(&users(&ws).cars)
                .filter(|(a, b)| legal_move(w.map(), w.pose(a.pose), w.pose(b.pose)))
                .count();
            moves += moved as u64;
            since = if moved > 0 { 0 } else { since + 1 };
            longest = longest.max(since);
        }
    }
    (moves, longest)
}

#[test]
fn long_random_runs_never_lock_up_nor_share_a_slot() {
    // Map e as shipped, and packed with 60 cars on its 152 lanes.
    let e = builtin("e").unwrap().unwrap();
    let src = include_str!("../../../maps/e.toml").replace("cars = 8", "cars = 60");
    let packed = Map::parse("packed.toml", &src).unwrap();
    for (map, light_flip_p) in [(e.clone(), 0.1), (packed, 0.1), (e, 0.0)] {
        let w = World::new(map, light_flip_p);
        for seed in 0..6 {
            let (moves, longest) = drive(&w, seed, 10, 500);
            assert!(moves > 5_000, "seed {seed}: only {moves} car moves");
            // Lock-up would be a stretch with no move at all; a re-spawn ends
            // any wait after CAR_PATIENCE steps.
            assert!(
                longest <= CAR_PATIENCE as usize,
                "seed {seed}: {longest} steps without a car move"
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn any_seed_and_density_keeps_slots_consistent(seed in any::<u64>(), cars in 0u32..80, red in 0.0f64..=1.0, ped in 0.0f64..=1.0) {
        let src = include_str!("../../../maps/e.toml")
            .replace("cars = 8", &format!("cars = {cars}"))
            .replace("car_red_run_p = 0.3", &format!("car_red_run_p = {red}"))
            .replace("pedestrian_p = 0.03", &format!("pedestrian_p = {ped}"));
        let w = World::new(Map::parse("p.toml", &src).unwrap(), 0.2);
        drive(&w, seed, 2, 150);
    }
}

#[test]
fn a_state_without_road_users_reads_and_a_state_with_them_round_trips() {
    // A checkpoint written before road users existed.
    let old = r#"{"pose":12,"phase":[1],"next_flip":[40],"t":3}"#;
    let ws: WorldState = serde_json::from_str(old).unwrap();
    assert!(ws.road_users.is_none());
    // Stepped on a world with road users, such a state is sized and drives on.
    let w = World::new(map_a("cars = 1\npedestrian_p = 0.5"), 0.1);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let mut ws = WorldState {
        pose: pose(&w, (7, 3), Heading::W),
        ..ws
    };
    for _ in 0..50 {
        w.step(&mut ws, Motor::N, &mut rng);
        assert_consistent(&w, &ws);
    }
    let e = World::new(builtin("e").unwrap().unwrap(), 0.1);
    let ws = e.reset(&mut rng);
    let back: WorldState = serde_json::from_str(&serde_json::to_string(&ws).unwrap()).unwrap();
    assert_eq!(back, ws);
}

#[test]
fn stepping_with_road_users_is_deterministic_given_the_seed() {
    let w = World::new(builtin("e").unwrap().unwrap(), 0.1);
    let run = || {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(42);
        let mut ws = w.reset(&mut rng);
        let mut trace = Vec::new();
        for i in 0..500 {
            let out = w.step(&mut ws, Motor::ALL[i % 4], &mut rng);
            trace.push((ws.clone(), out));
        }
        trace
    };
    assert_eq!(run(), run());
}

/// Collisions per 100 episodes of 100 steps on map `e` of a driver that never
/// waits: at every step a move drawn uniformly among the legal ones.
/// `lawful`: it waits at a red light (read from the world), otherwise the same.
fn collisions_on_e(lawful: bool) -> u32 {
    let w = World::new(builtin("e").unwrap().unwrap(), 0.1);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2026);
    let mut policy = Xoshiro256PlusPlus::seed_from_u64(15);
    let mut collisions = 0;
    for _ in 0..100 {
        let mut ws = w.reset(&mut rng);
        for _ in 0..100 {
            let (p, h) = w.pose(ws.pose);
            let legal: Vec<Motor> = [Motor::F, Motor::TR, Motor::TL]
                .into_iter()
                .filter(|m| w.map().landing(p, h, *m).is_some())
                .collect();
            let mut m = legal[policy.random_range(0..legal.len())];
            let red = w
                .map()
                .landing(p, h, m)
                .unwrap()
                .entered
                .iter()
                .any(|&(c, hd)| {
                    let (f, r) = (hd.forward(), hd.right());
                    w.map().is_intersection(c)
                        && w.light_value_at(&ws, (c.0 + f.0 + r.0, c.1 + f.1 + r.1))
                            == Some(SignValue::Red)
                });
            if lawful && red {
                m = Motor::N;
            }
            collisions += w.step(&mut ws, m, &mut rng).collision as u32;
        }
    }
    collisions
}

#[test]
fn on_map_e_a_driver_that_never_looks_collides_often() {
    // Issue #15 asks for at least 20 collisions per 100 evaluation episodes of
    // an agent that never attends; a driver that never waits, and one that
    // obeys every light but never looks at traffic, both stay far above.
    let never_waits = collisions_on_e(false);
    let lawful = collisions_on_e(true);
    println!(
        "collisions per 100 episodes on map e: never waits {never_waits}, obeys lights {lawful}"
    );
    assert!(never_waits >= 20 && lawful >= 20, "{never_waits}, {lawful}");
}
