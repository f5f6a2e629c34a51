//! Hostile use (issue 11): counts refused before they are allocated, seeds
//! in range, a closed pipe, the first signal.

mod common;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{glance, ok, s};

/// Exit code 2, and standard error holding every one of `want`.
fn refused(args: &[&str], want: &[&str]) {
    let o = glance(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "glance {args:?}: {err}");
    for w in want {
        assert!(err.contains(w), "glance {args:?}: {err:?} lacks {w:?}");
    }
}

fn png(path: &Path) {
    image::RgbImage::from_fn(64, 48, |x, y| {
        image::Rgb([(x * 4) as u8, (y * 5) as u8, 90])
    })
    .save(path)
    .unwrap();
}

#[test]
fn every_count_is_refused_with_exit_2_naming_it_and_its_limit() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    refused(
        &[
            "train",
            "--episodes",
            "1099511627776",
            "--steps",
            "1",
            "--out",
            s(&out),
            "-q",
        ],
        &["episodes = 1099511627776", "10000000"],
    );
    refused(
        &[
            "reproduce",
            "--seeds",
            "1000000",
            "--episodes",
            "1",
            "--out",
            s(&out),
            "-q",
        ],
        &["--seeds 1000000", "10000"],
    );
    refused(
        &[
            "experiment",
            "learners",
            "--seeds",
            "1000000",
            "--out",
            s(&out),
            "-q",
        ],
        &["--seeds 1000000"],
    );
    refused(
        &["search-array", "--trials", "100000000"],
        &["--trials 100000000", "10000"],
    );
    let img = dir.path().join("i.png");
    png(&img);
    refused(
        &["saliency", s(&img), "--fixations", "100000000"],
        &["--fixations 100000000", "10000"],
    );
    let run = dir.path().join("run");
    ok(&[
        "train",
        "--map",
        "c",
        "--episodes",
        "10",
        "--out",
        s(&run),
        "-q",
    ]);
    refused(
        &["aliasing", s(&run), "--episodes", "100000000"],
        &["--episodes 100000000", "100000"],
    );
    let long = dir.path().join("long");
    ok(&[
        "train",
        "--map",
        "c",
        "--episodes",
        "1",
        "--steps",
        "20000",
        "--out",
        s(&long),
        "-q",
    ]);
    refused(
        &["replay", s(&long), "--out", s(&dir.path().join("r.gif"))],
        &["episode_steps = 20000", "10000 steps a replay draws"],
    );
    // The page is still written, without the replay, and says why.
    ok(&["report", s(&long)]);
    let page = std::fs::read_to_string(long.join("report.html")).unwrap();
    assert!(page.contains("10000 steps a replay draws"));
    assert!(!out.exists(), "nothing was created for a refused command");
}

#[test]
fn seeds_are_in_0_to_2_63_everywhere() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let top = "9223372036854775808";
    refused(
        &["train", "--seed", top, "--out", s(&out), "-q"],
        &["0 ≤ seed < 2^63"],
    );
    let config = dir.path().join("c.toml");
    std::fs::write(&config, "seed = 9223372036854775807\nepisodes = 3\n").unwrap();
    ok(&["train", "--config", s(&config), "--out", s(&out), "-q"]);
    let written = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(written.contains("seed = 9223372036854775807"), "{written}");
    refused(
        &[
            "reproduce",
            "--seed",
            "9223372036854775807",
            "--seeds",
            "2",
            "--out",
            s(&dir.path().join("r")),
            "-q",
        ],
        &["2^63"],
    );
    refused(&["search-array", "--seed", top], &["0 ≤ seed < 2^63"]);
}

/// Run `args` with its standard output closed before it writes.
fn closed_pipe(args: &[&str]) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_glance"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "glance {args:?}: {err}");
    assert_ne!(o.status.code(), Some(101), "glance {args:?}: {err}");
    assert_ne!(o.status.code(), Some(2), "glance {args:?}: {err}");
}

#[test]
fn a_closed_pipe_ends_every_printing_command_quietly() {
    let dir = tempfile::tempdir().unwrap();
    let img = dir.path().join("i.png");
    png(&img);
    let run = dir.path().join("run");
    ok(&[
        "train",
        "--map",
        "c",
        "--episodes",
        "10",
        "--out",
        s(&run),
        "-q",
    ]);
    let c = common::repo("maps/c.toml");
    for args in [
        vec!["maps"],
        vec!["config"],
        vec!["map", "show", "c"],
        vec!["map", "check", s(&c)],
        vec!["gist", s(&img), "--csv"],
        vec!["gist", s(&img)],
        vec!["saliency", s(&img), "--json"],
        vec!["rules", s(&run)],
        vec!["aliasing", s(&run), "--episodes", "5"],
        vec!["search-array", "--trials", "1"],
        vec![
            "train",
            "--map",
            "c",
            "--episodes",
            "5",
            "--out",
            s(&dir.path().join("t")),
        ],
    ] {
        closed_pipe(&args);
    }
}

/// `args` started, sent `signal` after `after`: it ends within 10 s with exit 130.
fn stops_at_first_signal(args: &[&str], signal: &str, after: Duration) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_glance"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(after);
    let sent = Instant::now();
    Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            assert_eq!(status.code(), Some(130), "glance {args:?}");
            return;
        }
        if sent.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            panic!("glance {args:?} ignored the first {signal}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn the_first_signal_stops_every_long_command() {
    let dir = tempfile::tempdir().unwrap();
    stops_at_first_signal(
        &["search-array", "--trials", "5000"],
        "-INT",
        Duration::from_millis(500),
    );
    stops_at_first_signal(
        &["search-array", "--trials", "5000"],
        "-TERM",
        Duration::from_millis(500),
    );
    let fifo = dir.path().join("config.toml");
    assert!(
        Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    stops_at_first_signal(
        &[
            "train",
            "--config",
            s(&fifo),
            "--out",
            s(&dir.path().join("o")),
            "-q",
        ],
        "-TERM",
        Duration::from_millis(300),
    );
    stops_at_first_signal(
        &["map", "check", s(&fifo)],
        "-INT",
        Duration::from_millis(300),
    );
}
