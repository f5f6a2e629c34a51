//! A full disk (issue 11): the folder's write function is made to fail after
//! N bytes, as a full disk would. The run stops with a message naming the
//! file; no file is left truncated, no temporary file is left, the last good
//! checkpoint is kept, and once there is room again the resumed run ends
//! byte-identical to one that never stopped.
//!
//! One test in its own binary: the failure point is process-wide.

use std::path::Path;
use std::sync::atomic::AtomicBool;

use glance_core::checkpoint::{CHECKPOINT_FILE, Checkpoint};
use glance_core::config::Config;
use glance_core::io::{fail_writes_after, writes_left};
use glance_core::setup::Setup;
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

#[test]
fn a_full_disk_loses_nothing_and_the_resumed_run_is_byte_identical() {
    let config = Config {
        map: "c".into(),
        episodes: 60,
        eval_episodes: 3,
        ..Config::default()
    };
    let setup = Setup::new(config).unwrap();
    let options = SessionOptions {
        checkpoint_every: Some(10),
        ..SessionOptions::default()
    };
    let stop = AtomicBool::new(false);
    let root = tempfile::tempdir().unwrap();

    // The run never stopped, and how many bytes it writes.
    let reference = root.path().join("reference");
    const PLENTY: u64 = u64::MAX - 1;
    fail_writes_after(Some(PLENTY));
    let ended = run_in_dir(&setup, &reference, options, &stop, &|_| {}).unwrap();
    assert!(matches!(ended, Outcome::Finished(_)));
    let total = PLENTY - writes_left().unwrap();
    fail_writes_after(None);
    let want = files(&reference);

    let mut kept_checkpoints = 0;
    for (i, fraction) in [0.2, 0.45, 0.7, 0.9, 0.995].iter().enumerate() {
        let dir = root.path().join(format!("full-{i}"));
        fail_writes_after(Some((total as f64 * fraction) as u64));
        let err = run_in_dir(&setup, &dir, options, &stop, &|_| {})
            .expect_err("the disk is full: the run must stop")
            .to_string();
        fail_writes_after(None);
        assert!(err.contains("No space left on device"), "{err}");
        assert!(
            err.contains(&dir.display().to_string()),
            "names the file: {err}"
        );
        for (name, bytes) in files(&dir) {
            assert!(
                !name.ends_with(".tmp"),
                "{fraction}: temporary file left: {name}"
            );
            if name == CHECKPOINT_FILE {
                Checkpoint::decode(&name, &bytes).expect("the checkpoint kept is whole");
                kept_checkpoints += 1;
            } else {
                let w = want.iter().find(|(n, _)| *n == name).map(|(_, b)| b);
                assert_eq!(w, Some(&bytes), "{fraction}: {name} is truncated or wrong");
            }
        }
        // Room again: the run continues from its checkpoint.
        let resumed = SessionOptions {
            resume: true,
            ..options
        };
        let ended = run_in_dir(&setup, &dir, resumed, &stop, &|_| {}).unwrap();
        assert!(matches!(ended, Outcome::Finished(_)));
        assert_eq!(files(&dir), want, "{fraction}: resumed run differs");
    }
    assert!(
        kept_checkpoints >= 3,
        "the disk filled before any checkpoint: {kept_checkpoints}"
    );
}
