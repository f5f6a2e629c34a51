//! One guarded run folder (issue 11): two processes on one folder, the
//! manifest (another maker, a changed input, --force, foreign files), and
//! outputs that are inputs.

mod common;

use std::path::Path;
use std::process::{Command, Stdio};

use common::{fails, glance, ok, repo, s};

/// `glance train` on map c with `seed` into `out`, as arguments.
fn train_args(seed: u64, out: &Path, force: bool) -> Vec<String> {
    let mut a: Vec<String> = format!(
        "train --map c --episodes 400 --seed {seed} --out {} -q",
        s(out)
    )
    .split_whitespace()
    .map(String::from)
    .collect();
    if force {
        a.push("--force".into());
    }
    a
}

/// The data files of a finished run folder.
fn run_files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    [
        "config.toml",
        "metrics.csv",
        "qtable.json",
        "evaluation.csv",
        "rules.md",
    ]
    .iter()
    .map(|f| {
        (
            f.to_string(),
            std::fs::read(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}")),
        )
    })
    .collect()
}

/// Start two `glance train` processes on one folder at once (seeds 1 and 2);
/// their exit codes and standard errors.
fn race(out: &Path, force: bool) -> Vec<(Option<i32>, String)> {
    let children: Vec<_> = [1, 2]
        .iter()
        .map(|&seed| {
            Command::new(env!("CARGO_BIN_EXE_glance"))
                .args(train_args(seed, out, force))
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    children
        .into_iter()
        .map(|c| {
            let o = c.wait_with_output().unwrap();
            (
                o.status.code(),
                String::from_utf8_lossy(&o.stderr).into_owned(),
            )
        })
        .collect()
}

/// The folder holds every file of exactly one of the reference runs.
fn consistent(out: &Path, refs: &[Vec<(String, Vec<u8>)>]) {
    let got = run_files(out);
    assert!(
        refs.contains(&got),
        "{}: its files are not all from one run",
        out.display()
    );
    assert!(!out.join(".glance/lock").exists(), "the lock is released");
    for (name, _) in common::files(out) {
        let n = name.file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            !n.ends_with(".tmp"),
            "temporary file left: {}",
            name.display()
        );
    }
}

#[test]
fn two_processes_on_one_folder_one_runs_the_other_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let refs: Vec<_> = [1, 2]
        .iter()
        .map(|&seed| {
            let r = dir.path().join(format!("ref-{seed}"));
            let a = train_args(seed, &r, false);
            ok(&a.iter().map(String::as_str).collect::<Vec<_>>());
            run_files(&r)
        })
        .collect();
    let mut refused_by_lock = 0;
    for round in 0..8 {
        let out = dir.path().join(format!("race-{round}"));
        let ends = race(&out, false);
        let ran = ends.iter().filter(|(c, _)| *c == Some(0)).count();
        assert_eq!(ran, 1, "round {round}: exactly one runs: {ends:?}");
        for (code, err) in &ends {
            if *code != Some(0) {
                assert_eq!(*code, Some(2), "round {round}: refused with exit 2: {err}");
                assert!(
                    err.contains("in use by `glance train")
                        || err.contains("already holds results"),
                    "round {round}: {err}"
                );
                refused_by_lock += usize::from(err.contains("in use by"));
            }
        }
        consistent(&out, &refs);
    }
    // With --force the second may also run after the first (it replaces it),
    // never alongside it: the folder always holds one run whole.
    for round in 0..8 {
        let out = dir.path().join(format!("race-{round}"));
        let ends = race(&out, true);
        assert!(ends.iter().any(|(c, _)| *c == Some(0)), "{ends:?}");
        for (code, err) in &ends {
            if *code != Some(0) {
                assert_eq!(*code, Some(2), "{err}");
                assert!(err.contains("in use by `glance train"), "{err}");
                refused_by_lock += 1;
            }
        }
        consistent(&out, &refs);
    }
    assert!(
        refused_by_lock > 0,
        "no two processes ever overlapped: the test proves nothing (make the runs longer)"
    );
}

