//! Smoke tests of every subcommand, with tiny budgets.

mod common;
use common::{fails, files, ok, repo, s};

#[test]
fn maps_lists_the_four_builtins() {
    let out = ok(&["maps"]);
    for name in ["a ", "b ", "c ", "d "] {
        assert!(out.lines().any(|l| l.starts_with(name)), "{out}");
    }
}

#[test]
fn map_show_draws_text_and_png() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("c.png");
    let out = ok(&["map", "show", "c", "--png", s(&png)]);
    assert!(
        out.contains("2 cross(es), 2 three-way(s), 8 turn(s), 8 traffic light(s)"),
        "{out}"
    );
    assert!(
        out.contains("##.##↑.←#↑.←##.##") || out.contains('↑'),
        "{out}"
    );
    let img = image::open(&png).unwrap();
    let t = glance_core::mapview::FRAME_TILE;
    assert_eq!((img.width(), img.height()), (17 * t, 11 * t));
}

#[test]
fn map_check_accepts_the_shipped_files_and_refuses_a_bad_one() {
    for name in ["a", "b", "c", "d"] {
        let out = ok(&["map", "check", s(&repo(&format!("maps/{name}.toml")))]);
        assert!(out.contains(": ok."), "{out}");
    }
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        "name = \"b\"\ndescription = \"d\"\ngrid = \"\"\"\n####\n#..#\n####\n\"\"\"\n",
    )
    .unwrap();
    let err = fails(&["map", "check", s(&bad)]);
    assert!(
        err.contains(&format!("{}:5:2: dead end", bad.display())),
        "{err}"
    );
    let err = fails(&["map", "show", "nowhere.toml"]);
    assert!(
        err.contains(
            "map \"nowhere.toml\" is neither a built-in map (a, b, c, d, e) nor a readable file"
        ),
        "{err}"
    );
}

#[test]
fn config_prints_every_key() {
    let out = ok(&["config"]);
    for key in [
        "alpha = 0.3",
        "gamma = 0.9",
        "map = \"c\"",
        "red_light_reward = -10.0",
        "epsilon_decay = 0.8",
    ] {
        assert!(out.contains(key), "{key} missing from\n{out}");
    }
}

#[test]
fn train_then_rules() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let text = ok(&[
        "train",
        "--episodes",
        "30",
        "--steps",
        "50",
        "--seed",
        "3",
        "--out",
        s(&out),
        "-q",
    ]);
    // --quiet hides the progress bar and status lines; the results still print.
    assert!(
        text.contains("Table 2 rows matched:") && text.contains("wrote "),
        "--quiet prints the results: {text}"
    );
    for f in [
        "config.toml",
        "metrics.csv",
        "qtable.json",
        "rules.md",
        "curve.png",
        "curve.svg",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let metrics = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
    assert_eq!(metrics.lines().count(), 31);
    assert!(metrics.starts_with(
        "episode,avg_reward,avg_reward_ma50,total_reward,off_road,red_lights,signal_entries,att_FL"
    ));
    let config = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(
        config.contains("episodes = 30") && config.contains("light_flip_p = 0.1"),
        "{config}"
    );

    let aliasing = ok(&["aliasing", s(&out), "--episodes", "5"]);
    assert!(
        aliasing.contains("aliased states in 5 greedy episodes"),
        "{aliasing}"
    );
    assert!(out.join("aliasing.csv").exists());
    let rules = ok(&["rules", s(&out)]);
    assert!(
        rules.contains(
            "| State | Action | Attention | Q-value | Margin | Decided | Visits | Table 2 |"
        ),
        "{rules}"
    );
    // Trained without decision statistics: the table cannot say, and says so.
    assert!(rules.contains("decision_stats = true"), "{rules}");
    assert!(rules.contains("Table 2 rows matched:"), "{rules}");

    // An existing run is not overwritten without --force.
    let err = fails(&["train", "--episodes", "5", "--out", s(&out), "-q"]);
    assert!(
        err.contains("already holds results") && err.contains("--force"),
        "{err}"
    );
    ok(&[
        "train",
        "--episodes",
        "5",
        "--out",
        s(&out),
        "-q",
        "--force",
    ]);
    assert_eq!(
        std::fs::read_to_string(out.join("metrics.csv"))
            .unwrap()
            .lines()
            .count(),
        6
    );
}

