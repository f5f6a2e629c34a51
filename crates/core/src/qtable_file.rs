//! `qtable.json`: a learned table of the paper's states and actions, each
//! visited state by its seven-digit code and its values and visits by action
//! name, and, when the learner kept decision statistics (`decision_stats`, or
//! a model-based learner), whether its greedy choice is decided (`decision`).
//!
//! A run on a map with road users writes the same file over its own states
//! and actions ([`Layout::Roads`]): two more keys after `version`,
//! `"state_format": "road-users"` and `"sight": "k=1"`, and the states in
//! [`RoadView`](crate::perception::road::RoadView)'s printed form
//! (`1010002@FR`). A file without `state_format` is the paper's, byte for
//! byte as before road users existed.

use std::path::Path;

use glance_learn::{Decision, QTable};
use serde_json::{Map, Value, json};

use crate::action::Sight;
use crate::io::read_text;
use crate::layout::Layout;
use crate::readout::Decisions;

/// The format name and version written into every Q-table file.
pub const QTABLE_FORMAT: &str = "glance-qtable";
/// The Q-table file version this build reads and writes.
pub const QTABLE_VERSION: u64 = 1;
/// The `state_format` of a table over the states of a map with road users.
pub const ROAD_USERS_FORMAT: &str = "road-users";

/// A `qtable.json` that cannot be read; the message names the file.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct QTableError(pub String);

/// `qtable.json` of a table over the paper's states and actions.
pub fn qtable_json(q: &QTable) -> String {
    qtable_json_with(q, &[])
}

/// `qtable.json` with, for every state that `decisions` covers, a `decision`
/// object: the runner-up, the margin, the two standard errors (`null` when
/// infinite: a pair updated fewer than twice) and whether it is decided.
/// Without decisions the file is exactly [`qtable_json`]'s.
pub fn qtable_json_with(q: &QTable, decisions: &[Option<Decision>]) -> String {
    qtable_json_in(&Layout::Paper, q, decisions)
}

/// [`qtable_json_with`] for a table of `layout`'s states and actions (see the
/// module doc); [`Layout::Paper`] writes exactly [`qtable_json_with`]'s file.
pub fn qtable_json_in(layout: &Layout, q: &QTable, decisions: &[Option<Decision>]) -> String {
    let names: Vec<String> = (0..layout.n_actions())
        .map(|a| layout.action_name(a))
        .collect();
    let mut states = Map::new();
    for s in 0..q.n_states() {
        if q.state_visits(s) == 0 {
            continue;
        }
        let mut values = Map::new();
        let mut visits = Map::new();
        for (a, name) in names.iter().enumerate() {
            values.insert(name.clone(), json!(q.get(s, a)));
            visits.insert(name.clone(), json!(q.visits(s, a)));
        }
        let mut entry = json!({
            "greedy": names.get(q.greedy(s)).cloned().unwrap_or_default(),
            "visits": q.state_visits(s),
            "q": values,
            "action_visits": visits,
        });
        if let (Some(Some(d)), Some(obj)) = (decisions.get(s), entry.as_object_mut()) {
            let finite = |v: f64| if v.is_finite() { json!(v) } else { Value::Null };
            obj.insert(
                "decision".into(),
                json!({
                    "runner_up": names.get(d.runner_up).cloned().unwrap_or_default(),
                    "margin": finite(d.margin),
                    "se_greedy": finite(d.se_greedy),
                    "se_runner_up": finite(d.se_runner_up),
                    "decided": d.decided,
                }),
            );
        }
        states.insert(layout.format_state(s), entry);
    }
    let mut doc = Map::new();
    doc.insert("format".into(), json!(QTABLE_FORMAT));
    doc.insert("version".into(), json!(QTABLE_VERSION));
    if let Layout::Roads(_) = layout {
        doc.insert("state_format".into(), json!(ROAD_USERS_FORMAT));
        doc.insert("sight".into(), json!(layout.sight().name()));
    }
    doc.insert("actions".into(), json!(names));
    doc.insert("states".into(), Value::Object(states));
    let doc = Value::Object(doc);
    let mut text = serde_json::to_string_pretty(&doc).unwrap_or_default();
    text.push('\n');
    text
}

