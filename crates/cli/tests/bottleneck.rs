//! The bottleneck as a variable (SPEC §9) and the oracle baseline, through the
//! lab and the command (the sights' states, actions and loop equalities are
//! tested in the core: `crates/core/tests/sight.rs`).

mod common;

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use common::{fails, files, ok, s};
use glance_core::action::Sight;
use glance_core::config::{AttentionChoice, Config, CriticKind};
use glance_core::critic::table2;
use glance_core::readout::check_rules;
use glance_core::setup::Setup;
use glance_core::state;
use glance_core::trainer::{RunResult, train};
use glance_lab::bottleneck::{self, Plan, with_sight};
use glance_lab::experiment::Options;
use glance_lab::files::SightRun;
use glance_lab::learners::{self, LEARNERS_ARMS};
use glance_lab::pool::{Arm, Ended, run_arms};
use glance_lab::stats::CurveStats;
use glance_world::{Action, Attention, Location};

fn traffic(episodes: usize) -> Config {
    Config {
        critic: CriticKind::Traffic,
        episodes,
        eval_episodes: 20,
        ..Config::default()
    }
}

/// A run with `sight`, as the bottleneck experiment runs and summarises it.
fn trained(config: &Config, sight: Sight) -> (SightRun, RunResult) {
    let setup = Setup::new(with_sight(config, sight)).unwrap();
    let run = train(&setup, &|| {}).unwrap();
    (SightRun::of(&run).unwrap(), run)
}

#[test]
fn k1_is_the_papers_state_action_space_and_gives_the_same_numbers() {
    let k1 = Setup::new(with_sight(&traffic(1), Sight::cells(1).unwrap())).unwrap();
    assert_eq!((k1.n_states(), k1.n_actions()), (192, 28));
    for s in 0..192 {
        assert_eq!(k1.format_state(s), state::format(s));
    }
    for a in Action::all() {
        assert_eq!(k1.format_action(a.index()), a.to_string());
    }
    for seed in [1, 2] {
        let config = Config {
            seed,
            ..traffic(300)
        };
        let paper = train(&Setup::new(config.clone()).unwrap(), &|| {}).unwrap();
        let (t, run) = trained(&config, Sight::cells(1).unwrap());
        assert_eq!(t.episodes, paper.episodes, "seed {seed}: learning");
        assert_eq!(t.eval, paper.eval, "seed {seed}: evaluation");
        assert!(run.q == paper.q, "seed {seed}: the Q-tables differ");
        assert_eq!(
            t.table2,
            Some(check_rules(&table2(), &paper.q).unwrap()),
            "Table 2 is read at k = 1"
        );
    }
}

#[test]
fn a_bad_k_or_critic_is_refused_with_a_clear_message_and_the_folder_kept() {
    let e = Sight::cells(7).unwrap_err().to_string();
    assert!(e.contains("k = 7") && e.contains("from 0 to 6"), "{e}");
    let e = Sight::parse("k=x").unwrap_err().to_string();
    assert!(e.contains("\"k=x\" is not a sight"), "{e}");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let before = files(&out);
    let e = fails(&[
        "experiment",
        "bottleneck",
        "--ks",
        "0,7",
        "--out",
        s(&out),
        "-q",
    ]);
    assert!(e.contains("k = 7: an agent can attend at most"), "{e}");
    let e = fails(&[
        "experiment",
        "bottleneck",
        "--set",
        "critic=rules",
        "--out",
        s(&out),
        "-q",
    ]);
    assert!(
        e.contains("critic = \"rules\"") && e.contains("traffic"),
        "{e}"
    );
    let e = fails(&[
        "experiment",
        "bottleneck",
        "--sweep-k",
        "1",
        "--attention-rewards",
        "nan",
        "--out",
        s(&out),
        "-q",
    ]);
    assert!(e.contains("--attention-rewards: NaN"), "{e}");
    assert_eq!(files(&out), before, "nothing was written");
}

#[test]
fn the_oracle_earns_at_least_what_the_attention_agent_earns() {
    let final_reward = |r: &SightRun| {
        let avg: Vec<f64> = r.episodes.iter().map(|m| m.avg_reward()).collect();
        CurveStats::of(&avg).final_reward
    };
    let (mut oracle, mut learned) = (0.0, 0.0);
    for seed in 1..=5 {
        let config = Config {
            seed,
            ..traffic(2000)
        };
        oracle += final_reward(&trained(&config, Sight::Oracle).0) / 5.0;
        learned += final_reward(&trained(&config, Sight::cells(1).unwrap()).0) / 5.0;
    }
    // Stated margin: over seeds 1–5, at least 0.05 reward per step more.
    assert!(
        oracle >= learned + 0.05,
        "oracle {oracle:.3}, learned attention {learned:.3}"
    );
}