#[test]
fn train_reads_a_config_file_and_flags_override_it() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("run.toml");
    std::fs::write(
        &cfg,
        "map = \"a\"\ncritic = \"traffic\"\nepisodes = 7\nalpha = 0.5\n",
    )
    .unwrap();
    let out = dir.path().join("run");
    ok(&[
        "train",
        "--config",
        s(&cfg),
        "--episodes",
        "9",
        "--set",
        "gamma=0.8",
        "--out",
        s(&out),
        "-q",
    ]);
    let written = std::fs::read_to_string(out.join("config.toml")).unwrap();
    for line in [
        "map = \"a\"",
        "critic = \"traffic\"",
        "episodes = 9",
        "alpha = 0.5",
        "gamma = 0.8",
    ] {
        assert!(written.contains(line), "{line} missing from\n{written}");
    }
    std::fs::write(&cfg, "alpha = 0.3\nalfa = 0.2\n").unwrap();
    let err = fails(&["train", "--config", s(&cfg), "-q"]);
    assert!(
        err.contains(&format!("{}:2:1: unknown key `alfa`", cfg.display())),
        "{err}"
    );
    let err = fails(&["train", "--set", "gamma=1.0", "-q", "--out", s(&out)]);
    assert!(err.contains("gamma = 1 is outside [0, 1)"), "{err}");
    let err = fails(&["train", "--episodes", "0", "-q", "--out", s(&out)]);
    assert!(err.contains("episodes = 0"), "{err}");
    let err = fails(&[
        "train",
        "--set",
        "rules=missing.toml",
        "-q",
        "--out",
        s(&out),
    ]);
    assert!(
        err.contains("missing.toml: cannot read the rules file"),
        "{err}"
    );
}

#[test]
fn reproduce_writes_its_report() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("repro");
    let text = ok(&[
        "reproduce",
        "--episodes",
        "40",
        "--seeds",
        "2",
        "--out",
        s(&out),
        "-q",
    ]);
    assert!(text.contains("rules critic, map c, 2 seeds"), "{text}");
    assert!(text.contains("traffic critic, map c, 2 seeds"), "{text}");
    for f in [
        "report.md",
        "report.html",
        "table2.csv",
        "runs.csv",
        "curves.csv",
        "curves.png",
        "curves.svg",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    assert!(out.join("rules/seed-001/qtable.json").exists());
    assert!(out.join("traffic/seed-002/metrics.csv").exists());
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        html.contains("<svg") && html.contains("Table 2"),
        "the page inlines its curves"
    );
    let err = fails(&[
        "reproduce",
        "--episodes",
        "5",
        "--seeds",
        "1",
        "--out",
        s(&out),
        "-q",
    ]);
    assert!(err.contains("already holds results"), "{err}");
}

#[test]
fn experiments_run_and_resume() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("learners");
    let text = ok(&[
        "experiment",
        "learners",
        "--episodes",
        "20",
        "--seeds",
        "2",
        "--out",
        s(&out),
        "-q",
    ]);
    for name in [
        "q-learning",
        "sarsa",
        "expected-sarsa",
        "double-q",
        "q-lambda",
    ] {
        assert!(text.contains(name), "{name} missing from\n{text}");
    }
    for f in [
        "learners.csv",
        "report.md",
        "report.html",
        "curves.png",
        "experiment.toml",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    assert!(out.join("double-q-traffic/seed-002/qtable.json").exists());
    // Everything is finished: resuming reads it all back and writes the same table.
    let before = std::fs::read_to_string(out.join("learners.csv")).unwrap();
    ok(&["experiment", "learners", "--resume", s(&out), "-q"]);
    assert_eq!(
        std::fs::read_to_string(out.join("learners.csv")).unwrap(),
        before
    );
    let err = fails(&["experiment", "transfer", "--resume", s(&out), "-q"]);
    assert!(
        err.contains("was made by `glance experiment learners`")
            && err.contains("not by `glance experiment transfer`"),
        "{err}"
    );

    let out = dir.path().join("transfer");
    let text = ok(&[
        "experiment",
        "transfer",
        "--maps",
        "a,b",
        "--episodes",
        "20",
        "--seeds",
        "2",
        "--out",
        s(&out),
        "-q",
    ]);
    assert!(text.contains("jump-start"), "{text}");
    assert!(out.join("transfer.csv").exists() && out.join("scratch/seed-002/metrics.csv").exists());
    let err = fails(&[
        "experiment",
        "transfer",
        "--maps",
        "a,nowhere",
        "--out",
        s(&dir.path().join("t2")),
        "-q",
    ]);
    assert!(err.contains("--maps") && err.contains("nowhere"), "{err}");
}

