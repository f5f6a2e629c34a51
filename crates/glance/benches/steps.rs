//! Environment steps per second on map `c`: perception, ε-greedy selection,
//! world step (lights included), critic and Q update, over a whole paper run
//! (2000 episodes of 100 steps, ε decaying from 1.0 to 0.02).
//!
//! Run: `cargo bench -p glance --bench steps`. Divan reports items (steps) per second.

use divan::counter::ItemsCount;
use glance::config::{Config, CriticKind};
use glance::run::{Setup, train};

fn main() {
    divan::main();
}

fn paper_run(bencher: divan::Bencher, critic: CriticKind) {
    let config = Config {
        critic,
        eval_episodes: 0,
        ..Config::default()
    };
    let steps = (config.episodes * config.episode_steps) as u64;
    let setup = Setup::new(config).expect("the default configuration is valid");
    bencher
        .counter(ItemsCount::new(steps))
        .bench_local(|| train(&setup, &|| {}));
}

#[divan::bench(sample_count = 20)]
fn rule_critic_map_c(bencher: divan::Bencher) {
    paper_run(bencher, CriticKind::Rules);
}

#[divan::bench(sample_count = 20)]
fn traffic_critic_map_c(bencher: divan::Bencher) {
    paper_run(bencher, CriticKind::Traffic);
}
