//! What the command says when a newcomer gets something wrong, or when a
//! result means less than it seems (issue 13, item 6): each message is checked.

mod common;

use std::path::Path;
use std::process::{Command, Output};

use common::{fails, glance, ok, s};

/// Run `glance` in `dir` (for commands that write their default folders).
fn glance_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_glance"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

const TINY: [&str; 6] = [
    "--episodes",
    "5",
    "--steps",
    "20",
    "--set",
    "eval_episodes=2",
];

#[test]
fn quiet_hides_the_bar_and_status_but_still_prints_the_results() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let printed = ok(&[&["train"][..], &TINY, &["--out", s(&out), "-q"]].concat());
    assert!(printed.contains("Table 2 rows matched:"), "{printed}");
    assert!(printed.contains("wrote "), "{printed}");
    // Help is wrapped at the terminal's width: compare with single spaces.
    let help = one_line(&ok(&["train", "--help"]));
    assert!(help.contains("results still print"), "{help}");
}

#[test]
fn each_subcommand_names_only_its_own_defaults() {
    for (args, own, others) in [
        (
            &["experiment", "transfer", "--help"][..],
            "glance-experiments/transfer",
            &[
                "glance-reproduce",
                "per critic",
                "glance-experiments/NAME",
                "each command",
            ][..],
        ),
        (
            &["experiment", "learners", "--help"],
            "glance-experiments/learners",
            &["glance-reproduce", "per critic"],
        ),
        (
            &["experiment", "bottleneck", "--help"],
            "glance-experiments/bottleneck",
            &["glance-reproduce", "per critic"],
        ),
        (
            &["experiment", "road-users", "--help"],
            "glance-experiments/road-users",
            &["glance-reproduce", "per critic", "each command"],
        ),
        (
            &["experiment", "emergence", "--help"],
            "glance-experiments/emergence",
            &[
                "glance-reproduce",
                "per arm",
                "each command",
                "base-episodes",
            ],
        ),
        (
            &["reproduce", "--help"],
            "[default: glance-reproduce]",
            &["glance-experiments"],
        ),
    ] {
        let help = one_line(&ok(args));
        assert!(help.contains(own), "{args:?}: {help}");
        for other in others {
            assert!(!help.contains(other), "{args:?} names {other}: {help}");
        }
    }
}

#[test]
fn rules_says_when_a_folder_is_missing_or_holds_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let missing = tmp.path().join("nowhere");
    let e = fails(&["rules", s(&missing)]);
    assert!(e.contains("nowhere: no such folder"), "{e}");
    let e = fails(&["aliasing", s(&missing)]);
    assert!(e.contains("no such folder"), "{e}");

    let repro = tmp.path().join("repro");
    ok(&[
        "reproduce",
        "--episodes",
        "5",
        "--seeds",
        "1",
        "--set",
        "eval_episodes=2",
        "--out",
        s(&repro),
        "-q",
    ]);
    let e = fails(&["rules", s(&repro)]);
    let try_this = repro.join("rules").join("seed-001");
    assert!(
        e.contains(&format!(
            "this folder holds runs, not one run: try {}",
            try_this.display()
        )),
        "{e}"
    );
    // The suggestion works.
    ok(&["rules", s(&try_this)]);
}

#[test]
fn a_finished_run_is_not_offered_a_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let args = [&["train"][..], &TINY, &["--out", s(&out), "-q"]].concat();
    ok(&args);
    let e = fails(&args);
    assert!(
        e.contains("already holds results of a finished run") && e.contains("--force"),
        "{e}"
    );
    assert!(
        !e.contains("--resume"),
        "a finished run offered --resume: {e}"
    );
    let e = fails(&["train", "--resume", s(&out)]);
    assert!(
        e.contains("the run there is finished") && e.contains("--force"),
        "{e}"
    );
    ok(&[&args[..], &["--force"]].concat());

    let exp = tmp.path().join("exp");
    let args = [
        "experiment",
        "transfer",
        "--maps",
        "a,b",
        "--episodes",
        "3",
        "--seeds",
        "1",
        "--set",
        "eval_episodes=1",
        "--out",
        s(&exp),
        "-q",
    ];
    ok(&args);
    let e = fails(&args);
    assert!(
        e.contains("finished experiment") && e.contains("--force"),
        "{e}"
    );
    assert!(!e.contains("--resume"), "{e}");
}

#[test]
fn training_warns_when_the_agent_never_entered_a_signalised_intersection() {
    let tmp = tempfile::tempdir().unwrap();
    // One-step evaluation episodes: the agent rarely reaches a light.
    let out = tmp.path().join("short");
    let run = glance(&[
        "train",
        "--map",
        "a",
        "--episodes",
        "5",
        "--steps",
        "1",
        "--set",
        "eval_episodes=1",
        "--out",
        s(&out),
    ]);
    assert!(run.status.success());
    let evaluation = std::fs::read_to_string(out.join("evaluation.csv")).unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    let entries: u64 = evaluation
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .next_back()
        .unwrap()
        .parse()
        .unwrap();
    assert_eq!(entries, 0, "the test's run entered a light: {evaluation}");
    assert!(
        stderr.contains("never entered a signalised intersection"),
        "{stderr}"
    );
    // The paper's run meets lights, and is not warned about.
    let out = tmp.path().join("paper");
    let run = glance(&["train", "--episodes", "300", "--out", s(&out), "-q"]);
    assert!(run.status.success());
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!stderr.contains("never entered"), "{stderr}");
}

#[test]
fn visual_and_symbolic_runs_have_distinct_default_folders() {
    let tmp = tempfile::tempdir().unwrap();
    let args = [
        "train",
        "--map",
        "a",
        "--episodes",
        "2",
        "--steps",
        "10",
        "--set",
        "eval_episodes=1",
        "--set",
        "train_images=40",
        "-q",
    ];
    let symbolic = glance_in(tmp.path(), &args);
    assert!(
        symbolic.status.success(),
        "{}",
        String::from_utf8_lossy(&symbolic.stderr)
    );
    let visual = glance_in(tmp.path(), &[&args[..], &["--world", "visual"]].concat());
    assert!(
        visual.status.success(),
        "{}",
        String::from_utf8_lossy(&visual.stderr)
    );
    assert!(
        tmp.path()
            .join("glance-runs/a-rules-seed1/qtable.json")
            .exists()
    );
    assert!(
        tmp.path()
            .join("glance-runs/a-rules-visual-seed1/vision.md")
            .exists()
    );
}

#[test]
fn terminal_tables_fit_100_columns() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("learners");
    let printed = ok(&[
        "experiment",
        "learners",
        "--episodes",
        "5",
        "--seeds",
        "1",
        "--set",
        "eval_episodes=1",
        "--out",
        s(&out),
        "-q",
    ]);
    for line in printed.lines() {
        assert!(
            line.chars().count() <= 100,
            "{} columns: {line}",
            line.chars().count()
        );
    }
    assert!(printed.contains("expected-sarsa"), "{printed}");
}

/// `text` with every run of white space one space (help wraps with the terminal).
fn one_line(text: &str) -> String {
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}
