//! Environment steps per second on map `c`: perception, ε-greedy selection,
//! world step (lights included), critic and Q update, over a whole paper run
//! (2000 episodes of 100 steps, ε decaying from 1.0 to 0.02). The same run on
//! map `e` with 8 cars (issue #15: cars, pedestrians, the `RoadView` state)
//! is `rule_critic_map_e` and `traffic_critic_map_e`.
//!
//! Run: `cargo bench -p glance-core --bench steps`. Divan reports items (steps) per
//! second. `naive_scanning_learner` is the comparison in the same run: the same
//! loop with a learner that scans the 28 values of a row for every choice and
//! every bootstrap target, as a straightforward Q-learner does.

use divan::counter::ItemsCount;
use glance_core::config::{Config, CriticKind};
use glance_core::env::{Mode, run_episode};
use glance_core::setup::{STREAM_AGENT, STREAM_WORLD, Setup, stream};
use glance_core::trainer::train;
use glance_learn::{Learner, QTable, Scan, Schedule};
use rand::{Rng, RngExt};

fn main() {
    divan::main();
}

fn config(critic: CriticKind) -> Config {
    Config {
        critic,
        eval_episodes: 0,
        ..Config::default()
    }
}

/// Map `e` with its road users, the car count set to 8 through the
/// configuration key (map `e`'s own value is 8 too).
fn config_map_e(critic: CriticKind) -> Config {
    Config {
        map: "e".into(),
        cars: Some(8),
        ..config(critic)
    }
}

fn paper_run(bencher: divan::Bencher, critic: CriticKind) {
    run(bencher, config(critic));
}

fn run(bencher: divan::Bencher, config: Config) {
    let steps = (config.episodes * config.episode_steps) as u64;
    let setup = Setup::new(config).expect("the default configuration is valid");
    bencher
        .counter(ItemsCount::new(steps))
        .bench_local(|| train(&setup, &|| {}).expect("finite rewards"));
}

#[divan::bench(sample_count = 20)]
fn rule_critic_map_c(bencher: divan::Bencher) {
    paper_run(bencher, CriticKind::Rules);
}

#[divan::bench(sample_count = 20)]
fn traffic_critic_map_c(bencher: divan::Bencher) {
    paper_run(bencher, CriticKind::Traffic);
}

#[divan::bench(sample_count = 20)]
fn rule_critic_map_e(bencher: divan::Bencher) {
    run(bencher, config_map_e(CriticKind::Rules));
}

#[divan::bench(sample_count = 20)]
fn traffic_critic_map_e(bencher: divan::Bencher) {
    run(bencher, config_map_e(CriticKind::Traffic));
}

/// Q-learning that scans a row for the greedy action and for max Q(s′).
#[derive(Clone)]
struct NaiveQ {
    values: Vec<f64>,
    table: QTable,
    epsilon: Schedule,
    eps: f64,
}

impl Learner for NaiveQ {
    fn begin_episode(&mut self, episode: usize, episodes: usize) {
        self.eps = self.epsilon.value(episode, episodes);
    }

    fn act<R: Rng>(&mut self, s: usize, rng: &mut R) -> usize {
        if rng.random::<f64>() < self.eps {
            return rng.random_range(0..28);
        }
        let row = &self.values[s * 28..s * 28 + 28];
        Scan::of(row).pick(row, rng)
    }

    fn learn<R: Rng>(&mut self, s: usize, a: usize, r: f64, s_next: usize, _rng: &mut R) {
        let best = Scan::of(&self.values[s_next * 28..s_next * 28 + 28]).best;
        let v = &mut self.values[s * 28 + a];
        *v = 0.7 * *v + 0.3 * (r + 0.9 * best);
    }

    fn q(&self) -> &QTable {
        &self.table
    }
}

#[divan::bench(sample_count = 20)]
fn naive_scanning_learner(bencher: divan::Bencher) {
    let config = config(CriticKind::Rules);
    let (episodes, steps) = (config.episodes, config.episode_steps);
    let setup = Setup::new(config).expect("the default configuration is valid");
    bencher
        .counter(ItemsCount::new((episodes * steps) as u64))
        .bench_local(|| {
            let mut learner = NaiveQ {
                values: vec![0.0; 192 * 28],
                table: QTable::new(1, 1),
                epsilon: Schedule::Linear {
                    start: 1.0,
                    end: 0.02,
                    fraction: 0.8,
                },
                eps: 1.0,
            };
            let mut env = setup.env(STREAM_WORLD);
            let mut rng = stream(setup.config.seed, STREAM_AGENT);
            for ep in 0..episodes {
                learner.begin_episode(ep, episodes);
                run_episode(
                    &mut env,
                    &mut learner,
                    Mode::Learn,
                    steps,
                    &mut rng,
                    &mut (),
                );
            }
        });
}
