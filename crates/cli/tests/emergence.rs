//! `glance experiment emergence` (issue 12, item 5): a tiny grid through the
//! command writes its CSV files with the documented columns, its summary's
//! fractions are those of its per-seed rows, its values are the solver's exact
//! evaluation, bad axes are refused by flag, and a grid stopped half-way
//! resumes to the files of an uninterrupted one, byte for byte.

mod common;

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use common::{fails, files, ok, s};
use glance_lab::emergence::{self, Settings};
use glance_lab::experiment;
use glance_lab::pool::Ended;

fn read(dir: &Path, f: &str) -> String {
    std::fs::read_to_string(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"))
}

/// A CSV file as its header and rows of named fields.
fn table(text: &str) -> (Vec<String>, Vec<BTreeMap<String, String>>) {
    let mut lines = text.lines();
    let head: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| {
            let fields: Vec<&str> = l.split(',').collect();
            assert_eq!(fields.len(), head.len(), "{l}");
            head.iter()
                .cloned()
                .zip(fields.iter().map(|f| f.to_string()))
                .collect()
        })
        .collect();
    (head, rows)
}

fn num(row: &BTreeMap<String, String>, k: &str) -> f64 {
    row.get(k)
        .unwrap_or_else(|| panic!("no column {k}"))
        .parse()
        .unwrap_or_else(|_| panic!("{k} = {:?}", row[k]))
}

#[test]
fn a_tiny_grid_writes_its_rows_and_its_summary_agrees_with_them() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("e");
    let printed = ok(&[
        "experiment",
        "emergence",
        "--learners",
        "q-learning,dyna-q",
        "--alphas",
        "0.1,1/n^0.8",
        "--episodes",
        "40,80",
        "--stop-rewards",
        "-0.5,-0.2",
        "--seeds",
        "3",
        "--set",
        "eval_episodes=5",
        "--set",
        "planning_steps=2",
        "--jobs",
        "2",
        "--out",
        s(&out),
        "-q",
    ]);
    assert!(printed.contains("Issue 12's item 6 target"), "{printed}");
    let (head, rows) = table(&read(&out, "emergence.csv"));
    for col in [
        "learner",
        "alpha",
        "episodes",
        "stop_reward",
        "seed",
        "rule1_motor",
        "rule1_attention",
        "rule1_solver",
        "rule1_decided",
        "rule2_attention",
        "rule2_decided",
        "rule3_attention",
        "rule4-5_attention",
        "eval_red_lights",
        "eval_reward",
        "exact_discounted",
        "memoryless_discounted",
        "fraction_of_memoryless",
    ] {
        assert!(head.iter().any(|h| h == col), "no column {col}: {head:?}");
    }
    assert!(!head.iter().any(|h| h == "light_flip_p"), "{head:?}");
    // 2 learners × 2 step sizes × 2 budgets × 2 stop rewards × 3 seeds.
    assert_eq!(rows.len(), 48);
    assert_eq!(rows[0]["learner"], "q-learning");
    assert_eq!(rows[0]["alpha"], "0.1");
    assert!(rows.iter().any(|r| r["alpha"] == "1/n^0.8"));
    for r in &rows {
        // Decision statistics are on by default: every rule state says decided or not.
        assert!(["0", "1"].contains(&r["rule1_decided"].as_str()), "{r:?}");
        let f = num(r, "exact_discounted") / num(r, "memoryless_discounted");
        assert!((f - num(r, "fraction_of_memoryless")).abs() < 1e-12);
        // The seeds' runs are in their folders, with their decision statistics.
        let dir = out
            .join("runs")
            .join(&r["learner"])
            .join(format!("alpha={}", r["alpha"].replace("1/n^", "per-pair-")))
            .join(format!("episodes={}", r["episodes"]))
            .join(format!("stop_reward={}", r["stop_reward"]))
            .join(format!("seed-{:03}", r["seed"].parse::<u64>().unwrap()));
        assert!(dir.join("qtable.json").exists(), "{}", dir.display());
    }
    // The solver was run once per stop reward: the same memoryless value on
    // every row of a setting, different between the two settings.
    let memo: BTreeMap<String, Vec<String>> = rows.iter().fold(BTreeMap::new(), |mut m, r| {
        m.entry(r["stop_reward"].clone())
            .or_default()
            .push(r["memoryless_discounted"].clone());
        m
    });
    assert_eq!(memo.len(), 2);
    for v in memo.values() {
        assert!(v.iter().all(|x| *x == v[0]));
    }
    assert_ne!(memo["-0.5"][0], memo["-0.2"][0]);
    let (solver_head, solver_rows) = table(&read(&out, "solver.csv"));
    assert_eq!(solver_rows.len(), 2);
    assert!(solver_head.contains(&"memoryless_rule1".to_string()));
    assert_eq!(
        solver_rows[0]["memoryless_discounted"],
        memo[&solver_rows[0]["stop_reward"]][0]
    );

    // summary.csv: per cell, the fractions of its seeds' rows.
    let (_, cells) = table(&read(&out, "summary.csv"));
    assert_eq!(cells.len(), 16);
    let key = |r: &BTreeMap<String, String>| {
        (
            r["learner"].clone(),
            r["alpha"].clone(),
            r["episodes"].clone(),
            r["stop_reward"].clone(),
        )
    };
    for c in &cells {
        let mine: Vec<&BTreeMap<String, String>> =
            rows.iter().filter(|r| key(r) == key(c)).collect();
        assert_eq!(mine.len(), 3);
        assert_eq!(num(c, "seeds"), 3.0);
        let frac = |col: &str| mine.iter().map(|r| num(r, col)).sum::<f64>() / 3.0;
        for col in [
            "rule1_attention",
            "rule1_motor",
            "rule2_attention",
            "rule2_solver",
            "rule3_decided",
            "all_rules_solver_decided",
            "no_red_light",
            "reaches_95",
        ] {
            assert!(
                (num(c, col) - frac(col)).abs() < 1e-12,
                "{col}: {} against {}",
                num(c, col),
                frac(col)
            );
        }
        let no_red = mine
            .iter()
            .filter(|r| num(r, "eval_red_lights") == 0.0)
            .count();
        assert!((num(c, "no_red_light") - no_red as f64 / 3.0).abs() < 1e-12);
        let mean = frac("fraction_of_memoryless");
        assert!((num(c, "fraction_of_memoryless_mean") - mean).abs() < 1e-9);
    }
    for f in [
        "heatmap-rule1.png",
        "heatmap-rule1.svg",
        "heatmap-rule2.png",
        "heatmap-value.png",
        "report.md",
        "report.html",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    let report = read(&out, "report.md");
    assert!(report.starts_with("# Emergence"), "{report}");
    assert!(report.contains("![fraction of seeds whose greedy 0001019 attends FR"));
    let page = read(&out, "report.html");
    assert!(
        page.contains("heatmap-rule2"),
        "the page shows the heat maps"
    );
}