/// A `qtable.json` read back: what its states and actions are, the table and
/// the decisions it holds (empty when none).
#[derive(Clone, Debug, PartialEq)]
pub struct SavedTable {
    pub layout: Layout,
    pub q: QTable,
    pub decisions: Decisions,
}

/// Read a `qtable.json` of the paper's states back; every problem names the file.
pub fn read_qtable(path: &Path) -> Result<QTable, QTableError> {
    read_qtable_decisions(path).map(|(q, _)| q)
}

/// Read a `qtable.json` of the paper's states back with its decisions (empty when it holds none).
pub fn read_qtable_decisions(path: &Path) -> Result<(QTable, Decisions), QTableError> {
    let t = read_table(path)?;
    paper_only(&path.display().to_string(), t)
}

/// Read any `qtable.json` back (the paper's states or a map with road users').
pub fn read_table(path: &Path) -> Result<SavedTable, QTableError> {
    let text = read_text(path)
        .map_err(|e| QTableError(format!("{}: cannot read the Q-table: {e}", path.display())))?;
    parse_table(&path.display().to_string(), &text)
}

/// Parse the text of a `qtable.json` of the paper's states; `name` names it in every error.
pub fn parse_qtable(name: &str, text: &str) -> Result<QTable, QTableError> {
    parse_qtable_decisions(name, text).map(|(q, _)| q)
}

/// [`parse_qtable`] with the decisions the file holds (empty when none).
pub fn parse_qtable_decisions(name: &str, text: &str) -> Result<(QTable, Decisions), QTableError> {
    paper_only(name, parse_table(name, text)?)
}

/// The table and decisions of a file of the paper's states; another is refused by name.
fn paper_only(name: &str, t: SavedTable) -> Result<(QTable, Decisions), QTableError> {
    if !t.layout.is_paper() {
        return Err(QTableError(format!(
            "{name}: holds a Q-table over {}, not the paper's seven-digit states; this reads only the paper's",
            t.layout.describe()
        )));
    }
    Ok((t.q, t.decisions))
}

/// The layout a file names: none, the paper's; `road-users` with its sight.
fn layout_of(doc: &Value, bad: &dyn Fn(&str) -> QTableError) -> Result<Layout, QTableError> {
    match doc.get("state_format") {
        None => Ok(Layout::Paper),
        Some(Value::String(f)) if f == ROAD_USERS_FORMAT => {
            let sight = doc
                .get("sight")
                .and_then(Value::as_str)
                .ok_or_else(|| bad("a road-user Q-table names no \"sight\" (e.g. \"k=1\")"))?;
            let sight = Sight::parse(sight).map_err(|e| bad(&format!("sight: {e}")))?;
            Ok(Layout::roads(sight))
        }
        Some(f) => Err(bad(&format!(
            "unknown state_format {f}; this glance reads the paper's states (no state_format) and \"{ROAD_USERS_FORMAT}\""
        ))),
    }
}

