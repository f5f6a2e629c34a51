//! Every preset of the one loop (the paper's symbolic states, sets of k cells,
//! the oracle, pixels with top-down and bottom-up attention) runs through the
//! same session: stopped after some episodes and resumed from its checkpoint,
//! it ends with files byte-identical to a run never stopped.

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use glance_core::config::{AttentionChoice, Config, CriticKind, PerceptionKind};
use glance_core::setup::{Preset, Setup};
use glance_lab::files::RunFiles;
use glance_lab::session::{Outcome, SessionOptions, run_in_dir};

/// Every file of a folder with its bytes, sorted by name.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    out.sort();
    out
}

fn resumes_byte_identically(config: Config, stop_after: u64) {
    let setup = Setup::new(config).unwrap();
    let files_kind = if setup.preset().paper_shaped() {
        RunFiles::Table
    } else {
        RunFiles::Sight
    };
    let options = SessionOptions {
        files: files_kind,
        ..SessionOptions::default()
    };
    let tmp = tempfile::tempdir().unwrap();
    let whole = tmp.path().join("whole");
    let never = AtomicBool::new(false);
    let Outcome::Finished(_) = run_in_dir(&setup, &whole, options, &never, &|_| {}).unwrap() else {
        panic!("nothing asked the run to stop");
    };
    let parts = tmp.path().join("parts");
    let stop = AtomicBool::new(false);
    let done = AtomicU64::new(0);
    let progress = |n: u64| {
        if done.fetch_add(n, Ordering::SeqCst) + n >= stop_after {
            stop.store(true, Ordering::SeqCst);
        }
    };
    match run_in_dir(&setup, &parts, options, &stop, &progress).unwrap() {
        Outcome::Interrupted { done, .. } => assert_eq!(done as u64, stop_after),
        Outcome::Finished(_) => panic!("{:?}: the run was not stopped", setup.preset()),
    }
    assert!(parts.join("checkpoint.json").exists());
    let resumed = SessionOptions {
        resume: true,
        ..options
    };
    let Outcome::Finished(_) = run_in_dir(&setup, &parts, resumed, &never, &|_| {}).unwrap() else {
        panic!("the resumed run stopped");
    };
    let (a, b) = (files(&whole), files(&parts));
    let names = |f: &[(String, Vec<u8>)]| f.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    assert_eq!(
        names(&a),
        names(&b),
        "{:?}: different files",
        setup.preset()
    );
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(
            x == y,
            "{:?}: {name} of a resumed run differs from one never stopped",
            setup.preset()
        );
    }
}

fn small(critic: CriticKind) -> Config {
    Config {
        critic,
        episodes: 40,
        episode_steps: 50,
        eval_episodes: 3,
        seed: 7,
        ..Config::default()
    }
}

#[test]
fn the_papers_preset_resumes_byte_identically() {
    for critic in [CriticKind::Rules, CriticKind::Traffic] {
        resumes_byte_identically(small(critic), 13);
    }
}

#[test]
fn every_k_set_and_the_oracle_resume_byte_identically() {
    for k in [0, 2, 3, 6] {
        let config = Config {
            attention_cells: k,
            ..small(CriticKind::Traffic)
        };
        assert_eq!(
            Preset::of(&config),
            Preset::Sets(glance_core::action::Sight::Cells(k))
        );
        resumes_byte_identically(config, 11);
    }
    resumes_byte_identically(
        Config {
            attention: AttentionChoice::Oracle,
            ..small(CriticKind::Traffic)
        },
        17,
    );
}

#[test]
fn visual_presets_resume_byte_identically() {
    for perception in [PerceptionKind::Visual, PerceptionKind::VisualBottomUp] {
        let config = Config {
            perception,
            map: "a".into(),
            episodes: 6,
            episode_steps: 20,
            eval_episodes: 1,
            train_images: 60,
            ..small(CriticKind::Rules)
        };
        resumes_byte_identically(config, 2);
    }
}