#[test]
fn a_maker_refuses_another_makers_folder_unless_forced() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    ok(&[
        "train",
        "--map",
        "c",
        "--episodes",
        "20",
        "--out",
        s(&out),
        "-q",
    ]);
    let err = fails(&[
        "reproduce",
        "--seeds",
        "1",
        "--episodes",
        "10",
        "--out",
        s(&out),
        "-q",
    ]);
    assert!(err.contains("was made by `glance train`"), "{err}");
    let grid = dir.path().join("grid.toml");
    std::fs::write(
        &grid,
        "seeds = 1\n[base]\nepisodes = 5\n[grid]\nalpha = [0.1]\n",
    )
    .unwrap();
    let err = fails(&["sweep", s(&grid), "--out", s(&out), "-q"]);
    assert!(err.contains("was made by `glance train`"), "{err}");
    assert!(
        out.join("qtable.json").exists(),
        "the training run is untouched"
    );
    ok(&[
        "reproduce",
        "--seeds",
        "1",
        "--episodes",
        "10",
        "--out",
        s(&out),
        "--force",
        "-q",
    ]);
    assert!(
        !out.join("qtable.json").exists(),
        "the old run's files are gone"
    );
    assert!(out.join("report.md").exists());
}

#[test]
fn a_folder_with_foreign_files_is_refused_even_with_force() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("photos");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("holiday.jpg"), "mine").unwrap();
    for force in [false, true] {
        let mut a = vec![
            "train",
            "--map",
            "c",
            "--episodes",
            "10",
            "--out",
            s(&out),
            "-q",
        ];
        if force {
            a.push("--force");
        }
        let o = glance(&a);
        assert_eq!(o.status.code(), Some(2));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("holiday.jpg"), "{err}");
    }
    assert_eq!(std::fs::read(out.join("holiday.jpg")).unwrap(), b"mine");
    // A file added to a run folder is never deleted by --force either.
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
    std::fs::write(run.join("notes.txt"), "mine").unwrap();
    let err = fails(&[
        "train",
        "--map",
        "c",
        "--episodes",
        "10",
        "--out",
        s(&run),
        "--force",
        "-q",
    ]);
    assert!(
        err.contains("notes.txt") && err.contains("did not write"),
        "{err}"
    );
    assert!(run.join("notes.txt").exists() && run.join("qtable.json").exists());
}

