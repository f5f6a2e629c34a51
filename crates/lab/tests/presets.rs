//! Every preset of the one loop (the paper's symbolic states, sets of k cells,
//! the oracle, pixels with top-down and bottom-up attention) runs through the
//! same session: stopped after some episodes and resumed from its checkpoint,
//! it ends with files byte-identical to a run never stopped.

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use glance_core::config::{AttentionChoice, Config, CriticKind, PerceptionKind};
use glance_core::setup::{Preset, Setup};
use glance_lab::files::RunFiles;
use glance_lab::session::{Outcome, SessionOptions, run_in_dir};

/// Every file of a folder with its bytes, sorted by name.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    out.sort();
    out
}

fn resumes_byte_identically(config: Config, stop_after: u64) {
    let setup = Setup::new(config).unwrap();
    let files_kind = if setup.preset().paper_shaped() {
        RunFiles::Table
    } else {
        RunFiles::Sight
    };
    let options = SessionOptions {
        files: files_kind,
        ..SessionOptions::default()
    };
    let tmp = tempfile::tempdir().unwrap();
    let whole = tmp.path().join("whole");
    let never = AtomicBool::new(false);
    let Outcome::Finished(_) = run_in_dir(&setup, &whole, options, &never, &|_| {}).unwrap() else {
        panic!("nothing asked the run to stop");
    };
    let parts = tmp.path().join("parts");
    let stop = AtomicBool::new(false);
    let done = AtomicU64::new(0);
    let progress = |n: u64| {
        if done.fetch_add(n, Ordering::SeqCst) + n >= stop_after {
            stop.store(true, Ordering::SeqCst);
        }
    };
    match run_in_dir(&setup, &parts, options, &stop, &progress).unwrap() {
        Outcome::Interrupted { done, .. } => assert_eq!(done as u64, stop_after),
        Outcome::Finished(_) => panic!("{:?}: the run was not stopped", setup.preset()),
    }
    assert!(parts.join("checkpoint.json").exists());
    let resumed = SessionOptions {
        resume: true,
        ..options
    };
    let Outcome::Finished(_) = run_in_dir(&setup, &parts, resumed, &never, &|_| {}).unwrap() else {
        panic!("the resumed run stopped");
    };
    let (a, b) = (files(&whole), files(&parts));
    let names = |f: &[(String, Vec<u8>)]| f.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    assert_eq!(
        names(&a),
        names(&b),
        "{:?}: different files",
        setup.preset()
    );
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(
            x == y,
            "{:?}: {name} of a resumed run differs from one never stopped",
            setup.preset()
        );
    }
}

fn small(critic: CriticKind) -> Config {
    Config {
        critic,
        episodes: 40,
        episode_steps: 50,
        eval_episodes: 3,
        seed: 7,
        ..Config::default()
    }
}

#[test]
fn the_papers_preset_resumes_byte_identically() {
    for critic in [CriticKind::Rules, CriticKind::Traffic] {
        resumes_byte_identically(small(critic), 13);
    }
}

#[test]
fn every_k_set_and_the_oracle_resume_byte_identically() {
    for k in [0, 2, 3, 6] {
        let config = Config {
            attention_cells: k,
            ..small(CriticKind::Traffic)
        };
        assert_eq!(
            Preset::of(&config),
            Preset::Sets(glance_core::action::Sight::Cells(k))
        );
        resumes_byte_identically(config, 11);
    }
    resumes_byte_identically(
        Config {
            attention: AttentionChoice::Oracle,
            ..small(CriticKind::Traffic)
        },
        17,
    );
}

#[test]
fn visual_presets_resume_byte_identically() {
    for perception in [PerceptionKind::Visual, PerceptionKind::VisualBottomUp] {
        let config = Config {
            perception,
            map: "a".into(),
            episodes: 6,
            episode_steps: 20,
            eval_episodes: 1,
            train_images: 60,
            ..small(CriticKind::Rules)
        };
        resumes_byte_identically(config, 2);
    }
}