#[test]
fn sweep_runs_a_grid_and_refuses_a_bad_file() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("grid.toml");
    std::fs::write(
        &file,
        "seeds = 2\n[base]\nepisodes = 20\n[grid]\ngamma = [0.5, 0.9]\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let text = ok(&["sweep", s(&file), "--out", s(&out), "-q"]);
    assert!(
        text.contains("gamma") && text.contains("0.5") && text.contains("0.9"),
        "{text}"
    );
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 2 * 20);
    assert!(
        out.join("summary.csv").exists() && out.join("000-gamma=0.5/seed-002/qtable.json").exists()
    );
    ok(&["sweep", "--resume", s(&out), "-q"]);
    assert_eq!(std::fs::read_to_string(out.join("sweep.csv")).unwrap(), csv);
    std::fs::write(&file, "[grid]\ngamma = [1.5]\n").unwrap();
    let err = fails(&["sweep", s(&file), "--out", s(&dir.path().join("o2")), "-q"]);
    assert!(err.contains("gamma = 1.5 is outside [0, 1)"), "{err}");
}

#[test]
fn sweep_shards_merged_give_the_files_of_the_unsharded_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name);
    std::fs::write(
        p("grid.toml"),
        "seeds = 3\n[base]\nepisodes = 15\neval_episodes = 2\n[grid]\nalpha = [0.1, 0.5]\ncritic = [\"rules\", \"traffic\"]\n",
    )
    .unwrap();
    let file = p("grid.toml");
    ok(&["sweep", s(&file), "--out", s(&p("whole")), "-q"]);
    // Three shards of 12 runs: every third run each, in point-then-seed order.
    for i in 1..=3 {
        let shard = format!("{i}/3");
        let text = ok(&[
            "sweep",
            s(&file),
            "--shard",
            &shard,
            "--out",
            s(&p(&format!("s{i}"))),
            "-q",
        ]);
        assert!(
            text.contains(&format!("shard {i}/3: 4 runs finished")),
            "{text}"
        );
    }
    assert!(p("s1/000-alpha=0.1_critic=rules/seed-001/qtable.json").exists());
    assert!(!p("s1/000-alpha=0.1_critic=rules/seed-002").exists());
    assert!(p("s2/000-alpha=0.1_critic=rules/seed-002/qtable.json").exists());
    let before = files(&p("s2"));
    let (s1, s2, s3, merged) = (p("s1"), p("s2"), p("s3"), p("merged"));
    // In any order.
    ok(&[
        "sweep",
        "--merge",
        s(&s3),
        s(&s1),
        s(&s2),
        "--out",
        s(&merged),
        "-q",
    ]);
    for f in ["sweep.csv", "summary.csv", "sweep.toml"] {
        assert_eq!(
            std::fs::read(p("whole").join(f)).unwrap(),
            std::fs::read(p("merged").join(f)).unwrap(),
            "{f}"
        );
    }
    assert_eq!(files(&p("s2")), before, "a shard's folder is only read");

    // What cannot be merged is refused before anything is written.
    let merge_fails = |shards: &[&str]| {
        let (dirs, out): (Vec<_>, _) = (shards.iter().map(|d| p(d)).collect(), p("m2"));
        let mut args = vec!["sweep", "--merge"];
        args.extend(dirs.iter().map(|d| s(d)));
        args.extend(["--out", s(&out)]);
        fails(&args)
    };
    let err = merge_fails(&["s1", "s2"]);
    assert!(err.contains("shard 3/3 is missing"), "{err}");
    let err = merge_fails(&["s1", "s1", "s2"]);
    assert!(err.contains("shard 1/3 is given twice"), "{err}");
    let err = merge_fails(&["whole"]);
    assert!(err.contains("not a shard (no shard.txt)"), "{err}");
    std::fs::remove_file(p("s3/003-alpha=0.5_critic=traffic/seed-003/evaluation.csv")).unwrap();
    let err = merge_fails(&["s1", "s2", "s3"]);
    assert!(
        err.contains("is not finished; finish the shard with glance sweep --resume"),
        "{err}"
    );
    assert!(!p("m2").exists());
    // Resuming a shard finishes just its runs; then the merge goes through.
    let text = ok(&["sweep", "--resume", s(&p("s3")), "-q"]);
    assert!(text.contains("shard 3/3: 4 runs finished"), "{text}");
    ok(&[
        "sweep",
        "--merge",
        s(&p("s1")),
        s(&p("s2")),
        s(&p("s3")),
        "--out",
        s(&p("m2")),
        "-q",
    ]);
    assert_eq!(
        std::fs::read(p("whole/sweep.csv")).unwrap(),
        std::fs::read(p("m2/sweep.csv")).unwrap()
    );
    let err = fails(&["sweep", s(&file), "--shard", "4/3"]);
    assert!(err.contains("shard 4/3: I must be from 1 to N"), "{err}");
}

