//! The bottleneck as a variable (SPEC §9) and the oracle baseline.

mod common;

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use common::{fails, files, ok, s};
use glance::bottleneck::{self, Plan};
use glance::config::{Config, CriticKind};
use glance::experiment::{self, Ended, Options};
use glance::run::{Setup, train};
use glance::sight::{self, Job, Rewards, Sight, run_jobs};
use glance::state;
use glance_world::{Action, Heading, Motor, SignValue, StepOutcome, World, builtin};

fn traffic(episodes: usize) -> Config {
    Config {
        critic: CriticKind::Traffic,
        episodes,
        eval_episodes: 20,
        ..Config::default()
    }
}

fn trained(config: &Config, sight: &Sight) -> sight::Trained {
    let setup = Setup::new(config.clone()).unwrap();
    sight::train(&setup, sight, &AtomicBool::new(false), &|_| {})
        .unwrap()
        .unwrap()
}

#[test]
fn k1_is_the_papers_state_action_space_and_gives_the_same_numbers() {
    let k1 = Sight::bounded(1).unwrap();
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
        let t = trained(&config, &k1);
        assert_eq!(t.run.episodes, paper.episodes, "seed {seed}: learning");
        assert_eq!(t.run.eval, paper.eval, "seed {seed}: evaluation");
        assert!(t.q == paper.q, "seed {seed}: the Q-tables differ");
        assert_eq!(
            t.run.table2,
            Some(glance::readout::check_table2(&paper.q)),
            "Table 2 is read at k = 1"
        );
    }
}

#[test]
fn states_and_actions_round_trip_for_every_k_and_the_oracle() {
    let choices = [1, 7, 22, 42, 57, 63, 64];
    let mut sights: Vec<Sight> = (0..=6).map(|k| Sight::bounded(k).unwrap()).collect();
    sights.push(Sight::oracle());
    for (i, sight) in sights.iter().enumerate() {
        let digits = sight.digits();
        assert_eq!(sight.n_states(), 64 * 3usize.pow(digits as u32));
        if i <= 6 {
            assert_eq!(sight.n_choices(), choices[i], "{}", sight.name());
        }
        assert_eq!(Sight::parse(&sight.name()).unwrap(), *sight);
        for st in 0..sight.n_states() {
            let code = sight.format_state(st);
            assert_eq!(code.len(), 6 + digits);
            assert_eq!(sight.parse_state(&code), Some(st), "{code}");
        }
        let mut names: Vec<String> = (0..sight.n_actions())
            .map(|a| sight.format_action(a))
            .collect();
        for (a, name) in names.iter().enumerate() {
            assert_eq!(sight.parse_action(name), Some(a), "{name}");
        }
        names.sort();
        names.dedup();
        assert_eq!(names.len(), sight.n_actions(), "names are distinct");
    }
    let k2 = &sights[2];
    let a = k2.parse_action("F+FR+F").unwrap();
    assert_eq!(k2.parse_action("F+F+FR"), Some(a), "any order");
    assert_eq!(
        k2.format_action(a),
        "F+FR+F",
        "printed in field-of-view order"
    );
    assert_eq!(k2.decode(a).0, Motor::F);
    assert_eq!(k2.parse_action("F+FR+FR"), None, "a location twice");
    assert_eq!(k2.parse_action("F+FL+FR+F"), None, "three cells at k = 2");
    assert_eq!(sights[1].parse_action("N+FR+F"), None);
    assert_eq!(sights[0].format_action(3), "N+N");
    assert_eq!(sights[7].format_action(0), "F");
    assert_eq!(
        sights[7].parse_action("F+FR"),
        None,
        "the oracle does not choose"
    );
    assert_eq!(k2.parse_state("10100029"), k2.parse_state("10100029"));
    assert_eq!(
        k2.parse_state("1010002"),
        None,
        "k = 2 states have eight digits"
    );
    assert_eq!(k2.parse_state("10100024"), None);
}

