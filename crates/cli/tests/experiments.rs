//! Experiments beyond the paper: every learner, and knowledge transfer.

mod common;

use std::sync::atomic::AtomicBool;

use glance_core::config::{AttentionChoice, Config, CriticKind, LearnerKind};
use glance_core::critic::table2;
use glance_core::readout::check_rules;
use glance_core::setup::Setup;
use glance_core::trainer::{RunResult, train};
use glance_lab::experiment::Options;
use glance_lab::pool::{Arm, Ended, run_arms};
use glance_lab::{aliasing, learners, transfer};

#[test]
fn every_learner_recovers_the_table2_motor_rules_on_a_small_map() {
    let dir = tempfile::tempdir().unwrap();
    let arms: Vec<Arm> = LearnerKind::ALL
        .into_iter()
        .map(|learner| Arm {
            label: learner.name().into(),
            config: Config {
                map: "a".into(),
                learner,
                critic: CriticKind::Rules,
                episodes: 1000,
                eval_episodes: 5,
                ..Config::default()
            },
        })
        .collect();
    let Ended::Done(runs) = run_arms(
        &arms,
        5,
        None,
        dir.path(),
        false,
        &AtomicBool::new(false),
        &|_| {},
    )
    .unwrap() else {
        panic!("nothing asked it to stop");
    };
    for (arm, runs) in arms.iter().zip(runs) {
        for seed_run in &runs {
            for (row, m) in check_rules(&table2(), &seed_run.q)
                .unwrap()
                .iter()
                .enumerate()
            {
                assert!(
                    m.motor,
                    "{}, seed {}: Table 2 row {row} motor not learned",
                    arm.label, seed_run.config.seed
                );
            }
        }
    }
}

#[test]
fn transfer_from_simple_maps_jump_starts_the_complex_one() {
    let dir = tempfile::tempdir().unwrap();
    let options = Options {
        base: Config {
            eval_episodes: 2,
            ..transfer::defaults()
        },
        seeds: 10,
        jobs: None,
        out: dir.path().to_path_buf(),
        resume: false,
    };
    let maps = ["a", "b", "c", "d"].map(String::from).to_vec();
    let Ended::Done(t) =
        transfer::transfer(options, maps, &AtomicBool::new(false), &|_| {}).unwrap()
    else {
        panic!("nothing asked it to stop");
    };
    let measures = t.measures();
    let (name, transferred, scratch, diff) = &measures[0];
    assert!(name.starts_with("jump-start"));
    // Stated margin: at least 0.3 reward per step better at the start, the 95% interval above zero.
    assert!(
        diff.mean > 0.3 && diff.mean - diff.ci95 > 0.0,
        "jump-start {transferred} vs {scratch}: {diff}"
    );
    t.write().unwrap();
    let csv = std::fs::read_to_string(dir.path().join("transfer.csv")).unwrap();
    assert!(csv.starts_with("measure,transferred_mean"));
    assert!(dir.path().join("chain/seed-001/4-d/qtable.json").exists());
}

#[test]
fn without_attention_the_agent_runs_more_red_lights_than_with_learned_attention() {
    let dir = tempfile::tempdir().unwrap();
    let arm = |attention: &str| Arm {
        label: attention.into(),
        config: Config {
            critic: CriticKind::Traffic,
            attention: AttentionChoice::parse(attention).unwrap(),
            eval_episodes: 50,
            ..Config::default()
        },
    };
    let arms = [arm("learned"), arm("N")];
    let Ended::Done(runs) = run_arms(
        &arms,
        5,
        None,
        dir.path(),
        false,
        &AtomicBool::new(false),
        &|_| {},
    )
    .unwrap() else {
        panic!("nothing asked it to stop");
    };
    let reds = |runs: &[RunResult]| runs.iter().map(|r| r.eval.red_lights).sum::<u64>();
    let (learned, blind) = (reds(&runs[0]), reds(&runs[1]));
    // Stated margin: at least twice as many, and at least 100 more over 5 seeds × 50 episodes.
    assert!(
        blind >= 2 * learned && blind >= learned + 100,
        "learned {learned}, always-N {blind}"
    );
}

#[test]
fn a_sweep_stopped_half_way_and_resumed_gives_the_csv_of_one_run_straight_through() {
    use glance_lab::sweep::{self, Sweep};
    use std::sync::atomic::{AtomicU64, Ordering};
    let text = "seeds = 2\n[base]\nepisodes = 200\neval_episodes = 2\n[grid]\nalpha = [0.2, 0.4]\ncritic = [\"rules\", \"traffic\"]\n";
    let plan = || Sweep::parse("s.toml", text).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let (cut, whole) = (tmp.path().join("cut"), tmp.path().join("whole"));
    let stop = AtomicBool::new(false);
    let count = AtomicU64::new(0);
    let half = |n: u64| {
        if count.fetch_add(n, Ordering::SeqCst) + n >= 800 {
            stop.store(true, Ordering::SeqCst);
        }
    };
    let never = AtomicBool::new(false);
    assert!(matches!(
        sweep::run(plan(), Some(2), &cut, false, &stop, &half).unwrap(),
        Ended::Interrupted { .. }
    ));
    let Ended::Done(resumed) = sweep::run(plan(), Some(2), &cut, true, &never, &|_| {}).unwrap()
    else {
        panic!("resuming finishes");
    };
    let Ended::Done(straight) =
        sweep::run(plan(), Some(2), &whole, false, &never, &|_| {}).unwrap()
    else {
        panic!("finishes");
    };
    let csv = resumed.tidy_csv();
    assert_eq!(csv, straight.tidy_csv());
    assert_eq!(resumed.summary_csv(), straight.summary_csv());
    assert_eq!(csv.lines().count(), 1 + 4 * 2 * 200);
    assert!(csv.starts_with("alpha,critic,seed,episode,avg_reward"));
}