/// Parse the text of any `qtable.json`; `name` names it in every error.
pub fn parse_table(name: &str, text: &str) -> Result<SavedTable, QTableError> {
    let bad = |what: &str| QTableError(format!("{name}: {what}"));
    let doc: Value = serde_json::from_str(text)
        .map_err(|e| bad(&format!("not a glance Q-table (invalid JSON: {e})")))?;
    if doc.get("format").and_then(Value::as_str) != Some(QTABLE_FORMAT) {
        return Err(bad(
            "not a glance Q-table (no \"format\": \"glance-qtable\")",
        ));
    }
    match doc.get("version").and_then(Value::as_u64) {
        Some(QTABLE_VERSION) => {}
        Some(v) => {
            return Err(bad(&format!(
                "Q-table format version {v}; this glance reads version {QTABLE_VERSION}"
            )));
        }
        None => return Err(bad("the Q-table has no format version")),
    }
    let layout = layout_of(&doc, &bad)?;
    let states = doc
        .get("states")
        .and_then(Value::as_object)
        .ok_or_else(|| bad("the Q-table has no \"states\" object"))?;
    if states.is_empty() {
        return Err(bad(
            "the Q-table holds no state (a run writes every state it visited)",
        ));
    }
    let (n_states, n_actions) = (layout.n_states(), layout.n_actions());
    let names: Vec<String> = (0..n_actions).map(|a| layout.action_name(a)).collect();
    let mut values = vec![0.0; n_states * n_actions];
    let mut visits = vec![0u32; n_states * n_actions];
    let mut decisions: Decisions = vec![None; n_states];
    for (code, entry) in states {
        let s = layout.parse_state(code).ok_or_else(|| match layout {
            Layout::Paper => bad(&format!("state {code:?} is not a seven-digit state")),
            Layout::Roads(_) => bad(&format!(
                "state {code:?} is not one of {}",
                layout.describe()
            )),
        })?;
        let qv = entry.get("q").and_then(Value::as_object);
        let nv = entry.get("action_visits").and_then(Value::as_object);
        let (Some(qv), Some(nv)) = (qv, nv) else {
            return Err(bad(&format!(
                "state {code} lacks \"q\" or \"action_visits\""
            )));
        };
        for key in qv.keys().chain(nv.keys()) {
            if layout.parse_action(key).is_none() {
                return Err(bad(&match layout {
                    Layout::Paper => format!(
                        "state {code}: unknown action {key:?}; actions are a motor (F, TR, TL, N), `+` and an attention (FL, FF, FR, L, F, R, N)"
                    ),
                    Layout::Roads(_) => format!(
                        "state {code}: unknown action {key:?} for sight {}; actions are a motor (F, TR, TL, N), `+` and the attended cells joined by `+` (or N)",
                        layout.sight().name()
                    ),
                }));
            }
        }
        for (a, name) in names.iter().enumerate() {
            let v = qv
                .get(name)
                .and_then(Value::as_f64)
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(&format!("state {code}: no finite number for action {name}")))?;
            let n = match nv.get(name) {
                None => {
                    return Err(bad(&format!(
                        "state {code}: no visit count for action {name}"
                    )));
                }
                Some(n) => n.as_u64().ok_or_else(|| {
                    bad(&format!(
                        "state {code}: the visit count of action {name} is {n}, not a whole number ≥ 0"
                    ))
                })?,
            };
            values[s * n_actions + a] = v;
            visits[s * n_actions + a] = u32::try_from(n).map_err(|_| {
                bad(&format!(
                    "state {code}: the visit count of action {name} is {n}, more than the {} a table counts",
                    u32::MAX
                ))
            })?;
        }
        if let Some(d) = entry.get("decision") {
            decisions[s] = Some(
                parse_decision(d, &values[s * n_actions..][..n_actions], &layout)
                    .map_err(|what| bad(&format!("state {code}: decision: {what}")))?,
            );
        }
    }
    let q = QTable::from_parts(n_states, n_actions, values, visits)
        .ok_or_else(|| bad("the Q-table has the wrong shape"))?;
    if decisions.iter().all(Option::is_none) {
        decisions.clear();
    }
    Ok(SavedTable {
        layout,
        q,
        decisions,
    })
}

