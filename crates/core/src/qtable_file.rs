//! `qtable.json`: a learned table of the paper's states and actions, each
//! visited state by its seven-digit code and its values and visits by action
//! name, and, when the learner kept decision statistics (`decision_stats`, or
//! a model-based learner), whether its greedy choice is decided (`decision`).

use std::path::Path;

use glance_learn::{Decision, QTable};
use glance_world::Action;
use serde_json::{Map, Value, json};

use crate::io::read_text;
use crate::readout::Decisions;
use crate::state;

/// The format name and version written into every Q-table file.
pub const QTABLE_FORMAT: &str = "glance-qtable";
/// The Q-table file version this build reads and writes.
pub const QTABLE_VERSION: u64 = 1;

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
    let names: Vec<String> = Action::all().map(|a| a.to_string()).collect();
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
        states.insert(state::format(s), entry);
    }
    let doc = json!({
        "format": QTABLE_FORMAT,
        "version": QTABLE_VERSION,
        "actions": names,
        "states": states,
    });
    let mut text = serde_json::to_string_pretty(&doc).unwrap_or_default();
    text.push('\n');
    text
}

/// Read a `qtable.json` back; every problem names the file.
pub fn read_qtable(path: &Path) -> Result<QTable, QTableError> {
    let text = read_text(path)
        .map_err(|e| QTableError(format!("{}: cannot read the Q-table: {e}", path.display())))?;
    parse_qtable(&path.display().to_string(), &text)
}

/// Read a `qtable.json` back with its decisions (empty when it holds none).
pub fn read_qtable_decisions(path: &Path) -> Result<(QTable, Decisions), QTableError> {
    let text = read_text(path)
        .map_err(|e| QTableError(format!("{}: cannot read the Q-table: {e}", path.display())))?;
    parse_qtable_decisions(&path.display().to_string(), &text)
}

/// Parse the text of a `qtable.json`; `name` names it in every error.
pub fn parse_qtable(name: &str, text: &str) -> Result<QTable, QTableError> {
    parse_qtable_decisions(name, text).map(|(q, _)| q)
}

/// [`parse_qtable`] with the decisions the file holds (empty when none).
pub fn parse_qtable_decisions(name: &str, text: &str) -> Result<(QTable, Decisions), QTableError> {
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
    let states = doc
        .get("states")
        .and_then(Value::as_object)
        .ok_or_else(|| bad("the Q-table has no \"states\" object"))?;
    if states.is_empty() {
        return Err(bad(
            "the Q-table holds no state (a run writes every state it visited)",
        ));
    }
    let mut values = vec![0.0; state::N_STATES * Action::COUNT];
    let mut visits = vec![0u32; state::N_STATES * Action::COUNT];
    let mut decisions: Decisions = vec![None; state::N_STATES];
    for (code, entry) in states {
        let s = state::parse(code)
            .ok_or_else(|| bad(&format!("state {code:?} is not a seven-digit state")))?;
        let qv = entry.get("q").and_then(Value::as_object);
        let nv = entry.get("action_visits").and_then(Value::as_object);
        let (Some(qv), Some(nv)) = (qv, nv) else {
            return Err(bad(&format!(
                "state {code} lacks \"q\" or \"action_visits\""
            )));
        };
        for key in qv.keys().chain(nv.keys()) {
            if Action::parse(key).is_none() {
                return Err(bad(&format!(
                    "state {code}: unknown action {key:?}; actions are a motor (F, TR, TL, N), `+` and an attention (FL, FF, FR, L, F, R, N)"
                )));
            }
        }
        for a in Action::all() {
            let name = a.to_string();
            let v = qv
                .get(&name)
                .and_then(Value::as_f64)
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(&format!("state {code}: no finite number for action {name}")))?;
            let n = match nv.get(&name) {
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
            values[s * Action::COUNT + a.index()] = v;
            visits[s * Action::COUNT + a.index()] = u32::try_from(n).map_err(|_| {
                bad(&format!(
                    "state {code}: the visit count of action {name} is {n}, more than the {} a table counts",
                    u32::MAX
                ))
            })?;
        }
        if let Some(d) = entry.get("decision") {
            decisions[s] = Some(
                parse_decision(d, &values[s * Action::COUNT..][..Action::COUNT])
                    .map_err(|what| bad(&format!("state {code}: decision: {what}")))?,
            );
        }
    }
    let q = QTable::from_parts(state::N_STATES, Action::COUNT, values, visits)
        .ok_or_else(|| bad("the Q-table has the wrong shape"))?;
    if decisions.iter().all(Option::is_none) {
        decisions.clear();
    }
    Ok((q, decisions))
}

/// A state's `decision` object, its greedy action the row's (lowest index on ties).
fn parse_decision(d: &Value, row: &[f64]) -> Result<Decision, String> {
    let runner = d
        .get("runner_up")
        .and_then(Value::as_str)
        .ok_or("no \"runner_up\" action name")?;
    let runner_up = Action::parse(runner)
        .ok_or_else(|| format!("unknown runner-up action {runner:?}"))?
        .index();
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
