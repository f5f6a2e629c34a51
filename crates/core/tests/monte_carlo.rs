//! Monte-Carlo control through the one trainer: it learns only at the end of
//! each episode, a checkpoint (taken between episodes) holds no unfinished
//! episode, and a run resumed from one ends with the table, statistics and
//! checkpoint of the run never stopped.

use glance_core::checkpoint::Checkpoint;
use glance_core::config::{Config, LearnerKind};
use glance_core::setup::Setup;
use glance_core::trainer::Trainer;

fn setup() -> Setup {
    let mut config = Config {
        episodes: 30,
        episode_steps: 40,
        eval_episodes: 2,
        ..Config::default()
    };
    for kv in [
        "learner=monte-carlo",
        "map=c",
        "critic=traffic",
        "alpha_schedule=per-pair",
        "omega=1",
        "decision_stats=true",
    ] {
        config.set(kv).unwrap();
    }
    assert_eq!(config.learner, LearnerKind::MonteCarlo);
    Setup::new(config).unwrap()
}

#[test]
fn monte_carlo_learns_at_each_episodes_end_and_resumes_to_the_same_table() {
    let setup = setup();
    let mut whole = Trainer::new(&setup).unwrap();
    for _ in 0..30 {
        whole.episode().unwrap();
        let st = whole.learner().state();
        assert!(st.episode.is_empty(), "an episode left unlearned");
        // Every step of every episode so far has made one update.
        assert_eq!(st.updates, 40 * whole.done() as u64);
    }

    let mut cut = Trainer::new(&setup).unwrap();
    for _ in 0..12 {
        cut.episode().unwrap();
    }
    let bytes = cut.checkpoint().encode();
    let ckpt = Checkpoint::decode("checkpoint.json", &bytes).unwrap();
    let mut resumed = Trainer::resume(&setup, &ckpt).unwrap();
    while !resumed.finished() {
        resumed.episode().unwrap();
    }
    assert_eq!(resumed.checkpoint().encode(), whole.checkpoint().encode());
    let (a, b) = (resumed.finish().unwrap(), whole.finish().unwrap());
    assert!(a.q == b.q);
    assert_eq!(format!("{:?}", a.decisions), format!("{:?}", b.decisions));
}