/// A state's `decision` object, its greedy action the row's (lowest index on ties).
fn parse_decision(d: &Value, row: &[f64], layout: &Layout) -> Result<Decision, String> {
    let runner = d
        .get("runner_up")
        .and_then(Value::as_str)
        .ok_or("no \"runner_up\" action name")?;
    let runner_up = layout
        .parse_action(runner)
        .ok_or_else(|| format!("unknown runner-up action {runner:?}"))?;
    // A missing or null standard error is an infinite one (fewer than two targets).
    let num = |key: &str| match d.get(key) {
        None | Some(Value::Null) => Ok(f64::INFINITY),
        Some(v) => v
            .as_f64()
            .filter(|v| *v >= 0.0)
            .ok_or_else(|| format!("{key} is {v}, not a number ≥ 0 or null")),
    };
    let decided = d
        .get("decided")
        .and_then(Value::as_bool)
        .ok_or("no true/false \"decided\"")?;
    let greedy = (0..row.len()).fold(0, |b, a| if row[a] > row[b] { a } else { b });
    Ok(Decision {
        greedy,
        runner_up,
        margin: num("margin")?,
        se_greedy: num("se_greedy")?,
        se_runner_up: num("se_runner_up")?,
        decided,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state;
    use glance_world::Action;

    #[test]
    fn decisions_are_written_and_read_back_and_absent_ones_leave_the_file_as_it_was() {
        let mut q = QTable::new(state::N_STATES, Action::COUNT);
        let (s, t) = (
            state::parse("0001019").unwrap(),
            state::parse("1011019").unwrap(),
        );
        q.set(s, 2, 0.5);
        q.visit(s, 2);
        q.set(t, 4, 1.5);
        q.visit(t, 4);
        let mut decisions: Decisions = vec![None; state::N_STATES];
        decisions[s] = Some(Decision {
            greedy: 2,
            runner_up: 0,
            margin: q.get(s, 2),
            se_greedy: 0.25,
            se_runner_up: f64::INFINITY,
            decided: false,
        });
        let text = qtable_json_with(&q, &decisions);
        assert!(text.contains("\"se_runner_up\": null"), "{text}");
        let (back, read) = parse_qtable_decisions("t.json", &text).unwrap();
        assert_eq!(back, q);
        assert_eq!(read, decisions);
        // No decisions: byte for byte the file without them (the golden digests).
        assert_eq!(qtable_json_with(&q, &[]), qtable_json(&q));
        assert!(!qtable_json(&q).contains("decision"));
        assert!(
            parse_qtable_decisions("t.json", &qtable_json(&q))
                .unwrap()
                .1
                .is_empty()
        );
        let bad = text.replace("\"decided\": false", "\"decided\": 3");
        let e = parse_qtable_decisions("t.json", &bad).unwrap_err();
        assert!(e.0.contains("state 0001019: decision"), "{e}");
    }
}

#[cfg(test)]
mod reader_tests {
    use super::*;
    use crate::state;
    use glance_world::Action;

    /// A table of one visited state, its JSON edited by `edit`.
    fn edited(edit: impl Fn(&mut Value)) -> Result<QTable, QTableError> {
        let mut q = QTable::new(state::N_STATES, Action::COUNT);
        q.set(5, 3, 1.5);
        q.visit(5, 3);
        let mut doc: Value = serde_json::from_str(&qtable_json(&q)).unwrap();
        edit(&mut doc);
        parse_qtable("q.json", &doc.to_string())
    }

    fn first_state(doc: &mut Value) -> &mut Value {
        doc["states"]
            .as_object_mut()
            .unwrap()
            .values_mut()
            .next()
            .unwrap()
    }

    #[test]
    fn a_table_written_reads_back() {
        let q = edited(|_| {}).unwrap();
        assert_eq!((q.get(5, 3), q.visits(5, 3)), (1.5, 1));
    }

    #[test]
    fn unknown_actions_empty_tables_and_bad_visit_counts_are_refused() {
        let e = edited(|d| {
            first_state(d)["q"]["JUMP"] = json!(1.0);
        })
        .unwrap_err()
        .0;
        assert!(
            e.contains("q.json: state") && e.contains("unknown action \"JUMP\""),
            "{e}"
        );
        let e = edited(|d| d["states"] = json!({})).unwrap_err().0;
        assert!(e.contains("holds no state"), "{e}");
        let e = edited(|d| {
            let s = first_state(d);
            let name = s["action_visits"]
                .as_object()
                .unwrap()
                .keys()
                .next()
                .unwrap()
                .clone();
            s["action_visits"][&name] = json!(-3);
        })
        .unwrap_err()
        .0;
        assert!(e.contains("is -3, not a whole number ≥ 0"), "{e}");
        let e = edited(|d| {
            let s = first_state(d);
            let name = s["action_visits"]
                .as_object()
                .unwrap()
                .keys()
                .next()
                .unwrap()
                .clone();
            s["action_visits"][&name] = json!(1u64 << 40);
        })
        .unwrap_err()
        .0;
        assert!(e.contains("more than the 4294967295"), "{e}");
    }
}

#[cfg(test)]
mod road_tests {
    use super::*;

    /// A table over the road-user states of `sight` with a few visited states.
    fn table(layout: &Layout, codes: &[&str]) -> QTable {
        let mut q = QTable::new(layout.n_states(), layout.n_actions());
        for (i, code) in codes.iter().enumerate() {
            let s = layout.parse_state(code).unwrap();
            let a = (3 * i + 1) % layout.n_actions();
            q.set(s, a, 0.25 + i as f64);
            q.visit(s, a);
            q.visit(s, 0);
        }
        q
    }

    #[test]
    fn a_road_user_table_round_trips_with_its_layout_and_decisions() {
        for (sight, codes) in [
            (Sight::Cells(1), vec!["1010002@FR", "0001014@F", "1010009"]),
            (Sight::Cells(2), vec!["0010002@FR,4@F", "0001015@F"]),
            (Sight::Oracle, vec!["101000992999"]),
        ] {
            let layout = Layout::roads(sight);
            let q = table(&layout, &codes);
            let s = layout.parse_state(codes[0]).unwrap();
            let mut decisions: Decisions = vec![None; layout.n_states()];
            decisions[s] = Some(Decision {
                greedy: q.greedy(s),
                runner_up: 0,
                margin: 0.25,
                se_greedy: 0.5,
                se_runner_up: f64::INFINITY,
                decided: false,
            });
            for d in [Vec::new(), decisions] {
                let text = qtable_json_in(&layout, &q, &d);
                for code in &codes {
                    assert!(text.contains(&format!("\"{code}\"")), "{code}: {text}");
                }
                assert!(text.contains(&format!("\"sight\": \"{}\"", sight.name())));
                let back = parse_table("q.json", &text).unwrap();
                assert_eq!(back.layout, layout);
                assert_eq!(back.q, q);
                assert_eq!(back.decisions, d);
                // Written again, the same bytes.
                assert_eq!(qtable_json_in(&back.layout, &back.q, &back.decisions), text);
                // A reader of the paper's states says what the file holds.
                let e = parse_qtable("q.json", &text).map(|_| ()).unwrap_err().0;
                assert!(
                    e.contains("q.json: holds a Q-table over the states of a map with road users"),
                    "{e}"
                );
            }
        }
    }

    /// The message of a file that does not read (the table itself is not printed).
    fn err(text: &str) -> String {
        parse_table("q.json", text).map(|_| ()).unwrap_err().0
    }

    #[test]
    fn the_papers_file_is_unchanged_and_bad_road_files_are_refused_by_name() {
        let mut q = QTable::new(crate::state::N_STATES, glance_world::Action::COUNT);
        q.set(5, 3, 1.5);
        q.visit(5, 3);
        let paper = qtable_json_in(&Layout::Paper, &q, &[]);
        assert_eq!(paper, qtable_json(&q));
        assert!(!paper.contains("state_format") && !paper.contains("sight"));
        assert!(
            paper.starts_with(
                "{\n  \"format\": \"glance-qtable\",\n  \"version\": 1,\n  \"actions\""
            )
        );
        let layout = Layout::roads(Sight::Cells(1));
        let text = qtable_json_in(&layout, &table(&layout, &["0001014@F"]), &[]);
        let e = err(&text.replace("0001014@F", "0011004@FR"));
        assert!(
            e.contains(
                "state \"0011004@FR\" is not one of the states of a map with road users (sight k=1)"
            ),
            "{e}"
        );
        let e = err(&text.replace("\"road-users\"", "\"cars\""));
        assert!(e.contains("unknown state_format \"cars\""), "{e}");
        let e = err(&text.replace("\"k=1\"", "\"k=9\""));
        assert!(e.contains("q.json: sight: k = 9"), "{e}");
        // A k = 2 action in a k = 1 file.
        let e = err(&text.replacen("\"F+FL\": ", "\"F+FL+FF\": ", 1));
        assert!(
            e.contains("unknown action \"F+FL+FF\" for sight k=1"),
            "{e}"
        );
    }
}
