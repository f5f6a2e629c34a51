//! Maps without road users behave to the bit as before road users existed: a
//! digest of long random trajectories on the paper maps, pinned on the code as it
//! was before issue #15 (commit ce2530b), must not change.

use glance_world::{Location, Motor, World, builtin};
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

/// Every pose, light phase, flip time, outcome and readable sign of 20 episodes of
/// 200 steps under a random motor policy drawn from its own generator, per map
/// and light flip probability.
fn digest(name: &str, p: f64, seed: u64) -> u64 {
    let world = World::new(builtin(name).unwrap().unwrap(), p);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut policy = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0xABCD);
    let mut h = Fnv(0xcbf2_9ce4_8422_2325);
    for _ in 0..20 {
        let mut ws = world.reset(&mut rng);
        for _ in 0..200 {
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
            ]);
            h.eat(&[world.occupancy(ws.pose)]);
            for loc in Location::ALL {
                h.eat(&[world.sign(&ws, loc).map_or(9, |v| v as u8)]);
            }
        }
    }
    // The generator's position after the run: the same numbers were drawn.
    h.eat(&rng.random::<u64>().to_le_bytes());
    h.0
}

#[test]
fn maps_without_road_users_give_the_trajectories_recorded_before_road_users() {
    let mut got = Vec::new();
    for name in ["a", "b", "c", "d"] {
        for (p, seed) in [(0.1, 1), (0.5, 2), (0.0, 3), (1.0, 4)] {
            got.push(format!("{name} {p} {seed} {:016x}", digest(name, p, seed)));
        }
    }
    let got = got.join("\n");
    println!("{got}");
    assert_eq!(got, RECORDED.trim());
}

/// Recorded on commit ce2530b, before any road-user code existed.
const RECORDED: &str = "
a 0.1 1 37ff1c858b3bedf8
a 0.5 2 f97e36177acc07b2
a 0 3 24edc46d336adf4a
a 1 4 f1b1965618a6345d
b 0.1 1 e3b25dd9db37c3c1
b 0.5 2 168670fec90c9ade
b 0 3 e9bc9ad9c21e4150
b 1 4 091d29336a2a1fa5
c 0.1 1 34533b4547c84007
c 0.5 2 87bfd1fc14364b4c
c 0 3 d399dc3cd5c6af50
c 1 4 18934379b42ab66f
d 0.1 1 1f2cf2942ae7031b
d 0.5 2 4fbf9c2eb015703e
d 0 3 2811916046519907
d 1 4 ca991563270d4825
";
