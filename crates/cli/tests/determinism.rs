//! The same configuration and seed give byte-identical files, whatever the number of threads.

use std::path::Path;
use std::sync::atomic::AtomicBool;

use glance::config::Config;
use glance::output::{metrics_csv, qtable_json, read_qtable, write_run};
use glance::reproduce::{self, Options};
use glance::run::{Setup, train};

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

#[test]
fn same_seed_same_files_different_seed_different_curve() {
    let one = train(&Setup::new(small(7)).unwrap(), &|| {}).unwrap();
    let two = train(&Setup::new(small(7)).unwrap(), &|| {}).unwrap();
    let other = train(&Setup::new(small(8)).unwrap(), &|| {}).unwrap();
    assert_eq!(metrics_csv(&one), metrics_csv(&two));
    assert_eq!(qtable_json(&one.q), qtable_json(&two.q));
    assert_ne!(metrics_csv(&one), metrics_csv(&other));

    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    write_run(a.path(), &one).unwrap();
    write_run(b.path(), &two).unwrap();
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
            reproduce::Ended::Done(r) => r.write().unwrap(),
            reproduce::Ended::Interrupted { .. } => panic!("nothing asked it to stop"),
        }
        let f = files(dir.path());
        assert!(f.len() > 10);
        f
    };
    assert_eq!(run(1), run(2));
}
