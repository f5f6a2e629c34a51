//! Road users behave to the bit as they did when this test was written (commit
//! b642d21, before the speed work of issue #15's benchmark item): a digest of
//! long random trajectories on map `e`, with its own road users and with
//! other car counts, red-running rates and pedestrian rates, must not change.
//! A change that makes the road users faster must keep every draw and every
//! outcome; a change of behaviour re-records the digests in its own commit.

use glance_world::{Location, Motor, Traffic, World, WorldState, builtin};
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// FNV-1a, 64 bits: enough to notice any change in a fixed byte stream.
struct Fnv(u64);

impl Fnv {
    fn eat(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= *b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

/// Everything the road users show: every car's pose, the start of its wait,
/// its planned move and its red-light decision (not its wake-up step, which is
/// bookkeeping that only saves work), every pedestrian's leaving step, the
/// order they leave in, the next arrival step and who holds each slot.
fn eat_road_users(h: &mut Fnv, ws: &WorldState) {
    let Some(u) = ws.road_users.as_deref() else {
        h.eat(&[0xff]);
        return;
    };
    for car in &u.cars {
        h.eat(&car.pose.to_le_bytes());
        h.eat(&car.since.to_le_bytes());
        h.eat(&[car.plan, car.red]);
    }
    for p in &u.pedestrians {
        h.eat(&p.to_le_bytes());
    }
    for i in &u.leaving {
        h.eat(&i.to_le_bytes());
    }
    h.eat(&u.next_pedestrian.to_le_bytes());
    h.eat(&u.slots);
}

/// 20 episodes of 300 steps under a random motor policy drawn from its own
/// generator: per step the agent's pose, the phases, flip times and step count,
/// the outcome, the occupancy, the content of every field-of-view cell and the
/// road users.
fn digest(traffic: Traffic, p: f64, seed: u64) -> u64 {
    let map = builtin("e").unwrap().unwrap();
    let world = World::with_traffic(map, p, traffic).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut policy = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0xABCD);
    let mut h = Fnv(0xcbf2_9ce4_8422_2325);
    for _ in 0..20 {
        let mut ws = world.reset(&mut rng);
        eat_road_users(&mut h, &ws);
        for _ in 0..300 {
            let motor = Motor::from_index(policy.random_range(0..4)).unwrap();
            let out = world.step(&mut ws, motor, &mut rng);
            h.eat(&ws.pose.to_le_bytes());
            h.eat(&ws.phase);
            for n in &ws.next_flip {
                h.eat(&n.to_le_bytes());
            }
            h.eat(&ws.t.to_le_bytes());
            h.eat(&[
                out.off_road as u8,
                out.red_light as u8,
                out.signal_entry as u8,
                out.collision as u8,
            ]);
            h.eat(&[world.occupancy(ws.pose)]);
            for loc in Location::ALL {
                h.eat(format!("{:?}", world.content(&ws, loc)).as_bytes());
            }
            eat_road_users(&mut h, &ws);
        }
    }
    // The generator's position after the run: the same numbers were drawn.
    h.eat(&rng.random::<u64>().to_le_bytes());
    h.0
}

#[test]
fn road_users_give_the_trajectories_recorded_before_the_speed_work() {
    let own = Traffic::of(&builtin("e").unwrap().unwrap());
    let cases = [
        ("own", own, 0.1, 1),
        ("own", own, 0.5, 2),
        ("crowded", Traffic { cars: 40, ..own }, 0.1, 3),
        (
            "reckless",
            Traffic {
                cars: 16,
                car_red_run_p: 1.0,
                pedestrian_p: 0.2,
            },
            0.1,
            4,
        ),
        (
            "lawful",
            Traffic {
                cars: 8,
                car_red_run_p: 0.0,
                pedestrian_p: 1.0,
            },
            0.0,
            5,
        ),
        (
            "no-pedestrians",
            Traffic {
                pedestrian_p: 0.0,
                ..own
            },
            1.0,
            6,
        ),
    ];
    let got: Vec<String> = cases
        .iter()
        .map(|(name, traffic, p, seed)| {
            format!("{name} {p} {seed} {:016x}", digest(*traffic, *p, *seed))
        })
        .collect();
    let got = got.join("\n");
    println!("{got}");
    assert_eq!(got, RECORDED.trim());
}

/// Recorded on commit b642d21, before the speed work.
const RECORDED: &str = "
own 0.1 1 24d0a97b45749429
own 0.5 2 a6ba6d01072020bd
crowded 0.1 3 a0621196f90025f5
reckless 0.1 4 6d5b98cb6b213526
lawful 0 5 7a8b658d52080a24
no-pedestrians 1 6 0cfdec3a3cb26ae9
";

/// [`World::content_value`] is [`World::content`] packed (0 nothing, 1 a red
/// light or a car, 2 a green light or a pedestrian) at every field-of-view cell
/// of every step of crowded random runs, on map `e` and on a paper map.
#[test]
fn content_value_is_the_packed_content() {
    use glance_world::{Content, SignValue};
    let packed = |c: Content| match c {
        Content::Nothing => 0,
        Content::Sign(SignValue::Red) | Content::Car => 1,
        Content::Sign(SignValue::Green) | Content::Pedestrian => 2,
    };
    let e = builtin("e").unwrap().unwrap();
    let crowded = Traffic {
        cars: 40,
        car_red_run_p: 0.5,
        pedestrian_p: 0.3,
    };
    let worlds = [
        World::with_traffic(e, 0.2, crowded).unwrap(),
        World::new(builtin("c").unwrap().unwrap(), 0.2),
    ];
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    let mut seen = [0usize; 3];
    for world in &worlds {
        for _ in 0..10 {
            let mut ws = world.reset(&mut rng);
            for _ in 0..200 {
                let motor = Motor::from_index(rng.random_range(0..4)).unwrap();
                world.step(&mut ws, motor, &mut rng);
                for loc in Location::ALL {
                    let v = world.content_value(&ws, loc);
                    assert_eq!(v, packed(world.content(&ws, loc)), "{loc:?}");
                    seen[v as usize] += 1;
                }
            }
        }
    }
    // Every value occurred, so the comparison covered each kind.
    assert!(seen.iter().all(|&n| n > 0), "{seen:?}");
}
