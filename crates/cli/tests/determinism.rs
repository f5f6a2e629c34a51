//! The same configuration and seed give byte-identical files, whatever the number of threads.

use std::path::Path;
use std::sync::atomic::AtomicBool;

use glance_core::config::Config;
use glance_core::qtable_file::{qtable_json, read_qtable};
use glance_core::setup::Setup;
use glance_core::trainer::{RunResult, train};
use glance_lab::experiment::Options;
use glance_lab::files::{RunFiles, episodes_csv};
use glance_lab::pool::Ended;
use glance_lab::reproduce;

mod common;

fn small(seed: u64) -> Config {
    Config {
        episodes: 200,
        eval_episodes: 5,
        seed,
        ..Config::default()
    }
}

/// The text files below `dir` (the learning outputs), with their bytes.
fn files(dir: &Path) -> Vec<(std::path::PathBuf, Vec<u8>)> {
    let text = |p: &Path| {
        p.extension()
            .is_some_and(|x| x == "csv" || x == "json" || x == "toml" || x == "md")
    };
    common::files(dir)
        .into_iter()
        .filter(|(p, _)| text(p))
        .collect()
}

/// `metrics.csv` of a run.
fn metrics_csv(run: &RunResult) -> String {
    episodes_csv(&run.episodes)
}

/// Every file of a run folder: the lab's data, then the report's `rules.md` and curve.
fn write_run(dir: &Path, setup: &Setup, run: &RunResult) {
    glance_lab::files::write_run(dir, setup, run, RunFiles::Table).unwrap();
    glance_report::run::write_run(dir, &glance_core::layout::Layout::Paper, run, &setup.rules)
        .unwrap();
}

#[test]
fn same_seed_same_files_different_seed_different_curve() {
    let setup = Setup::new(small(7)).unwrap();
    let one = train(&setup, &|| {}).unwrap();
    let two = train(&Setup::new(small(7)).unwrap(), &|| {}).unwrap();
    let other = train(&Setup::new(small(8)).unwrap(), &|| {}).unwrap();
    assert_eq!(metrics_csv(&one), metrics_csv(&two));
    assert_eq!(qtable_json(&one.q), qtable_json(&two.q));
    assert_ne!(metrics_csv(&one), metrics_csv(&other));

    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    write_run(a.path(), &setup, &one);
    write_run(b.path(), &setup, &two);
    assert_eq!(files(a.path()), files(b.path()));
    // The Q-table file reads back to the same table.
    assert!(
        read_qtable(&a.path().join("qtable.json")).unwrap() == one.q,
        "the Q-table reads back exactly"
    );
    // The written configuration reruns the same run.
    let again = Config::from_file(&a.path().join("config.toml")).unwrap();
    assert_eq!(
        metrics_csv(&train(&Setup::new(again).unwrap(), &|| {}).unwrap()),
        metrics_csv(&one)
    );
}

#[test]
fn reproduce_gives_the_same_files_on_one_thread_and_on_two() {
    let run = |jobs: usize| {
        let dir = tempfile::tempdir().unwrap();
        let options = Options {
            base: Config {
                episodes: 100,
                eval_episodes: 3,
                ..Config::default()
            },
            seeds: 3,
            jobs: Some(jobs),
            out: dir.path().to_path_buf(),
            resume: false,
        };
        match reproduce::run(options, &AtomicBool::new(false), &|_| {}).unwrap() {
            Ended::Done(r) => common::write_reproduction(&r),
            Ended::Interrupted { .. } => panic!("nothing asked it to stop"),
        }
        let f = files(dir.path());
        assert!(f.len() > 10);
        f
    };
    assert_eq!(run(1), run(2));
}
