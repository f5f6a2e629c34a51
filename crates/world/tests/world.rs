//! The world's geometry and dynamics on hand-checked poses of map `a` (SPEC §2–3).

use glance_world::{Heading, Location, Motor, SignValue, World, WorldState, builtin};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// Map `a`: a figure eight through one signalised cross at row 4, column 4
/// (0-based), lights on its four corners.
fn world_a() -> World {
    World::new(builtin("a").unwrap().unwrap(), 0.0)
}

fn at(world: &World, pos: (i32, i32), h: Heading) -> WorldState {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0);
    let mut ws = world.reset(&mut rng);
    world.freeze_lights(&mut ws);
    world.place(&mut ws, world.pose_id(pos, h).expect("a pose"));
    ws
}

fn occupancy_digits(world: &World, ws: &WorldState) -> String {
    format!("{:06b}", world.occupancy(ws.pose))
}

#[test]
fn field_of_view_before_in_and_after_a_cross() {
    let w = world_a();
    // Heading N up the cross's south arm.
    assert_eq!(occupancy_digits(&w, &at(&w, (6, 4), Heading::N)), "000101"); // two cells before
    assert_eq!(occupancy_digits(&w, &at(&w, (5, 4), Heading::N)), "101000"); // one cell before
    assert_eq!(occupancy_digits(&w, &at(&w, (4, 4), Heading::N)), "101101"); // in the cross
    // The same from the west arm, heading E.
    assert_eq!(occupancy_digits(&w, &at(&w, (4, 2), Heading::E)), "000101");
    assert_eq!(occupancy_digits(&w, &at(&w, (4, 3), Heading::E)), "101000");
}

#[test]
fn each_corner_light_governs_one_approach_and_faces_it() {
    let w = world_a();
    let map = w.map();
    // X + f + r for each heading, X = (4, 4).
    for (light, heading) in [
        ((3, 5), Heading::N),
        ((5, 5), Heading::E),
        ((5, 3), Heading::S),
        ((3, 3), Heading::W),
    ] {
        assert_eq!(
            map.governed_by(light),
            vec![((4, 4), heading)],
            "light {light:?}"
        );
    }
    // From one cell before, heading N, the light at FR is readable...
    let mut ws = at(&w, (5, 4), Heading::N);
    assert!(w.set_light(&mut ws, (3, 5), SignValue::Red));
    assert_eq!(w.sign(&ws, Location::FR), Some(SignValue::Red));
    assert!(w.set_light(&mut ws, (3, 5), SignValue::Green));
    assert_eq!(w.sign(&ws, Location::FR), Some(SignValue::Green));
    // ...the one at FL governs the westbound approach and shows its back.
    assert_eq!(w.sign(&ws, Location::FL), None);
    // Approaching from the west (heading E), the light at FR is the SE corner.
    let ws = at(&w, (4, 3), Heading::E);
    assert!(w.sign(&ws, Location::FR).is_some());
    assert_eq!(w.sign(&ws, Location::FL), None);
    // One phase per intersection: N–S green means E–W red.
    let mut ws = at(&w, (5, 4), Heading::N);
    w.set_light(&mut ws, (3, 5), SignValue::Green);
    w.place(&mut ws, w.pose_id((4, 3), Heading::E).unwrap());
    assert_eq!(w.sign(&ws, Location::FR), Some(SignValue::Red));
}