/// The visual world on map `e` (cars, pedestrians rendered; road-user
/// states from pixels), top-down and bottom-up, stops and resumes to the same
/// bytes, as the paper's visual world does: the checkpoint keeps the frame
/// generator and the attention statistics.
#[test]
fn visual_road_user_presets_resume_byte_identically() {
    for perception in [PerceptionKind::Visual, PerceptionKind::VisualBottomUp] {
        let config = Config {
            perception,
            map: "e".into(),
            episodes: 6,
            episode_steps: 20,
            eval_episodes: 1,
            train_images: 60,
            ..small(CriticKind::Traffic)
        };
        let setup = Setup::new(config.clone()).unwrap();
        assert!(matches!(setup.preset(), Preset::VisualRoads(_)));
        resumes_byte_identically(config, 2);
    }
}

/// Map `e` (cars, pedestrians): the road-user presets stop and resume to the
/// same bytes. Checkpoints fall between episodes and every road user is drawn
/// anew from the world's generator at each reset, so the generator the
/// checkpoint holds is all of the road users' state there is to keep.
#[test]
fn road_user_presets_resume_byte_identically() {
    let on_e = |c: Config| Config {
        map: "e".into(),
        ..c
    };
    resumes_byte_identically(on_e(small(CriticKind::Rules)), 9);
    for k in [1, 2] {
        resumes_byte_identically(
            on_e(Config {
                attention_cells: k,
                ..small(CriticKind::Traffic)
            }),
            13,
        );
    }
    resumes_byte_identically(
        on_e(Config {
            attention: AttentionChoice::Oracle,
            ..small(CriticKind::Traffic)
        }),
        21,
    );
}

/// On map `e` the run's files carry a `collisions` column and `looks.csv`; on
/// map `c` neither.
#[test]
fn collisions_are_a_column_only_on_maps_with_road_users() {
    for (map, roads) in [("e", true), ("c", false)] {
        let setup = Setup::new(Config {
            map: map.into(),
            ..small(CriticKind::Traffic)
        })
        .unwrap();
        let files_kind = if setup.preset().paper_shaped() {
            RunFiles::Table
        } else {
            RunFiles::Sight
        };
        let tmp = tempfile::tempdir().unwrap();
        let options = SessionOptions {
            files: files_kind,
            ..SessionOptions::default()
        };
        let Outcome::Finished(run) = run_in_dir(
            &setup,
            tmp.path(),
            options,
            &AtomicBool::new(false),
            &|_| {},
        )
        .unwrap() else {
            panic!("not stopped");
        };
        let metrics = std::fs::read_to_string(tmp.path().join("metrics.csv")).unwrap();
        let eval = std::fs::read_to_string(tmp.path().join("evaluation.csv")).unwrap();
        let head = metrics.lines().next().unwrap();
        assert_eq!(head.ends_with(",collisions"), roads, "{map}: {head}");
        assert_eq!(
            eval.starts_with("episodes,avg_reward,off_road,red_lights,signal_entries,collisions\n"),
            roads,
            "{map}: {eval}"
        );
        assert_eq!(tmp.path().join("looks.csv").exists(), roads, "{map}");
        if roads {
            // The column holds what the episodes counted, and reads back.
            let run = run.into_run().unwrap();
            let total: u32 = run.episodes.iter().map(|m| m.collisions).sum();
            let column: u32 = metrics
                .lines()
                .skip(1)
                .map(|l| l.rsplit(',').next().unwrap().parse::<u32>().unwrap())
                .sum();
            assert_eq!(column, total);
            assert!(total > 0, "a learner exploring map e collides");
            let back = glance_lab::files::read_metrics(tmp.path(), &setup.config).unwrap();
            assert_eq!(back.iter().map(|m| m.collisions).sum::<u32>(), total);
            let ev = glance_lab::files::read_evaluation(tmp.path()).unwrap();
            assert_eq!(ev.collisions, run.eval.collisions);
        }
    }
}
