//! `glance experiment road-users` (issue #15) through the command: its files,
//! a report that leads with the answer, the same CSV files on one thread and
//! on two, and a resume that reads the finished runs back to the same tables.

mod common;

use common::{fails, ok, s};

fn read(dir: &std::path::Path, f: &str) -> String {
    std::fs::read_to_string(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"))
}

#[test]
fn road_users_writes_its_tables_leads_with_the_answer_and_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let (one, two) = (tmp.path().join("one"), tmp.path().join("two"));
    for (dir, jobs) in [(&one, "1"), (&two, "2")] {
        ok(&[
            "experiment",
            "road-users",
            "--episodes",
            "150",
            "--seeds",
            "2",
            "--jobs",
            jobs,
            "--out",
            s(dir),
            "-q",
        ]);
    }
    for f in ["road-users.csv", "runs.csv", "looks.csv", "curves.csv"] {
        assert_eq!(
            read(&one, f),
            read(&two, f),
            "{f}: one thread and two differ"
        );
    }
    let table = read(&one, "road-users.csv");
    let arms: Vec<&str> = table
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(
        arms,
        [
            "learned-k1",
            "learned-k2",
            "learned-k3",
            "always-N",
            "random",
            "fixed-FR",
            "oracle"
        ]
    );
    // Every run on map e keeps its collisions and where it looked.
    let metrics = read(&one, "learned-k1/seed-001/metrics.csv");
    assert!(metrics.lines().next().unwrap().ends_with(",collisions"));
    assert!(read(&one, "oracle/seed-002/evaluation.csv").contains(",collisions\n"));
    assert!(one.join("always-N/seed-001/looks.csv").exists());
    let report = read(&one, "report.md");
    let mut paragraphs = report.split("\n\n");
    assert!(paragraphs.next().unwrap().starts_with("# Road users"));
    assert!(
        paragraphs
            .next()
            .unwrap()
            .starts_with("**Does one attended cell force a trade-off"),
        "{report}"
    );
    assert!(one.join("curves.png").exists());
    // Resumed, the finished runs are read back: the same tables.
    ok(&["experiment", "road-users", "--resume", s(&one), "-q"]);
    for f in ["road-users.csv", "runs.csv", "looks.csv", "curves.csv"] {
        assert_eq!(
            read(&one, f),
            read(&two, f),
            "{f}: the resumed tables differ"
        );
    }
}

#[test]
fn road_users_refuses_a_map_without_road_users() {
    let tmp = tempfile::tempdir().unwrap();
    let e = fails(&[
        "experiment",
        "road-users",
        "--set",
        "map=c",
        "--out",
        s(tmp.path()),
        "-q",
    ]);
    assert!(e.contains("map c: has no road users"), "{e}");
}
