//! Nothing lost: interrupted runs resume to byte-identical files; broken
//! checkpoints and Q-tables are refused and leave the folder as it was.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use glance_core::checkpoint::{CHECKPOINT_FILE, Checkpoint, VERSION};
use glance_core::config::Config;
use glance_core::setup::Setup;
use glance_lab::experiment::Options;
use glance_lab::pool::Ended;
use glance_lab::reproduce;
use glance_lab::session::{Outcome, SessionOptions, run_in_dir};

mod common;
use common::{files, glance, s};

fn assert_same_files(a: &Path, b: &Path) {
    let (fa, fb) = (files(a), files(b));
    let names = |f: &[(PathBuf, Vec<u8>)]| f.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    assert_eq!(names(&fa), names(&fb));
    for ((name, x), (_, y)) in fa.iter().zip(&fb) {
        assert!(x == y, "{} differs", name.display());
    }
}

#[test]
fn sigint_then_resume_gives_the_files_of_an_uninterrupted_run() {
    let tmp = tempfile::tempdir().unwrap();
    let (cut, whole) = (tmp.path().join("cut"), tmp.path().join("whole"));
    let args = [
        "train",
        "--episodes",
        "60000",
        "--steps",
        "50",
        "--seed",
        "5",
        "-q",
    ];
    let child = Command::new(env!("CARGO_BIN_EXE_glance"))
        .args(args)
        .args(["--checkpoint-every", "200", "--out", s(&cut)])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Interrupt once the run is under way (its first checkpoint exists).
    let started = Instant::now();
    while !cut.join(CHECKPOINT_FILE).exists() {
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "no checkpoint appeared"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "resume with: glance train --resume {}",
            cut.display()
        )),
        "{stderr}"
    );
    let ckpt = Checkpoint::read(&cut).unwrap().expect("a checkpoint");
    assert!(
        ckpt.episode > 0 && ckpt.episode < 60000,
        "stopped at {}",
        ckpt.episode
    );
    assert!(
        !cut.join("metrics.csv").exists(),
        "an interrupted run writes no results"
    );

    let resumed = glance(&["train", "--resume", s(&cut), "-q"]);
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    assert!(
        !cut.join(CHECKPOINT_FILE).exists(),
        "a finished run keeps no checkpoint"
    );
    let uninterrupted = glance(&[&args[..], &["--out", s(&whole)]].concat());
    assert!(uninterrupted.status.success());
    assert_same_files(&cut, &whole);
    // A finished run has nothing to resume.
    let again = glance(&["train", "--resume", s(&cut), "-q"]);
    assert!(String::from_utf8_lossy(&again.stderr).contains("the run there is finished"));
}

/// A folder holding an interrupted run, made through the library.
fn interrupted_run(dir: &Path) -> Checkpoint {
    let config = Config {
        episodes: 50,
        episode_steps: 20,
        eval_episodes: 2,
        ..Config::default()
    };
    let setup = Setup::new(config).unwrap();
    let stop = AtomicBool::new(false);
    let count = AtomicU64::new(0);
    let progress = |n: u64| {
        if count.fetch_add(n, Ordering::SeqCst) + n >= 20 {
            stop.store(true, Ordering::SeqCst);
        }
    };
    let options = SessionOptions::default();
    match run_in_dir(&setup, dir, options, &stop, &progress).unwrap() {
        Outcome::Interrupted { done, .. } => assert_eq!(done, 20),
        Outcome::Finished(_) => panic!("it was asked to stop"),
    }
    Checkpoint::read(dir).unwrap().unwrap()
}

#[test]
fn broken_checkpoints_are_refused_and_the_folder_is_left_alone() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let ckpt = interrupted_run(&dir);
    let good = ckpt.encode();
    let path = dir.join(CHECKPOINT_FILE);
    let header_len = good.iter().position(|b| *b == b'\n').unwrap() + 1;

    let mut flipped = good.clone();
    flipped[header_len + 40] ^= 0x20;
    let future = String::from_utf8(good.clone())
        .unwrap()
        .replacen(
            &format!("glance-checkpoint {VERSION} "),
            &format!("glance-checkpoint {} ", VERSION + 1),
            1,
        )
        .into_bytes();
    let cases: [(&str, Vec<u8>, String); 4] = [
        (
            "cut short",
            good[..good.len() / 2].to_vec(),
            "the checkpoint is cut short".into(),
        ),
        (
            "flipped bytes",
            flipped,
            "the checkpoint is corrupt (its checksum does not match)".into(),
        ),
        (
            "future version",
            future,
            format!(
                "checkpoint version {} comes from a newer glance",
                VERSION + 1
            ),
        ),
        (
            "not a checkpoint",
            b"hello".to_vec(),
            "not a glance checkpoint".into(),
        ),
    ];
    for (what, bytes, expected) in cases {
        std::fs::write(&path, &bytes).unwrap();
        let before = files(&dir);
        let out = glance(&["train", "--resume", s(&dir), "-q"]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{what}: {stderr}");
        assert!(
            stderr.contains(&format!("{}: {expected}", path.display())),
            "{what}: {stderr}"
        );
        assert_eq!(files(&dir), before, "{what}: the folder changed");
    }
    // The good checkpoint still resumes.
    std::fs::write(&path, &good).unwrap();
    assert!(
        glance(&["train", "--resume", s(&dir), "-q"])
            .status
            .success()
    );
}

