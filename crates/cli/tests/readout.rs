//! Table 2 is written down once, in `rules/table2.toml`: the read-out compares
//! a learned policy with the run's own rules file, so another file's rows are
//! the ones marked.

mod common;

use common::{ok, s};

#[test]
fn the_read_out_marks_the_rows_of_the_runs_own_rules_file() {
    let dir = tempfile::tempdir().unwrap();
    let rules = dir.path().join("mine.toml");
    std::fs::write(
        &rules,
        "[[rule]]\nlabel = \"go\"\nstate = \"1011019\"\naction = \"F\"\nattention = \"N\"\nreward = 2\n\n[[rule]]\nlabel = \"stop\"\nstate = \"1010002\"\naction = \"N\"\nattention = \"N\"\nreward = 3\n",
    )
    .unwrap();
    let out = dir.path().join("run");
    let set = format!("rules={}", s(&rules));
    ok(&[
        "train",
        "--map",
        "a",
        "--episodes",
        "150",
        "--set",
        &set,
        "--out",
        s(&out),
        "-q",
    ]);
    let md = std::fs::read_to_string(out.join("rules.md")).unwrap();
    assert!(md.contains("rule go:") && md.contains("rule stop:"), "{md}");
    assert!(!md.contains("rule 1:") && !md.contains("rule 4–5"), "{md}");
    let text = ok(&["rules", s(&out)]);
    assert!(
        text.contains("Table 2 rows matched:") && text.contains(" of 2 "),
        "{text}"
    );
    // The built-in Table 2 by default: four rows.
    let plain = dir.path().join("plain");
    ok(&[
        "train",
        "--map",
        "a",
        "--episodes",
        "50",
        "--out",
        s(&plain),
        "-q",
    ]);
    let text = ok(&["rules", s(&plain)]);
    assert!(text.contains(" of 4 "), "{text}");
}