#[test]
fn force_leaves_no_stale_file_and_resume_then_works() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    ok(&[
        "train",
        "--map",
        "c",
        "--episodes",
        "30",
        "--seed",
        "1",
        "--out",
        s(&out),
        "-q",
    ]);
    ok(&["report", s(&out)]);
    assert!(out.join("report.html").exists());
    // A forced run stopped before its first episode ends: nothing of the old run is left.
    let mut child = Command::new(env!("CARGO_BIN_EXE_glance"))
        .args([
            "train",
            "--map",
            "c",
            "--episodes",
            "200000",
            "--seed",
            "2",
            "--out",
            s(&out),
            "--force",
            "--checkpoint-every",
            "1000",
            "-q",
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    while !out.join("checkpoint.json").exists() {
        assert!(started.elapsed().as_secs() < 120, "no checkpoint written");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert!(
        Command::new("kill")
            .args(["-INT", &child.id().to_string()])
            .status()
            .unwrap()
            .success()
    );
    let code = child.wait().unwrap().code();
    assert_eq!(code, Some(130));
    for stale in [
        "metrics.csv",
        "qtable.json",
        "evaluation.csv",
        "rules.md",
        "report.html",
        "curve.png",
    ] {
        assert!(
            !out.join(stale).exists(),
            "{stale} of the old run survived --force"
        );
    }
    let config = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(config.contains("seed = 2"), "{config}");
}

/// A map file: built-in map c's file, copied.
fn map_file(dir: &Path) -> std::path::PathBuf {
    let map = dir.join("mymap.toml");
    std::fs::copy(repo("maps/c.toml"), &map).unwrap();
    map
}

#[test]
fn resume_refuses_a_changed_map_naming_it_and_both_hashes() {
    let dir = tempfile::tempdir().unwrap();
    let map = map_file(dir.path());
    let out = dir.path().join("run");
    let mut child = Command::new(env!("CARGO_BIN_EXE_glance"))
        .args([
            "train",
            "--map",
            s(&map),
            "--episodes",
            "200000",
            "--out",
            s(&out),
            "--checkpoint-every",
            "200",
            "-q",
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    while !out.join("checkpoint.json").exists() {
        assert!(started.elapsed().as_secs() < 120, "no checkpoint written");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert_eq!(child.wait().unwrap().code(), Some(130));
    let mut text = std::fs::read_to_string(&map).unwrap();
    text.push_str("\n# edited\n");
    std::fs::write(&map, text).unwrap();
    let err = fails(&["train", "--resume", s(&out), "-q"]);
    assert!(
        err.contains("mymap.toml: the map file changed since the run started"),
        "{err}"
    );
    assert_eq!(err.matches("sha256").count(), 1, "{err}");
    assert!(err.contains(" then, ") && err.contains(" now)"), "{err}");
}

#[test]
fn an_output_onto_an_input_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let img = dir.path().join("cat.png");
    image::RgbImage::from_fn(64, 48, |x, y| {
        image::Rgb([(x * 4) as u8, (y * 5) as u8, 90])
    })
    .save(&img)
    .unwrap();
    let before = std::fs::read(&img).unwrap();
    for flag in ["--overlay", "--out"] {
        let o = glance(&["saliency", s(&img), flag, s(&img)]);
        assert_eq!(o.status.code(), Some(2));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(flag) && err.contains("input"), "{err}");
    }
    assert_eq!(
        std::fs::read(&img).unwrap(),
        before,
        "the photo is untouched"
    );
}

#[test]
fn sweep_points_whose_values_print_the_same_keep_both_runs() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name);
    // Two map files whose paths print the same in a folder name, and differ.
    std::fs::create_dir_all(p("m1")).unwrap();
    let c = std::fs::read_to_string(repo("maps/c.toml")).unwrap();
    std::fs::write(p("m1/a.toml"), &c).unwrap();
    std::fs::write(p("m1_a.toml"), format!("{c}\n# the second map\n")).unwrap();
    let grid = p("grid.toml");
    std::fs::write(
        &grid,
        format!(
            "seeds = 1\n[base]\nepisodes = 8\neval_episodes = 2\n[grid]\nalpha = [0.3, 0.3]\nmap = [{:?}, {:?}]\n",
            s(&p("m1/a.toml")),
            s(&p("m1_a.toml"))
        ),
    )
    .unwrap();
    let out = p("sweep");
    ok(&["sweep", s(&grid), "--out", s(&out), "-q"]);
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.file_type().unwrap().is_dir() && e.file_name() != ".glance")
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let slug = s(&p("m1_a.toml")).replace('/', "_");
    let want: Vec<String> = (0..4)
        .map(|i| format!("{i:03}-alpha=0.3_map={slug}"))
        .collect();
    assert_eq!(names, want, "four points, four folders");
    // Each run is kept, on its own map.
    for (i, name) in names.iter().enumerate() {
        let run = out.join(name).join("seed-001");
        assert!(run.join("qtable.json").exists(), "{name}");
        let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
        let map = if i % 2 == 0 { "m1/a.toml" } else { "m1_a.toml" };
        assert!(
            config.contains(&format!("{:?}", s(&p(map)))),
            "{name}: {config}"
        );
    }
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert_eq!(summary.lines().count(), 5, "{summary}");
    let tidy = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    assert_eq!(
        tidy.lines().count(),
        1 + 4 * 8,
        "one row per run and episode"
    );
    // --resume finds every run where the sweep put it: nothing to run again.
    let before = common::files(&out);
    ok(&["sweep", "--resume", s(&out), "-q"]);
    assert_eq!(common::files(&out), before);
}

#[test]
fn a_sweep_folder_named_the_old_way_is_not_resumed_beside_new_names() {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("grid.toml");
    std::fs::write(
        &grid,
        "seeds = 1\n[base]\nepisodes = 5\neval_episodes = 1\n[grid]\nalpha = [0.1, 0.5]\n",
    )
    .unwrap();
    let out = dir.path().join("sweep");
    let o = glance(&["sweep", s(&grid), "--out", s(&out), "-q"]);
    assert!(o.status.success());
    // As an older glance named the first point's folder.
    std::fs::rename(out.join("000-alpha=0.1"), out.join("alpha-0.1")).unwrap();
    let csv = std::fs::read(out.join("sweep.csv")).unwrap();
    let err = fails(&["sweep", "--resume", s(&out), "-q"]);
    assert!(
        err.contains("alpha-0.1") && err.contains("Rename it 000-alpha=0.1"),
        "{err}"
    );
    assert!(!out.join("000-alpha=0.1").exists(), "nothing run beside it");
    std::fs::rename(out.join("alpha-0.1"), out.join("000-alpha=0.1")).unwrap();
    ok(&["sweep", "--resume", s(&out), "-q"]);
    assert_eq!(std::fs::read(out.join("sweep.csv")).unwrap(), csv);
}