#[test]
fn learners_visual_adds_its_rows_refuses_bad_flags_and_changes_nothing_without_it() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad");
    for (flags, says) in [
        (&["--visual-seeds", "2"][..], "--visual"),
        (&["--visual-episodes", "2"][..], "--visual"),
        (&["--visual", "--visual-seeds", "0"][..], "--visual-seeds 0"),
        (
            &["--visual", "--visual-episodes", "0"][..],
            "--visual-episodes 0",
        ),
    ] {
        let mut args = vec!["experiment", "learners", "--out", s(&bad), "-q"];
        args.extend(flags);
        let err = fails(&args);
        assert!(err.contains(says), "{flags:?}: {err}");
        assert!(!bad.exists(), "{flags:?} wrote {}", bad.display());
    }
    let small = [
        "experiment",
        "learners",
        "--episodes",
        "20",
        "--seeds",
        "1",
        "--set",
        "eval_episodes=5",
        "-q",
    ];
    let (plain, visual) = (dir.path().join("plain"), dir.path().join("visual"));
    let mut args = small.to_vec();
    args.extend(["--out", s(&plain)]);
    let text = ok(&args);
    assert!(!text.contains("visual") && !text.contains("AOI"), "{text}");
    let mut args = small.to_vec();
    args.extend([
        "--out",
        s(&visual),
        "--visual",
        "--visual-seeds",
        "1",
        "--visual-episodes",
        "3",
    ]);
    let text = ok(&args);
    assert!(
        text.contains("visual-top-down") && text.contains("visual-bottom-up"),
        "{text}"
    );
    // The same files, and the visual arms' run folders (each a Q-table run
    // with what its attention did); the symbolic rows are those of the run
    // without --visual, with the two AOI columns empty; the visual rows follow.
    let names = |d: &std::path::Path| files(d).into_iter().map(|(p, _)| p).collect::<Vec<_>>();
    let (arms, others): (Vec<_>, Vec<_>) = names(&visual)
        .into_iter()
        .partition(|p| p.to_string_lossy().starts_with("visual-"));
    assert_eq!(names(&plain), others);
    let run_files = [
        "attention.csv",
        "config.toml",
        "curve.png",
        "curve.svg",
        "evaluation.csv",
        "metrics.csv",
        "qtable.json",
        "rules.md",
    ];
    let mut expected = Vec::new();
    for arm in ["visual-bottom-up", "visual-top-down"] {
        for critic in ["rules", "traffic"] {
            for f in run_files {
                expected.push(std::path::PathBuf::from(format!(
                    "{arm}-{critic}/seed-001/{f}"
                )));
            }
        }
    }
    assert_eq!(arms, expected);
    let read = |d: &std::path::Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    let (a, b) = (read(&plain, "learners.csv"), read(&visual, "learners.csv"));
    assert!(!a.contains("aoi_on_light"));
    let mut lines = b.lines();
    for line in a.lines() {
        let suffix = if line.starts_with("learner,") {
            ",aoi_on_light,looks_with_light"
        } else {
            ",,"
        };
        assert_eq!(lines.next(), Some(format!("{line}{suffix}").as_str()));
    }
    let rest: Vec<&str> = lines.collect();
    assert_eq!(rest.len(), 4, "{b}");
    assert!(rest[0].starts_with("visual-top-down,rules,1,"), "{b}");
    assert!(rest[3].starts_with("visual-bottom-up,traffic,1,"), "{b}");
    assert!(!read(&plain, "experiment.toml").contains("visual"));
    assert!(read(&visual, "experiment.toml").contains("visual_episodes = 3"));
    // A resumed run reads the visual arms back, to the same numbers.
    ok(&["experiment", "learners", "--resume", s(&visual), "-q"]);
    assert_eq!(read(&visual, "learners.csv"), b);
    let err = fails(&[
        "experiment",
        "learners",
        "--resume",
        s(&visual),
        "--visual",
        "-q",
    ]);
    assert!(
        err.contains("--visual") && err.contains("--resume"),
        "{err}"
    );
}

