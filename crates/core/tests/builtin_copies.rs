//! The built-in rules files are compiled from this crate's `rules/` (so that
//! the crate, and the Python sdist made of the crates, builds from its own
//! files); the repository's `rules/` holds the same files for people to read
//! and copy. The two folders must hold the same files, byte for byte.

use std::collections::BTreeMap;
use std::path::Path;

fn tomls(dir: &Path) -> BTreeMap<String, String> {
    std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read_to_string(&p).unwrap(),
            )
        })
        .collect()
}

#[test]
fn the_crates_rules_are_the_repositorys() {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    let ours = tomls(&here.join("rules"));
    let repo = tomls(&here.join("../../rules"));
    assert_eq!(
        ours.keys().collect::<Vec<_>>(),
        repo.keys().collect::<Vec<_>>(),
        "crates/core/rules and rules/ hold different files: copy rules/*.toml into crates/core/rules"
    );
    for (name, text) in &repo {
        assert!(
            &ours[name] == text,
            "crates/core/rules/{name} differs from rules/{name}: copy it over (cp rules/*.toml crates/core/rules/)"
        );
    }
    assert_eq!(glance_core::critic::TABLE2_RULES, repo["table2.toml"]);
    assert_eq!(
        glance_core::critic::ROAD_USERS_RULES,
        repo["road-users.toml"]
    );
}

#[test]
fn the_crates_road_user_rules_are_the_repositorys() {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    let repo = std::fs::read_to_string(here.join("../../rules/road-users.toml")).unwrap();
    let ours = std::fs::read_to_string(here.join("rules/road-users.toml")).unwrap();
    assert!(
        ours == repo,
        "crates/core/rules/road-users.toml differs from rules/road-users.toml: copy it over"
    );
    assert_eq!(glance_core::critic::ROAD_USERS_RULES, repo);
}