#[test]
fn broken_qtables_are_refused_with_the_file_named() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let out = glance(&["train", "--episodes", "10", "--out", s(&dir), "-q"]);
    assert!(out.status.success());
    let path = dir.join("qtable.json");
    let good = std::fs::read_to_string(&path).unwrap();
    for (text, expected) in [
        (
            good[..good.len() / 3].to_string(),
            "not a glance Q-table (invalid JSON",
        ),
        (
            good.replacen("\"version\": 1", "\"version\": 7", 1),
            "Q-table format version 7; this glance reads version 1",
        ),
        (
            good.replacen("glance-qtable", "something-else", 1),
            "not a glance Q-table",
        ),
        (
            good.replacen("\"1011019\"", "\"1011014\"", 1),
            "state \"1011014\" is not a seven-digit state",
        ),
    ] {
        std::fs::write(&path, text).unwrap();
        let out = glance(&["rules", s(&dir)]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success());
        assert!(
            stderr.contains(&format!("{}: {expected}", path.display())),
            "{stderr}"
        );
    }
}

#[test]
fn an_interrupted_reproduction_resumes_to_the_same_files() {
    let tmp = tempfile::tempdir().unwrap();
    let base = Config {
        episodes: 300,
        eval_episodes: 3,
        ..Config::default()
    };
    let options = |out: &Path, resume| Options {
        base: base.clone(),
        seeds: 3,
        jobs: Some(2),
        out: out.to_path_buf(),
        resume,
    };
    let (cut, whole) = (tmp.path().join("cut"), tmp.path().join("whole"));
    let stop = AtomicBool::new(false);
    let count = AtomicU64::new(0);
    let stop_half_way = |n: u64| {
        if count.fetch_add(n, Ordering::SeqCst) + n >= 900 {
            stop.store(true, Ordering::SeqCst);
        }
    };
    match reproduce::run(options(&cut, false), &stop, &stop_half_way).unwrap() {
        Ended::Interrupted { finished, total } => {
            assert!(finished > 0 && finished < total, "{finished} of {total}")
        }
        Ended::Done(_) => panic!("it was asked to stop"),
    }
    // Runs already finished are read back, not run again: their files stay untouched.
    let finished: Vec<(PathBuf, std::time::SystemTime)> = files(&cut)
        .into_iter()
        .filter(|(name, _)| name.ends_with("qtable.json"))
        .map(|(name, _)| {
            let p = cut.join(&name);
            let t = std::fs::metadata(&p).unwrap().modified().unwrap();
            (p, t)
        })
        .collect();
    assert!(!finished.is_empty());
    let never = AtomicBool::new(false);
    let Ended::Done(resumed) = reproduce::run(options(&cut, true), &never, &|_| {}).unwrap() else {
        panic!("resuming finishes");
    };
    common::write_reproduction(&resumed);
    for (p, t) in &finished {
        assert_eq!(
            std::fs::metadata(p).unwrap().modified().unwrap(),
            *t,
            "{} was rewritten",
            p.display()
        );
    }
    let Ended::Done(straight) = reproduce::run(options(&whole, false), &never, &|_| {}).unwrap()
    else {
        panic!("an uninterrupted run finishes");
    };
    common::write_reproduction(&straight);
    assert_same_files(&cut, &whole);
}

#[test]
fn non_finite_q_values_stop_the_run_with_state_and_step() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    // Ten-step episodes keep each episode's reward sum finite, while γ close to 1
    // lets Q grow toward 1000 × 1e306.
    let out = glance(&[
        "train",
        "--critic",
        "traffic",
        "--set",
        "move_reward=1e306",
        "--set",
        "gamma=0.999",
        "--steps",
        "10",
        "--episodes",
        "3000",
        "--checkpoint-every",
        "100",
        "--out",
        s(&dir),
        "-q",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains(") became inf at step "), "{stderr}");
    assert!(
        stderr.contains("the rewards or the learning rate are too large"),
        "{stderr}"
    );
    assert!(stderr.contains("checkpoint after episode"), "{stderr}");
    // The last good checkpoint is kept and readable.
    let ckpt = Checkpoint::read(&dir)
        .unwrap()
        .expect("the checkpoint is kept");
    assert!(ckpt.table().unwrap().all_finite());
}

#[test]
fn the_report_escapes_what_a_map_file_says() {
    let tmp = tempfile::tempdir().unwrap();
    let map = tmp.path().join("evil.toml");
    let src =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps/a.toml"))
            .unwrap();
    let src = src
        .replacen(
            "name = \"a\"",
            "name = \"<script>alert('name')</script>\"",
            1,
        )
        .replacen(
            "description = \"",
            "description = \"<img src=x onerror=alert(1)> ",
            1,
        );
    std::fs::write(&map, src).unwrap();
    let out = tmp.path().join("repro");
    let set = format!("map={}", map.display());
    let run = glance(&[
        "reproduce",
        "--set",
        &set,
        "--episodes",
        "20",
        "--seeds",
        "1",
        "--out",
        s(&out),
        "-q",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        html.contains("&lt;script&gt;alert(&#39;name&#39;)&lt;/script&gt;"),
        "the name is shown, escaped"
    );
    assert!(html.contains("&lt;img src=x onerror=alert(1)&gt;"));
    assert!(
        !html.contains("<script>alert") && !html.contains("<img src=x"),
        "no markup from the map file"
    );
}
