//! Entry points for the fuzz targets in `fuzz/` and for the test that replays
//! their saved corpora: every reader of outside data, fed arbitrary bytes.
//! Each must return (an error is fine) and never panic.

use glance_core::checkpoint::{self, Checkpoint};
use glance_core::config::Config;
use glance_core::critic::parse_rules;
use glance_core::qtable_file::parse_qtable;
use glance_core::setup::{Setup, stream};
use glance_core::trainer::Trainer;
use glance_world::{Map, Motor, World};

/// A fuzz entry point: any bytes in, no panic.
pub type Target = fn(&[u8]);

/// The readers that take outside data, by the name of their fuzz target.
pub const TARGETS: [(&str, Target); 8] = [
    ("map", map),
    ("rules", rules),
    ("config", config),
    ("checkpoint", checkpoint),
    ("qtable", qtable),
    ("image", image),
    ("folder", folder),
    ("sweep", sweep),
];

/// A map file; a valid one is compiled and driven for a few steps.
pub fn map(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(map) = Map::parse("fuzz.toml", text) {
        let world = World::new(map, 0.5);
        let mut rng = stream(data.len() as u64, 0);
        let mut ws = world.reset(&mut rng);
        for (i, b) in data.iter().take(64).enumerate() {
            let motor = Motor::ALL[(*b as usize + i) % 4];
            world.step(&mut ws, motor, &mut rng);
            let _ = world.occupancy(ws.pose);
        }
    }
}

/// A rules file.
pub fn rules(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = parse_rules("fuzz.toml", text);
    }
}

/// A configuration file, and the same text as a `--set` assignment.
pub fn config(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = Config::from_toml("fuzz.toml", text);
        let _ = Config::default().set(text);
    }
}

/// A checkpoint file as it is, and the same bytes as the payload of a file
/// with a correct header (so that fuzzing reaches past the checksum); a valid
/// one on a built-in map is resumed for an episode.
pub fn checkpoint(data: &[u8]) {
    let _ = Checkpoint::decode("fuzz", data);
    let mut wrapped = format!(
        "{} {} {:08x} {}\n",
        checkpoint::MAGIC,
        checkpoint::VERSION,
        crc32fast::hash(data),
        data.len()
    )
    .into_bytes();
    wrapped.extend_from_slice(data);
    let Ok(ckpt) = Checkpoint::decode("fuzz", &wrapped) else {
        return;
    };
    // Only built-in maps and rules: a fuzzed path must not make the harness read the disk.
    if glance_world::builtin(&ckpt.config.map).is_none() || !ckpt.config.rules.is_empty() {
        return;
    }
    // Only the symbolic presets: a visual one would train classifiers for every input.
    let small = ckpt.config.episode_steps <= 1000
        && ckpt.config.eval_episodes <= 10
        && !ckpt.config.perception.is_visual();
    if let (true, Ok(setup)) = (small, Setup::new(ckpt.config.clone()))
        && let Ok(mut trainer) = Trainer::resume(&setup, &ckpt)
        && !trainer.finished()
    {
        let _ = trainer.episode();
    }
}

/// A `qtable.json`.
pub fn qtable(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = parse_qtable("fuzz.json", text);
    }
}

/// An image file for `glance saliency`: decoded (PNG or JPEG, at most 64 k
/// pixels here so that fuzzing stays fast), then through the saliency model.
pub fn image(data: &[u8]) {
    if let Ok(img) = crate::inputs::decode_image("fuzz", data, 1 << 16) {
        let _ = glance_vision::saliency::analyse(&img, &glance_vision::saliency::Params::default());
    }
}

/// A run folder's records: `.glance/manifest.toml` and `.glance/lock`.
pub fn folder(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(m) = crate::folder::Manifest::parse("fuzz.toml", text) {
            let _ = toml::to_string(&m);
        }
        let _ = crate::folder::Holder::parse(text);
    }
}

/// A sweep file; a valid one is split into its runs and shards, and its
/// folder names made, as `glance sweep` does before it runs anything.
pub fn sweep(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data)
        && let Ok(s) = crate::sweep::Sweep::parse("fuzz.toml", text)
    {
        let arms = s.run_arms();
        let shard = crate::sweep::Shard {
            index: 1,
            count: 1 + data.len() % 7,
        };
        assert!(s.shard_arms(shard).len() <= arms.len());
        let names: std::collections::HashSet<String> =
            (0..s.points.len()).map(|i| s.label(i)).collect();
        assert_eq!(names.len(), s.points.len(), "two points share a folder");
    }
}