#[test]
fn solve_prints_the_three_values_as_json_evaluates_a_run_and_refuses_map_e() {
    let out = ok(&["solve", "--map", "a", "--critic", "traffic", "--json"]);
    let doc: serde_json::Value = serde_json::from_str(&out).unwrap();
    for key in ["full_information", "memoryless", "table2"] {
        for v in ["discounted", "reward_per_step"] {
            assert!(doc[key][v].is_f64(), "{key}.{v}: {out}");
        }
    }
    let (full, mem, t2) = (
        doc["full_information"]["discounted"].as_f64().unwrap(),
        doc["memoryless"]["discounted"].as_f64().unwrap(),
        doc["table2"]["discounted"].as_f64().unwrap(),
    );
    assert!(t2 <= mem + 1e-9 && mem <= full + 1e-9, "{out}");
    let policy = doc["memoryless"]["policy"].as_object().unwrap();
    assert!(
        policy.values().all(|a| a.as_str().unwrap().contains('+')),
        "{out}"
    );
    assert!(
        doc["table2"]["policy"].as_object().unwrap().len() > 3,
        "{out}"
    );

    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    ok(&[
        "train",
        "--map",
        "a",
        "--critic",
        "traffic",
        "--episodes",
        "30",
        "--out",
        s(&run),
        "-q",
    ]);
    let text = ok(&["solve", "--policy", s(&run)]);
    assert!(text.contains("the run's greedy policy"), "{text}");
    assert!(
        text.contains("of the best memoryless value found"),
        "{text}"
    );
    let doc: serde_json::Value =
        serde_json::from_str(&ok(&["solve", "--policy", s(&run), "--json"])).unwrap();
    assert!(doc["run"]["discounted"].as_f64().unwrap() <= mem + 1e-9);

    let err = fails(&["solve", "--map", "e", "--critic", "traffic"]);
    assert!(err.contains("map e has road users"), "{err}");
}

#[test]
fn solve_td_learner_reports_sarsa_and_monte_carlo_beside_q_learning() {
    let args = [
        "solve",
        "--map",
        "a",
        "--critic",
        "traffic",
        "--td-fixed-point",
        "--td-epsilon",
        "0.02",
        "--td-learner",
        "sarsa,mc",
    ];
    let text = ok(&args);
    assert!(
        text.contains("SARSA(0)'s fixed point over the seven-digit state, ε = 0.02"),
        "{text}"
    );
    assert!(
        text.contains(
            "Monte-Carlo control's (λ = 1) fixed point over the seven-digit state, ε = 0.02"
        ),
        "{text}"
    );
    assert!(!text.contains("Q-learning's fixed point"), "{text}");
    let mut json_args = args.to_vec();
    json_args.push("--json");
    let doc: serde_json::Value = serde_json::from_str(&ok(&json_args)).unwrap();
    assert!(doc.get("td_fixed_point").is_none());
    let mem = &doc["memoryless"];
    // On map a Monte Carlo's fixed point is the best memoryless policy
    // (docs/findings.md, 2026-12-24): it converges, to 100% of its value,
    // with the solver's action in every Table 2 state.
    let mc = &doc["mc_fixed_point"][0]["from_uniform"];
    assert_eq!(mc["end"], "converged", "{mc}");
    let fp = &mc["members"][0];
    assert!(
        (fp["fraction_of_memoryless"].as_f64().unwrap() - 1.0).abs() < 1e-9,
        "{fp}"
    );
    for k in ["0001019", "1010002", "1010003", "1011019"] {
        assert_eq!(fp["table2_states"][k]["greedy"], mem["policy"][k], "{k}");
    }
    let sarsa = doc["sarsa_fixed_point"].as_array().unwrap();
    assert_eq!(sarsa.len(), 1);
    assert!(sarsa[0]["under_memoryless"]["table2_states"]["1010003"]["margin"].is_number());
    let err = fails(&[
        "solve",
        "--map",
        "a",
        "--critic",
        "traffic",
        "--td-fixed-point",
        "--td-learner",
        "dq",
    ]);
    assert!(
        err.contains("--td-learner") && err.contains("sarsa"),
        "{err}"
    );
    let err = fails(&[
        "solve",
        "--map",
        "a",
        "--critic",
        "traffic",
        "--td-learner",
        "mc",
    ]);
    assert!(err.contains("--td-fixed-point"), "{err}");
}