#[test]
fn emergence_refuses_bad_axes_naming_the_flag() {
    let tmp = tempfile::tempdir().unwrap();
    let run = |extra: &[&str]| {
        let mut a = vec!["experiment", "emergence", "--out", s(tmp.path()), "-q"];
        a.extend_from_slice(extra);
        fails(&a)
    };
    let e = run(&["--alphas", "0.1,2"]);
    assert!(e.contains("--alphas: `2` is not a step size"), "{e}");
    let e = run(&["--learners", "q-learning,td-zero"]);
    assert!(
        e.contains("--learners: unknown learner `td-zero`") && e.contains("monte-carlo"),
        "{e}"
    );
    let e = run(&["--episodes", "0"]);
    assert!(e.contains("--episodes: 0"), "{e}");
    let e = run(&["--light-flip-ps", "0.1,1.5"]);
    assert!(e.contains("--light-flip-ps: 1.5 is outside [0, 1]"), "{e}");
    let e = run(&["--set", "critic=rules"]);
    assert!(e.contains("critic = \"rules\""), "{e}");
    let e = run(&["--set", "map=e"]);
    assert!(e.contains("map e has road users"), "{e}");
    // Nothing was written for a refused grid.
    assert!(!tmp.path().join("emergence.csv").exists());
}

fn finish(e: &emergence::Emergence) {
    e.write().unwrap();
    glance_report::experiments::emergence::write(e).unwrap();
    glance_report::html::write(&e.options.out, e.first_run().as_deref()).unwrap();
}

#[test]
fn a_grid_stopped_half_way_resumes_to_the_same_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let settings = Settings {
        learners: vec!["q-learning".into(), "prioritized-sweeping".into()],
        alphas: vec!["0.3".into(), "0.03".into()],
        episodes: vec![30, 60],
        ..Settings::default()
    };
    let base = glance_core::config::Config {
        eval_episodes: 4,
        planning_steps: 2,
        ..emergence::defaults()
    };
    let start = |out: &Path| {
        std::fs::create_dir_all(out).unwrap();
        experiment::start(
            "emergence",
            base.clone(),
            2,
            out.to_path_buf(),
            Some(2),
            &settings,
        )
        .unwrap()
    };
    let (cut, whole) = (tmp.path().join("cut"), tmp.path().join("whole"));
    let plan = settings.plan(&base).unwrap();
    let total = plan.total_episodes(2);
    assert_eq!(total, 2 * 2 * 90 * 2);
    let stop = AtomicBool::new(false);
    let count = AtomicU64::new(0);
    let half = |n: u64| {
        if count.fetch_add(n, Ordering::SeqCst) + n >= total / 2 {
            stop.store(true, Ordering::SeqCst);
        }
    };
    match emergence::emergence(start(&cut), plan.clone(), &stop, &half).unwrap() {
        Ended::Interrupted { finished, total } => {
            assert!(finished > 0 && finished < total, "{finished} of {total}")
        }
        Ended::Done(_) => panic!("it was asked to stop"),
    }
    assert!(!cut.join("emergence.csv").exists());
    let (options, resumed_settings) =
        experiment::resume::<Settings>("emergence", &cut, Some(2)).unwrap();
    assert_eq!(resumed_settings, settings);
    let never = AtomicBool::new(false);
    let Ended::Done(resumed) = emergence::emergence(
        options,
        resumed_settings.plan(&base).unwrap(),
        &never,
        &|_| {},
    )
    .unwrap() else {
        panic!("resuming finishes");
    };
    finish(&resumed);
    let Ended::Done(straight) = emergence::emergence(start(&whole), plan, &never, &|_| {}).unwrap()
    else {
        panic!("an uninterrupted grid finishes");
    };
    finish(&straight);
    let (a, b) = (files(&cut), files(&whole));
    assert_eq!(
        a.iter().map(|(p, _)| p).collect::<Vec<_>>(),
        b.iter().map(|(p, _)| p).collect::<Vec<_>>()
    );
    for ((p, x), (_, y)) in a.iter().zip(&b) {
        assert!(x == y, "{} differs after the resume", p.display());
    }
}
