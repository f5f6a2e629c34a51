//! `glance rules --derive MAP [--out FILE]` (issue 12, item 7): the file it
//! prints or writes is a rules file the rule critic reads, with Table 2's rows
//! first; its errors name the flag and the file.

mod common;

use common::{fails, ok, s};

#[test]
fn derive_prints_or_writes_a_rules_file_with_table2_first() {
    let printed = ok(&["rules", "--derive", "c"]);
    let rules = glance_core::critic::parse_rules("stdout", &printed).unwrap();
    assert_eq!(rules[..4], glance_core::critic::table2()[..]);
    assert!(printed.contains("state = \"1010009\""), "{printed}");
    assert!(printed.contains("# Aliased lit codes (left unruled): none."));

    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("c-rules.toml");
    let summary = ok(&["rules", "--derive", "c", "--out", s(&path)]);
    assert!(summary.contains("4 of Table 2, 3 derived"), "{summary}");
    assert!(summary.contains("aliased lit codes: none"), "{summary}");
    assert_eq!(std::fs::read_to_string(&path).unwrap(), printed);
    // Training reads it.
    let run = tmp.path().join("run");
    let trained = ok(&[
        "train",
        "--map",
        "c",
        "--episodes",
        "20",
        "--set",
        &format!("rules={}", s(&path)),
        "--set",
        "eval_episodes=2",
        "--out",
        s(&run),
        "-q",
    ]);
    assert!(trained.contains("rows matched"), "{trained}");
}

#[test]
fn derive_lists_aliased_codes_with_where_they_are() {
    let tmp = tempfile::tempdir().unwrap();
    let map = tmp.path().join("two.toml");
    // A lit three-way (row 5, column 2, approached heading S) and an unlit one of
    // the same shape (row 5, column 8, approached heading N).
    std::fs::write(
        &map,
        "name = \"two\"\ndescription = \"t\"\ngrid = \"\"\"\n#########\n#.......#\n#.#####.#\n#.#####.#\n#.......#\nT.#####.#\n#.#####.#\n#.......#\n#########\n\"\"\"\n",
    )
    .unwrap();
    let out = tmp.path().join("two-rules.toml");
    let summary = ok(&["rules", "--derive", s(&map), "--out", s(&out)]);
    assert!(
        summary.contains("aliased lit codes, left unruled (1): 1010019"),
        "{summary}"
    );
    assert!(summary.contains("row 6, column 8, heading N"), "{summary}");
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(!text.contains("state = \"1010019\""), "{text}");
}

#[test]
fn derive_errors_name_the_flag_and_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let e = fails(&["rules", "--derive", "nowhere.toml"]);
    assert!(
        e.contains("--derive nowhere.toml") && e.contains("neither a built-in map"),
        "{e}"
    );
    let e = fails(&["rules", "--derive", "e"]);
    assert!(e.contains("--derive e") && e.contains("road users"), "{e}");
    let missing = tmp.path().join("no-folder").join("r.toml");
    let e = fails(&["rules", "--derive", "a", "--out", s(&missing)]);
    assert!(e.contains("--out") && e.contains("does not exist"), "{e}");
    let e = fails(&["rules", "--derive", "a", "--out", s(tmp.path())]);
    assert!(e.contains("is a folder"), "{e}");
    let e = fails(&["rules", "--out", "x.toml"]);
    assert!(e.contains("--derive"), "{e}");
    let e = fails(&["rules"]);
    assert!(e.contains("<DIR>") || e.contains("--derive"), "{e}");
}
