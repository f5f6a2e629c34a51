//! A fixed amount of training for instruction counts per step under callgrind:
//!
//! ```text
//! cargo build --release -p glance-core --example instructions
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null target/release/examples/instructions PRESET EPISODES
//! ```
//!
//! PRESET is `symbolic-rules`, `symbolic-traffic`, `kset-K` (K = 0…6, traffic
//! critic) or `visual`; every run is map `c` (map `a` for `visual`), 100 steps
//! per episode, ε falling over the episodes given. `symbolic-rules-e` and
//! `symbolic-traffic-e` are the same symbolic runs on map `e` with 8 cars (the
//! road users of issue #15; the bench's `*_map_e`). Run it twice with different
//! EPISODES and divide the difference of the totals by the difference of the
//! steps: that cancels set-up (map compilation, classifier training) and leaves
//! the cost of a step.

use glance_core::config::{Config, CriticKind, PerceptionKind};
use glance_core::setup::Setup;
use glance_core::trainer::train;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let preset = args.get(1).map_or("symbolic-rules", String::as_str);
    let (preset, map_e) = match preset.strip_suffix("-e") {
        Some(base) => (base, true),
        None => (preset, false),
    };
    let episodes: usize = args.get(2).and_then(|e| e.parse().ok()).unwrap_or(100);
    let critic = if preset == "symbolic-rules" || preset == "visual" {
        CriticKind::Rules
    } else {
        CriticKind::Traffic
    };
    let k: Option<usize> = preset.strip_prefix("kset-").map(|k| k.parse().expect("k"));
    let config = Config {
        critic,
        episodes,
        eval_episodes: 0,
        map: if map_e {
            "e"
        } else if preset == "visual" {
            "a"
        } else {
            "c"
        }
        .into(),
        cars: map_e.then_some(8),
        attention_cells: k.unwrap_or(1),
        perception: if preset == "visual" {
            PerceptionKind::Visual
        } else {
            PerceptionKind::Symbolic
        },
        train_images: if preset == "visual" { 200 } else { 1500 },
        ..Config::default()
    };
    let setup = Setup::new(config).expect("valid configuration");
    let run = train(&setup, &|| {}).expect("finite");
    let total: f64 = run.episodes.iter().map(|m| m.total_reward).sum();
    let map = &setup.config.map;
    println!("{preset} on map {map}: {episodes} episodes, total reward {total}");
}
