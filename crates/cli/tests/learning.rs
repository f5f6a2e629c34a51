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