#[test]
fn an_agent_that_never_looks_aliases_red_and_green_and_fr_tells_them_apart() {
    let config = Config {
        critic: CriticKind::Traffic,
        attention: AttentionChoice::Fixed(glance_world::Attention::NULL),
        episodes: 300,
        ..Config::default()
    };
    let setup = Setup::new(config).unwrap();
    let run = train(&setup, &|| {}).unwrap();
    let rows = aliasing::aliasing(&setup, &run.q, 50).unwrap();
    let one_before = rows
        .iter()
        .find(|r| glance_core::state::format(r.state) == "1010009")
        .expect("one cell before a cross is aliased");
    assert!(
        one_before.situations.iter().any(|(s, _)| s == "992999"),
        "{one_before:?}"
    );
    assert!(
        one_before.situations.iter().any(|(s, _)| s == "993999"),
        "{one_before:?}"
    );
    assert_eq!(one_before.tells_apart, vec![glance_world::Location::FR]);
}

/// Issue 4, item 1: the visual baselines of `experiment learners --visual`.
#[test]
fn the_visual_arms_join_learners_csv_and_learn_table2_from_pixels() {
    use glance_lab::learners::Budget;
    let dir = tempfile::tempdir().unwrap();
    // Map c as the experiment runs it (100 steps an episode, a distractor on a
    // plain building with probability 0.5), a small budget: the symbolic arms
    // 20 episodes on one seed, the visual arms 300 episodes on two, 20 greedy
    // evaluation episodes. On map a (tests/visual.rs's setting) three seeds
    // of 400 episodes do not separate the arms: map c has more lights to run.
    let options = Options {
        base: Config {
            episodes: 20,
            eval_episodes: 20,
            ..Config::default()
        },
        seeds: 1,
        jobs: None,
        out: dir.path().to_path_buf(),
        resume: false,
    };
    let never = AtomicBool::new(false);
    let Ended::Done(mut learners) = learners::learners(options, &never, &|_| {}).unwrap() else {
        panic!("nothing asked it to stop");
    };
    let budget = Budget {
        seeds: VISUAL_SEEDS,
        episodes: 300,
    };
    // The visual arms' perception as `VisualParams::default()`: distractors
    // with probability 0.5, classifiers trained on 1500 scenes.
    assert_eq!(
        (
            learners.options.base.distractor_p,
            learners.options.base.train_images
        ),
        (0.5, 1500)
    );
    let Ended::Done(visual) =
        learners::visual_arms(&learners.options, budget, &never, &|_| {}).unwrap()
    else {
        panic!("nothing asked it to stop");
    };
    learners.visual = Some(visual);
    learners.write().unwrap();
    glance_report::experiments::learners::write(&learners).unwrap();
    let csv = std::fs::read_to_string(dir.path().join("learners.csv")).unwrap();
    let head: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(head.last(), Some(&"looks_with_light"), "{csv}");
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    for arm in ["visual-top-down", "visual-bottom-up"] {
        for critic in ["rules", "traffic"] {
            let line = csv
                .lines()
                .find(|l| l.starts_with(&format!("{arm},{critic},")))
                .unwrap_or_else(|| panic!("{arm} {critic} missing from\n{csv}"));
            let cells: Vec<&str> = line.split(',').collect();
            assert_eq!(cells.len(), head.len(), "{line}");
            for name in [
                "final_reward_mean",
                "final_reward_ci95",
                "eval_reward_mean",
                "eval_red_lights_mean",
                "rule1_motor",
                "rule4–5_attention",
            ] {
                let v: f64 = cells[col(name)].parse().unwrap();
                assert!(v.is_finite(), "{arm} {critic} {name} = {v}");
            }
            assert_eq!(cells[col("seeds")], VISUAL_SEEDS.to_string());
        }
    }
    let md = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    assert!(md.contains("visual-bottom-up") && md.contains("AOI on the light"));
    let v = learners.visual.as_ref().unwrap();
    let per_seed = |name: &str| {
        let (_, c, _) = v
            .arms
            .iter()
            .find(|(n, c, _)| n == name && c.critic == CriticKind::Rules)
            .unwrap();
        let rows = c.recovery.iter().map(|r| r.both).sum::<usize>() as f64;
        (rows / c.runs.len() as f64, c.mean_red_lights)
    };
    let (top, bottom) = (per_seed("visual-top-down"), per_seed("visual-bottom-up"));
    println!(
        "rule critic, per seed (Table 2 rows, red lights): top-down {top:?}, bottom-up {bottom:?}"
    );
    // Both visual arms learn Table 2's rows from pixels (tests/visual.rs says
    // why bottom-up attention does as well in this world): at least three of
    // the four rows per seed.
    assert!(
        top.0 >= 3.0 && bottom.0 >= 3.0,
        "top-down {top:?}, bottom-up {bottom:?}"
    );
}

/// Seeds per visual arm in the test above.
const VISUAL_SEEDS: usize = 2;
