//! The built-in Table 2 rules are compiled from this crate's
//! `rules/table2.toml` (so that the crate, and the Python sdist made of the
//! crates, builds from its own files); the repository's `rules/table2.toml` is
//! the same file for people to read and copy.

use std::path::Path;

#[test]
fn the_crates_table2_is_the_repositorys() {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    let repo = std::fs::read_to_string(here.join("../../rules/table2.toml")).unwrap();
    let ours = std::fs::read_to_string(here.join("rules/table2.toml")).unwrap();
    assert!(
        ours == repo,
        "crates/core/rules/table2.toml differs from rules/table2.toml: copy it over"
    );
    assert_eq!(glance_core::critic::TABLE2_RULES, repo);
}