#[test]
fn solve_td_fixed_point_reports_the_q_learning_fixed_point_and_checks_its_epsilon() {
    let args = [
        "solve",
        "--map",
        "a",
        "--critic",
        "traffic",
        "--td-fixed-point",
    ];
    let text = ok(&args);
    assert!(
        text.contains("Q-learning's fixed point over the seven-digit state, ε = 0.02"),
        "{text}"
    );
    assert!(text.contains("| 1010003 |"), "{text}");
    let mut json_args = args.to_vec();
    json_args.extend(["--td-epsilon", "0.1,1", "--json"]);
    let doc: serde_json::Value = serde_json::from_str(&ok(&json_args)).unwrap();
    let td = doc["td_fixed_point"].as_array().unwrap();
    assert_eq!(td.len(), 2);
    let mem = doc["memoryless"]["discounted"].as_f64().unwrap();
    for (t, eps) in td.iter().zip([0.1, 1.0]) {
        assert_eq!(t["epsilon"].as_f64(), Some(eps));
        let under = &t["under_memoryless"];
        assert!(under["discounted"].as_f64().unwrap() <= mem + 1e-9, "{t}");
        for k in ["0001019", "1010002", "1010003", "1011019"] {
            assert!(under["table2_states"][k]["margin"].as_f64().unwrap() >= 0.0);
        }
        for run in ["from_memoryless", "from_uniform"] {
            let end = t[run]["end"].as_str().unwrap();
            assert!(
                ["converged", "chatters", "unsettled"].contains(&end),
                "{end}"
            );
            assert!(!t[run]["members"].as_array().unwrap().is_empty());
        }
    }
    // Uniform exploration's visitation does not depend on Q: one fixed point.
    assert_eq!(td[1]["from_uniform"]["end"], "converged");
    // Without the flag the JSON is as before.
    let plain: serde_json::Value = serde_json::from_str(&ok(&[
        "solve", "--map", "a", "--critic", "traffic", "--json",
    ]))
    .unwrap();
    assert!(plain.get("td_fixed_point").is_none());

    for bad in ["0", "1.5", "-0.1"] {
        let flag = format!("--td-epsilon={bad}");
        let mut a = args.to_vec();
        a.push(&flag);
        let err = fails(&a);
        assert!(
            err.contains("--td-epsilon") && err.contains("(0, 1]"),
            "{err}"
        );
    }
    let err = fails(&[
        "solve",
        "--map",
        "a",
        "--critic",
        "traffic",
        "--td-epsilon",
        "0.1",
    ]);
    assert!(err.contains("--td-fixed-point"), "{err}");
    let mut soft = args.to_vec();
    soft.extend(["--set", "policy=softmax"]);
    let err = fails(&soft);
    assert!(
        err.contains("softmax") && err.contains("--td-epsilon"),
        "{err}"
    );
}

#[test]
fn the_anticipation_configuration_trains_and_keeps_decision_statistics() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("ant");
    let cfg = repo("configs/anticipation.toml");
    ok(&[
        "train",
        "--config",
        s(&cfg),
        "--map",
        "c",
        "--episodes",
        "40",
        "--out",
        s(&run),
        "-q",
    ]);
    let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(
        config.contains("critic = \"traffic\"") && config.contains("alpha_schedule = \"per-pair\""),
        "{config}"
    );
    let q = std::fs::read_to_string(run.join("qtable.json")).unwrap();
    assert!(
        q.contains("\"decision\""),
        "the run keeps decision statistics"
    );
    let rules = ok(&["rules", s(&run)]);
    assert!(
        rules.contains("of the visited states are undecided"),
        "{rules}"
    );
}
