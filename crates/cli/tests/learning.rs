//! The paper's result, learned: Table 2 recovered on map `c` (SPEC §7).

use std::sync::atomic::AtomicBool;

use glance_core::config::Config;
use glance_lab::experiment::Options;
use glance_lab::pool::Ended;
use glance_lab::reproduce::{self, Reproduction};
use glance_lab::stats::at_least_90_percent;

fn paper_experiment() -> Reproduction {
    let dir = tempfile::tempdir().unwrap();
    let options = Options {
        base: Config::default(),
        seeds: 10,
        jobs: None,
        out: dir.path().to_path_buf(),
        resume: false,
    };
    match reproduce::run(options, &AtomicBool::new(false), &|_| {}).unwrap() {
        Ended::Done(r) => *r,
        Ended::Interrupted { .. } => panic!("nothing asked it to stop"),
    }
}

#[test]
fn table2_is_recovered_under_both_critics_on_nine_of_ten_seeds() {
    let r = paper_experiment();
    let rules = &r.critics[0];
    let traffic = &r.critics[1];
    assert_eq!(rules.critic.name(), "rules");
    for (i, rec) in rules.recovery.iter().enumerate() {
        assert!(
            at_least_90_percent(rec.both, 10),
            "rule critic, Table 2 row {i}: {rec:?}"
        );
    }
    for (i, rec) in traffic.recovery.iter().enumerate() {
        assert!(
            at_least_90_percent(rec.motor, 10),
            "traffic critic, Table 2 row {i}: {rec:?}"
        );
    }
    assert!(
        at_least_90_percent(traffic.no_red_seeds, 10),
        "traffic critic: {} seeds ran no red light",
        traffic.no_red_seeds
    );
    // No red light because the agent waits, not because it avoids the lights.
    for run in &traffic.runs {
        assert!(
            run.eval.signal_entries > 100,
            "seed {} met {} lights",
            run.config.seed,
            run.eval.signal_entries
        );
    }
    // SPEC §7: the rule critic's curve rises beyond the band and levels off.
    assert!(
        rules.check.rises() && rules.check.levels_off(),
        "{:?}",
        rules.check
    );
    assert!(
        traffic.check.rises() && traffic.check.levels_off(),
        "{:?}",
        traffic.check
    );
}

/// Issue 12, item 6: `configs/anticipation.toml` on map `c`, seeds 1–10, with
/// the file's own learner, step size and budget, through the emergence
/// experiment's checks: on ≥ 9 of 10 seeds every Table 2 state takes the exact
/// solver's best memoryless action and is decided, no red light is run in
/// evaluation, and the greedy policy's exact value is ≥ 95% of the solver's
/// memoryless value; rule 1's anticipatory look (`0001019 → F+FR`) on every seed.
#[test]
fn the_anticipation_configuration_meets_item_6_on_map_c() {
    meets_item_6_with_the_anticipation_file("c");
}

/// The same on a generated city without aliased lit junctions that the file
/// was not tuned on (city10 of docs/findings.md, "Expected light flips":
/// `cargo run -p glance-world --example city -- 5,5 4,4 max max`).
#[test]
fn the_anticipation_configuration_meets_item_6_on_a_generated_city() {
    let spec = glance_world::city::CitySpec {
        row_gaps: vec![5, 5],
        col_gaps: vec![4, 4],
        cut: u64::MAX,
        lights: u64::MAX,
    };
    let (src, _) = glance_world::city::city_with_source(&spec).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("city10.toml");
    std::fs::write(&path, src).unwrap();
    meets_item_6_with_the_anticipation_file(path.to_str().unwrap());
}

fn meets_item_6_with_the_anticipation_file(map: &str) {
    use glance_core::config::AlphaSchedule;
    use glance_lab::emergence::{self, Settings};

    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/anticipation.toml");
    let mut base = Config::from_file_over(&path, &emergence::defaults()).unwrap();
    base.map = map.into();
    assert_eq!(base.critic.name(), "traffic");
    assert_eq!(
        (base.gamma, base.episodes, base.episode_steps),
        (0.9, 2000, 100)
    );
    let alpha = match base.alpha_schedule {
        AlphaSchedule::PerPair => format!("1/n^{}", base.omega),
        AlphaSchedule::Constant => base.alpha.to_string(),
        other => panic!("a schedule the grid names by a number or 1/n^W: {other:?}"),
    };
    let settings = Settings {
        learners: vec![base.learner.name().to_string()],
        alphas: vec![alpha],
        episodes: vec![base.episodes],
        ..Settings::default()
    };
    let plan = settings.plan(&base).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let options = Options {
        base,
        seeds: 10,
        jobs: None,
        out: dir.path().to_path_buf(),
        resume: false,
    };
    let e = match emergence::emergence(options, plan, &AtomicBool::new(false), &|_| {}).unwrap() {
        Ended::Done(e) => e,
        Ended::Interrupted { .. } => panic!("nothing asked it to stop"),
    };
    let cell = &e.cells[0];
    let per_seed: Vec<String> = e
        .rows
        .iter()
        .map(|r| {
            format!(
                "seed {}: solved {} no red {} value {:.4}",
                r.seed,
                r.all_rules_solved(),
                r.no_red(),
                r.fraction_of_memoryless
            )
        })
        .collect();
    assert!(
        cell.meets_target(),
        "map {map}: {cell:?}\n{}",
        per_seed.join("\n")
    );
    assert_eq!(
        cell.rules[0][1], 1.0,
        "map {map}: rule 1's look on every seed: {cell:?}"
    );
}