#[test]
fn red_light_violation_is_counted_exactly_when_entering_against_red() {
    let w = world_a();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    for motor in [Motor::F, Motor::TR, Motor::TL] {
        for (value, expect) in [(SignValue::Red, true), (SignValue::Green, false)] {
            let mut ws = at(&w, (5, 4), Heading::N);
            w.set_light(&mut ws, (3, 5), value);
            let out = w.step(&mut ws, motor, &mut rng);
            assert!(!out.off_road, "{motor} from one cell before is legal");
            assert!(out.signal_entry);
            assert_eq!(out.red_light, expect, "{motor} against {value:?}");
        }
    }
    // Waiting at red runs nothing; a move two cells before enters nothing.
    let mut ws = at(&w, (5, 4), Heading::N);
    w.set_light(&mut ws, (3, 5), SignValue::Red);
    let out = w.step(&mut ws, Motor::N, &mut rng);
    assert!(!out.red_light && !out.signal_entry);
    let mut ws = at(&w, (6, 4), Heading::N);
    w.set_light(&mut ws, (3, 5), SignValue::Red);
    let out = w.step(&mut ws, Motor::F, &mut rng);
    assert!(!out.red_light && !out.signal_entry);
    // Leaving the cross enters no governed approach, whatever the lights.
    let mut ws = at(&w, (4, 4), Heading::N);
    w.set_light(&mut ws, (3, 5), SignValue::Red);
    assert!(!w.step(&mut ws, Motor::F, &mut rng).red_light);
}

#[test]
fn motor_actions_turns_off_road_and_map_edges() {
    let w = world_a();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
    let pose = |ws: &WorldState| w.pose(ws.pose);
    // F moves one cell.
    let mut ws = at(&w, (6, 4), Heading::N);
    assert!(!w.step(&mut ws, Motor::F, &mut rng).off_road);
    assert_eq!(pose(&ws), ((5, 4), Heading::N));
    // TR passes the cell ahead and lands to its right, heading turned right.
    let mut ws = at(&w, (5, 4), Heading::N);
    w.step(&mut ws, Motor::TR, &mut rng);
    assert_eq!(pose(&ws), ((4, 5), Heading::E));
    let mut ws = at(&w, (5, 4), Heading::N);
    w.step(&mut ws, Motor::TL, &mut rng);
    assert_eq!(pose(&ws), ((4, 3), Heading::W));
    // A corner is taken as a turn from the cell before it: at (2, 4) heading N the
    // corner (1, 4) is ahead; F would face the map's top edge, TL a building.
    let mut ws = at(&w, (2, 4), Heading::N);
    let out = w.step(&mut ws, Motor::F, &mut rng);
    assert!(out.off_road);
    assert_eq!(pose(&ws), ((2, 4), Heading::N), "off-road stays put");
    assert!(w.step(&mut ws, Motor::TL, &mut rng).off_road);
    assert_eq!(pose(&ws), ((2, 4), Heading::N));
    assert!(!w.step(&mut ws, Motor::TR, &mut rng).off_road);
    assert_eq!(pose(&ws), ((1, 5), Heading::E));
    // Null always stays.
    let before = ws.pose;
    assert!(!w.step(&mut ws, Motor::N, &mut rng).off_road);
    assert_eq!(ws.pose, before);
}

#[test]
fn cells_outside_the_grid_are_occupied() {
    // A ring along the very edge of the grid: what lies beyond is occupied.
    let src = "name = \"edge\"\ndescription = \"a ring on the edge\"\ngrid = \"\"\"\n....\n.##.\n.##.\n....\n\"\"\"\n";
    let w = World::new(glance_world::Map::parse("edge.toml", src).unwrap(), 0.0);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let mut ws = at(&w, (0, 1), Heading::E);
    assert_eq!(occupancy_digits(&w, &ws), "100101");
    // Heading E along the top edge, the road turns S at the corner: F faces the edge.
    w.place(&mut ws, w.pose_id((0, 2), Heading::E).unwrap());
    assert!(w.step(&mut ws, Motor::F, &mut rng).off_road);
    assert_eq!(w.pose(ws.pose), ((0, 2), Heading::E));
    assert!(!w.step(&mut ws, Motor::TR, &mut rng).off_road);
    assert_eq!(w.pose(ws.pose), ((1, 3), Heading::S));
}

#[test]
fn lights_flip_at_the_configured_rate() {
    let map = builtin("c").unwrap().unwrap();
    for p in [0.0, 0.1, 0.5, 1.0] {
        let w = World::new(map.clone(), p);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
        let mut ws = w.reset(&mut rng);
        let steps = 20_000;
        let mut flips = 0;
        for _ in 0..steps {
            let before = ws.phase.clone();
            w.step(&mut ws, Motor::N, &mut rng);
            flips += before.iter().zip(&ws.phase).filter(|(a, b)| a != b).count();
        }
        let rate = flips as f64 / (steps * ws.phase.len()) as f64;
        assert!((rate - p).abs() < 0.01, "p = {p}: observed {rate}");
    }
}