#[test]
fn a_bottleneck_experiment_stopped_and_resumed_gives_the_files_of_one_run_straight_through() {
    let tmp = tempfile::tempdir().unwrap();
    let plan = Plan {
        ks: vec![0, 1, 6],
        sweep_ks: vec![1],
        attention_rewards: vec![0.0, -0.1],
    };
    let options = |out: &std::path::Path, resume| Options {
        base: Config {
            eval_episodes: 3,
            ..traffic(80)
        },
        seeds: 2,
        jobs: Some(2),
        out: out.to_path_buf(),
        resume,
    };
    let (cut, whole) = (tmp.path().join("cut"), tmp.path().join("whole"));
    let stop = AtomicBool::new(false);
    let count = AtomicU64::new(0);
    let half = |n: u64| {
        if count.fetch_add(n, Ordering::SeqCst) + n >= 400 {
            stop.store(true, Ordering::SeqCst);
        }
    };
    let never = AtomicBool::new(false);
    let ended = bottleneck::bottleneck(options(&cut, false), plan.clone(), &stop, &half).unwrap();
    assert!(matches!(ended, Ended::Interrupted { .. }));
    let Ended::Done(resumed) =
        bottleneck::bottleneck(options(&cut, true), plan.clone(), &never, &|_| {}).unwrap()
    else {
        panic!("resuming finishes");
    };
    let Ended::Done(straight) =
        bottleneck::bottleneck(options(&whole, false), plan, &never, &|_| {}).unwrap()
    else {
        panic!("finishes");
    };
    for b in [&resumed, &straight] {
        b.write().unwrap();
        glance_report::experiments::bottleneck::write(b).unwrap();
    }
    // Main arms k = 0, 1, 6, the oracle, and k = 1 at 0 and −0.1.
    assert_eq!(straight.arms.len(), 6);
    let csv = std::fs::read_to_string(cut.join("bottleneck.csv")).unwrap();
    assert_eq!(
        csv,
        std::fs::read_to_string(whole.join("bottleneck.csv")).unwrap()
    );
    assert_eq!(resumed.runs_csv(), straight.runs_csv());
    assert_eq!(csv.lines().count(), 7);
    assert!(csv.starts_with("sight,k,attention_reward,seeds,final_reward_mean"));
    for f in [
        "runs.csv",
        "report.md",
        "reward-vs-k.png",
        "reward-vs-k.svg",
        "speed-vs-k.png",
        "speed-vs-k.svg",
        "attention-reward.png",
        "curves.png",
        "k-6/attention_reward=-0.05/seed-002/policy.csv",
        "oracle/seed-001/sight.csv",
    ] {
        assert!(whole.join(f).exists(), "{f}");
    }
    let k1 = csv.lines().find(|l| l.starts_with("k=1,1,-0.05,")).unwrap();
    assert!(!k1.ends_with(",,"), "Table 2 is compared at k = 1: {k1}");
    let k6 = csv.lines().find(|l| l.starts_with("k=6,")).unwrap();
    assert!(k6.ends_with(",,,,,,,,"), "and only there: {k6}");
}

#[test]
fn the_command_writes_its_folder_refuses_to_overwrite_it_and_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("bn");
    let args = [
        "experiment",
        "bottleneck",
        "--seeds",
        "2",
        "--episodes",
        "40",
        "--ks",
        "0,2",
        "--sweep-k",
        "2",
        "--attention-rewards=-0.2",
        "--set",
        "eval_episodes=2",
        "--out",
        s(&out),
        "-q",
    ];
    let table = ok(&args);
    assert!(table.contains("k=2") && table.contains("oracle"), "{table}");
    assert!(table.contains("criterion: the first episode"), "{table}");
    let before = files(&out);
    let e = fails(&args);
    assert!(e.contains("already holds results"), "{e}");
    assert_eq!(files(&out), before);
    // A run whose marker is gone runs again, to the same numbers.
    std::fs::remove_file(out.join("k-2/attention_reward=-0.2/seed-002/sight.csv")).unwrap();
    ok(&["experiment", "bottleneck", "--resume", s(&out), "-q"]);
    assert_eq!(files(&out), before);
    let e = fails(&["experiment", "transfer", "--resume", s(&out), "-q"]);
    assert!(
        e.contains("was made by `glance experiment bottleneck`")
            && e.contains("resume it with `glance experiment bottleneck --resume"),
        "{e}"
    );
}

#[test]
fn the_learners_experiment_has_the_oracle_under_the_traffic_critic_only() {
    let tmp = tempfile::tempdir().unwrap();
    let options = Options {
        base: Config {
            episodes: 30,
            eval_episodes: 2,
            ..Config::default()
        },
        seeds: 2,
        jobs: Some(2),
        out: tmp.path().to_path_buf(),
        resume: false,
    };
    let Ended::Done(l) = learners::learners(options, &AtomicBool::new(false), &|_| {}).unwrap()
    else {
        panic!("nothing asked it to stop");
    };
    assert_eq!(l.arms.len(), LEARNERS_ARMS);
    let oracles: Vec<_> = l.arms.iter().filter(|(n, _)| n == "oracle").collect();
    assert_eq!(oracles.len(), 1);
    assert_eq!(oracles[0].1.critic, CriticKind::Traffic);
    let csv = l.csv();
    let row = csv.lines().find(|r| r.starts_with("oracle,")).unwrap();
    assert!(row.starts_with("oracle,traffic,2,"), "{row}");
    assert!(row.ends_with(",,,,,,,,"), "no Table 2 columns: {row}");
    assert!(glance_report::experiments::learners::terminal(&l).contains("oracle"));
    assert!(
        tmp.path()
            .join("oracle-traffic/seed-002/policy.csv")
            .exists()
    );
}

#[test]
fn sight_runs_refuse_what_they_cannot_do() {
    let dir = tempfile::tempdir().unwrap();
    let config = Config {
        attention: AttentionChoice::Fixed(Attention(Some(Location::FR))),
        ..with_sight(&traffic(5), Sight::cells(2).unwrap())
    };
    let e = Setup::new(config.clone()).unwrap_err().to_string();
    assert!(e.contains("attention = \"FR\""), "{e}");
    let arm = Arm {
        label: "run".into(),
        config,
    };
    let e = run_arms(
        &[arm],
        1,
        Some(1),
        dir.path(),
        false,
        &AtomicBool::new(false),
        &|_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("attention = \"FR\""), "{e}");
    assert!(!dir.path().join("run").exists(), "nothing was written");
}
