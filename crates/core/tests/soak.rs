//! Soak: 100 million learning steps on map `c` with memory flat. Run on demand:
//!
//! ```sh
//! cargo test --release -p glance-core --test soak -- --ignored --nocapture
//! ```
//!
//! It drives the step loop (environment and learner) without keeping per-episode
//! metrics, and reads the process's resident memory (VmRSS) and its peak (VmHWM)
//! from `/proc/self/status` after 10, 50 and 100 million steps.

use std::time::Instant;

use glance_core::config::Config;
use glance_core::env::{Mode, run_episode};
use glance_core::setup::{STREAM_AGENT, STREAM_WORLD, Setup, stream};
use glance_learn::Learner;

fn memory_kib(key: &str) -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find(|l| l.starts_with(key))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

#[test]
#[ignore = "a long run; see the module docs for the command"]
fn hundred_million_steps_with_flat_memory() {
    let episodes = 1_000_000;
    let config = Config {
        episodes,
        eval_episodes: 0,
        ..Config::default()
    };
    let steps = config.episode_steps;
    let setup = Setup::new(config).unwrap();
    let mut learner = setup.learner().unwrap();
    let mut env = setup.env(STREAM_WORLD);
    let mut rng = stream(setup.config.seed, STREAM_AGENT);
    let started = Instant::now();
    let mut samples = Vec::new();
    let mut total_reward = 0.0;
    for ep in 0..episodes {
        learner.begin_episode(ep, episodes);
        total_reward += run_episode(
            &mut env,
            &mut learner,
            Mode::Learn,
            steps,
            &mut rng,
            &mut (),
        )
        .total_reward;
        let done = (ep + 1) * steps;
        if [10_000_000, 50_000_000, 100_000_000].contains(&done) {
            let (rss, peak) = (memory_kib("VmRSS:"), memory_kib("VmHWM:"));
            println!(
                "{:>4} M steps: {:.1} s, resident {rss} KiB, peak {peak} KiB",
                done / 1_000_000,
                started.elapsed().as_secs_f64()
            );
            samples.push(peak);
        }
    }
    assert!(total_reward.is_finite() && learner.q().all_finite());
    assert_eq!(samples.len(), 3);
    // Flat: no growth of the peak between 10 M and 100 M steps beyond 1 MiB.
    assert!(
        samples[2] <= samples[0] + 1024,
        "peak memory grew: {samples:?} KiB"
    );
}