/// Map `a` without light flips: one cell before the cross heading north, the
/// light governing it is at `FR`.
#[test]
fn attended_signs_fill_the_digits_in_field_of_view_order() {
    let world = World::new(builtin("a").unwrap().unwrap(), 0.0);
    let mut ws = world.initial_state();
    world.place(&mut ws, world.pose_id((5, 4), Heading::N).unwrap());
    world.set_light(&mut ws, (3, 5), SignValue::Red);
    let k2 = Sight::bounded(2).unwrap();
    let set = |names: &str| {
        let a = k2.parse_action(&format!("N+{names}")).unwrap();
        k2.decode(a).1
    };
    let seen = |sight: &Sight, ws: &glance_world::WorldState, bits: u8| {
        sight.format_state(sight.perceive(&world, ws, bits))
    };
    assert_eq!(seen(&k2, &ws, set("FR")), "10100029");
    assert_eq!(
        seen(&k2, &ws, set("FL+FR")),
        "10100092",
        "FL has no sign: 9 first"
    );
    assert_eq!(seen(&k2, &ws, set("FR+F")), "10100029");
    assert_eq!(seen(&k2, &ws, set("N")), "10100099");
    let oracle = Sight::oracle();
    assert_eq!(seen(&oracle, &ws, oracle.first_set()), "101000992999");
    world.set_light(&mut ws, (3, 5), SignValue::Green);
    assert_eq!(seen(&k2, &ws, set("FL+FR")), "10100093");
    // The attention reward is paid per attended cell; the oracle pays nothing.
    let config = traffic(1);
    let ok = StepOutcome::default();
    let r = Rewards::of(&config, &Sight::bounded(3).unwrap()).reward(Motor::N, 3, ok);
    assert!((r - (-0.5 - 3.0 * 0.05)).abs() < 1e-12, "{r}");
    assert_eq!(Rewards::of(&config, &oracle).reward(Motor::F, 6, ok), 1.0);
}

#[test]
fn a_bad_k_or_critic_is_refused_with_a_clear_message_and_the_folder_kept() {
    let e = Sight::bounded(7).unwrap_err().to_string();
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
fn attending_six_cells_visits_more_states_than_attending_one() {
    for seed in 1..=3 {
        let config = Config {
            seed,
            ..traffic(300)
        };
        let one = trained(&config, &Sight::bounded(1).unwrap()).run;
        let six = trained(&config, &Sight::bounded(6).unwrap()).run;
        // Stated margin: at least 1.5 times as many distinct states.
        assert!(
            2 * six.states_visited >= 3 * one.states_visited,
            "seed {seed}: k = 6 visited {}, k = 1 {}",
            six.states_visited,
            one.states_visited
        );
    }
}

#[test]
fn the_oracle_earns_at_least_what_the_attention_agent_earns() {
    let final_reward = |r: &sight::SightRun| {
        let avg: Vec<f64> = r.episodes.iter().map(|m| m.avg_reward()).collect();
        experiment::CurveStats::of(&avg).final_reward
    };
    let (mut oracle, mut learned) = (0.0, 0.0);
    for seed in 1..=5 {
        let config = Config {
            seed,
            ..traffic(2000)
        };
        oracle += final_reward(&trained(&config, &Sight::oracle()).run) / 5.0;
        learned += final_reward(&trained(&config, &Sight::bounded(1).unwrap()).run) / 5.0;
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
    resumed.write().unwrap();
    straight.write().unwrap();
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
    assert!(e.contains("holds a `bottleneck` experiment"), "{e}");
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
    let Ended::Done(l) = experiment::learners(options, &AtomicBool::new(false), &|_| {}).unwrap()
    else {
        panic!("nothing asked it to stop");
    };
    assert_eq!(l.arms.len(), experiment::LEARNERS_ARMS);
    let oracles: Vec<_> = l.arms.iter().filter(|(n, _)| n == "oracle").collect();
    assert_eq!(oracles.len(), 1);
    assert_eq!(oracles[0].1.critic, CriticKind::Traffic);
    let csv = l.csv();
    let row = csv.lines().find(|r| r.starts_with("oracle,")).unwrap();
    assert!(row.starts_with("oracle,traffic,2,"), "{row}");
    assert!(row.ends_with(",,,,,,,,"), "no Table 2 columns: {row}");
    assert!(l.terminal().contains("oracle"));
    assert!(
        tmp.path()
            .join("oracle-traffic/seed-002/policy.csv")
            .exists()
    );
}

#[test]
fn sight_runs_refuse_what_they_cannot_do() {
    let dir = tempfile::tempdir().unwrap();
    let job = |config: Config, sight: Sight| Job {
        config,
        sight,
        dir: dir.path().join("run"),
    };
    let run = |j: Job| {
        run_jobs(&[j], Some(1), false, &AtomicBool::new(false), &|_| {})
            .unwrap_err()
            .to_string()
    };
    let e = run(job(
        Config {
            attention: "FR".into(),
            ..traffic(5)
        },
        Sight::bounded(2).unwrap(),
    ));
    assert!(e.contains("attention = \"FR\""), "{e}");
    assert!(!dir.path().join("run").exists(), "nothing was written");
}

#[test]
fn k0_is_the_always_n_baseline() {
    let config = traffic(300);
    let blind = Config {
        attention: "N".into(),
        ..config.clone()
    };
    let baseline = train(&Setup::new(blind).unwrap(), &|| {}).unwrap();
    let t = trained(&config, &Sight::bounded(0).unwrap());
    assert_eq!(t.run.episodes, baseline.episodes);
    assert_eq!(t.run.eval, baseline.eval);
}