#[test]
fn every_start_pose_has_road_ahead_and_starts_cover_all_road() {
    for name in ["a", "b", "c", "d"] {
        let w = World::new(builtin(name).unwrap().unwrap(), 0.1);
        let roads = w.map().roads().len();
        let cells: std::collections::BTreeSet<_> =
            w.start_poses().iter().map(|p| w.pose(*p).0).collect();
        assert_eq!(cells.len(), roads, "map {name}");
        for &p in w.start_poses() {
            let (pos, h) = w.pose(p);
            let (dr, dc) = h.forward();
            assert!(w.map().is_road((pos.0 + dr, pos.1 + dc)));
        }
    }
}

/// A square lattice of crosses three cells apart on an `n` × `n` grid, a light
/// on every approach: the map file's text.
fn lattice(n: usize) -> String {
    let mut grid = vec![vec!['#'; n]; n];
    let lines: Vec<usize> = (1..n - 1).step_by(3).collect();
    let (first, last) = (lines[0], lines[lines.len() - 1]);
    for &a in &lines {
        grid[a][first..=last].fill('.');
        for row in &mut grid[first..=last] {
            row[a] = '.';
        }
    }
    let file = |grid: &Vec<Vec<char>>| {
        let text: String = grid
            .iter()
            .map(|r| r.iter().collect::<String>() + "\n")
            .collect();
        format!(
            "name = \"lattice\"\ndescription = \"lights everywhere\"\ngrid = \"\"\"\n{text}\"\"\"\n"
        )
    };
    let plain = glance_world::Map::parse("lattice.toml", &file(&grid)).unwrap();
    for x in plain
        .roads()
        .into_iter()
        .filter(|p| plain.is_intersection(*p))
    {
        for h in Heading::ALL {
            let (f, r) = (h.forward(), h.right());
            if plain.is_road((x.0 - f.0, x.1 - f.1)) {
                grid[(x.0 + f.0 + r.0) as usize][(x.1 + f.1 + r.1) as usize] = 'T';
            }
        }
    }
    file(&grid)
}

/// Issue #13: light indices were `u16` while a 512 × 512 map can hold over
/// 100,000 lights, so index 65,535 read as "no light" and later ones as other
/// lights. The tables keep 16-bit indices (wider ones cost 7% of the training
/// loop's speed on map `c`), so a map may hold at most `MAX_LIGHTS` lights:
/// one with more is refused where its first light too many stands, and one
/// just under the limit reads its last lights as themselves.
#[test]
fn issue_13_light_indices_never_overflow() {
    let src = lattice(510);
    let errors = glance_world::Map::parse("lattice.toml", &src)
        .unwrap_err()
        .0;
    assert_eq!(errors.len(), 1, "{}", errors[0]);
    let e = errors[0].to_string();
    assert!(
        e.contains("traffic lights, more than the 65535 allowed; this is light 65536; make some `T` cells `#`"),
        "{e}"
    );
    let map = glance_world::Map::parse("lattice.toml", &lattice(384)).unwrap();
    let w = World::new(map, 0.0);
    let lights = w.light_cells().to_vec();
    assert!(
        (60_000..=glance_world::MAX_LIGHTS).contains(&lights.len()),
        "{} lights",
        lights.len()
    );
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
    let mut ws = w.reset(&mut rng);
    for &cell in lights.iter().rev().take(500).chain(&lights[..3]) {
        let (x, h) = w.map().governed_by(cell)[0];
        let f = h.forward();
        w.place(&mut ws, w.pose_id((x.0 - f.0, x.1 - f.1), h).unwrap());
        for value in [SignValue::Red, SignValue::Green] {
            assert!(w.set_light(&mut ws, cell, value));
            assert_eq!(w.sign(&ws, Location::FR), Some(value), "light at {cell:?}");
        }
    }
}
