//! Rules derived for every lit junction of a map (issue 12, item 7): on a
//! generated city whose three-ways carry lights, training under the derived
//! rules runs at least 90% fewer red lights in evaluation than Table 2 alone,
//! summed over 10 seeds, and still matches Table 2's rows.

use glance_core::config::{Config, CriticKind};
use glance_core::critic::{parse_rules, table2};
use glance_core::lit_rules::derive;
use glance_core::readout::check_rules;
use glance_core::setup::Setup;
use glance_core::trainer::train;
use glance_world::city::{CitySpec, city_with_source};

/// Three by three road lines four cells apart, every approach lit: one cross,
/// four three-ways (each lit on its three approaches), four turns.
fn lit_city() -> CitySpec {
    CitySpec {
        row_gaps: vec![4, 4],
        col_gaps: vec![4, 4],
        cut: u64::MAX,
        lights: u64::MAX,
    }
}

/// Evaluation red lights and whether every Table 2 row is matched, per seed.
fn runs(map: &str, rules: &str, seeds: u64) -> Vec<(u64, bool)> {
    (1..=seeds)
        .map(|seed| {
            let config = Config {
                map: map.to_string(),
                critic: CriticKind::Rules,
                rules: rules.to_string(),
                seed,
                ..Config::default()
            };
            let setup = Setup::new(config).unwrap();
            let r = train(&setup, &|| {}).unwrap();
            let matched = check_rules(&table2(), &r.q)
                .unwrap()
                .iter()
                .all(|m| m.full());
            (r.eval.red_lights, matched)
        })
        .collect()
}

#[test]
fn derived_rules_cut_red_lights_on_a_lit_city_by_nine_tenths_and_keep_table2() {
    let dir = tempfile::tempdir().unwrap();
    let (src, map) = city_with_source(&lit_city()).unwrap();
    let map_path = dir.path().join("city.toml");
    std::fs::write(&map_path, src).unwrap();
    let d = derive(&map).unwrap();
    assert!(d.aliased.is_empty(), "{:?}", d.aliased_lines());
    assert!(d.contradicted.is_empty(), "{:?}", d.contradicted_lines());
    let rules_path = dir.path().join("derived.toml");
    let text = d.to_toml("city.toml");
    assert!(parse_rules("derived.toml", &text).unwrap().len() > 4);
    std::fs::write(&rules_path, text).unwrap();

    let map_s = map_path.to_str().unwrap();
    let alone = runs(map_s, "", 10);
    let derived = runs(map_s, rules_path.to_str().unwrap(), 10);
    let reds = |r: &[(u64, bool)]| r.iter().map(|x| x.0).sum::<u64>();
    let matched = |r: &[(u64, bool)]| r.iter().filter(|x| x.1).count();
    let (a, b) = (reds(&alone), reds(&derived));
    eprintln!("Table 2 alone: {alone:?}\nderived: {derived:?}");
    // Table 2 alone must run red lights here, or the comparison says nothing.
    assert!(a >= 100, "Table 2 alone ran only {a} red lights: {alone:?}");
    assert!(
        b * 10 <= a,
        "derived rules: {b} red lights against {a} under Table 2 alone"
    );
    assert!(
        matched(&derived) >= 9,
        "Table 2 rows matched on {} of 10 seeds under the derived rules: {derived:?}",
        matched(&derived)
    );
}
