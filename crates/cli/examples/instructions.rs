//! A fixed amount of training for instruction counts per step under callgrind:
//!
//! ```text
//! cargo build --release --example instructions
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null target/release/examples/instructions PRESET EPISODES
//! ```
//!
//! PRESET is `symbolic-rules`, `symbolic-traffic`, `kset-K` (K = 0…6, traffic
//! critic) or `visual`; every run is map `c` (map `a` for `visual`), 100 steps
//! per episode, ε falling over the episodes given. Run it twice with different
//! EPISODES and divide the difference of the totals by the difference of the
//! steps: that cancels set-up (map compilation, classifier training) and leaves
//! the cost of a step.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use glance::config::{Config, CriticKind};
use glance::run::{Setup, train};
use glance::sight::{self, Sight};
use glance::visual::{self, Classifiers, VisualParams};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let preset = args.get(1).map_or("symbolic-rules", String::as_str);
    let episodes: usize = args.get(2).and_then(|e| e.parse().ok()).unwrap_or(100);
    let critic = if preset == "symbolic-rules" || preset == "visual" {
        CriticKind::Rules
    } else {
        CriticKind::Traffic
    };
    let config = Config {
        critic,
        episodes,
        eval_episodes: 0,
        map: if preset == "visual" { "a" } else { "c" }.into(),
        ..Config::default()
    };
    let setup = Setup::new(config).expect("valid configuration");
    let total: f64 = if let Some(k) = preset.strip_prefix("kset-") {
        let sight = Sight::bounded(k.parse().expect("k")).expect("k ≤ 6");
        let run = sight::train(&setup, &sight, &AtomicBool::new(false), &|_| {})
            .expect("finite")
            .expect("not stopped");
        run.run.episodes.iter().map(|m| m.total_reward).sum()
    } else if preset == "visual" {
        let vp = VisualParams {
            train_images: 200,
            ..VisualParams::default()
        };
        let classifiers = Arc::new(Classifiers::train(&vp, 1).expect("classifiers"));
        let run = visual::train(&setup, &vp, &classifiers, &|| {}).expect("visual run");
        run.run.episodes.iter().map(|m| m.total_reward).sum()
    } else {
        let run = train(&setup, &|| {}).expect("finite");
        run.episodes.iter().map(|m| m.total_reward).sum()
    };
    println!("{preset}: {episodes} episodes, total reward {total}");
}
