//! Reading a Q-table back as the paper's rule table (Table 2), and checking
//! which of Table 2's rows the agent found by itself.

use glance_learn::QTable;
use glance_world::{Action, Attention, Motor};

use crate::state;

/// One row of the paper's Table 2, in glance's encoding (SPEC §5, §10.4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Table2Row {
    /// The paper's rule number(s).
    pub rule: &'static str,
    /// The seven-digit state.
    pub state: &'static str,
    pub motor: Motor,
    pub attention: Attention,
    /// The paper's comment.
    pub situation: &'static str,
}

/// Table 2 (rows 4 and 5 merged, SPEC §10.4).
pub const TABLE2: [Table2Row; 4] = [
    Table2Row {
        rule: "1",
        state: "0001019",
        motor: Motor::F,
        attention: Attention(Some(glance_world::Location::FR)),
        situation: "two cells before a cross",
    },
    Table2Row {
        rule: "2",
        state: "1010002",
        motor: Motor::N,
        attention: Attention(Some(glance_world::Location::FR)),
        situation: "one cell before a cross, red",
    },
    Table2Row {
        rule: "3",
        state: "1010003",
        motor: Motor::F,
        attention: Attention::NULL,
        situation: "one cell before a cross, green",
    },
    Table2Row {
        rule: "4–5",
        state: "1011019",
        motor: Motor::F,
        attention: Attention::NULL,
        situation: "in the cross, and on straight roads",
    },
];

/// Whether a greedy policy matches one Table 2 row.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RowMatch {
    /// The agent ever updated a value in this state.
    pub visited: bool,
    /// Its greedy motor action is the row's.
    pub motor: bool,
    /// Its greedy attention is the row's.
    pub attention: bool,
}

impl RowMatch {
    /// Motor action and attention both match.
    pub fn full(&self) -> bool {
        self.motor && self.attention
    }
}

impl Table2Row {
    /// The state index of this row.
    pub fn state_index(&self) -> usize {
        state::parse(self.state).unwrap_or(0)
    }

    /// Compare the greedy action of `q` (lowest index on ties) with this row.
    pub fn check(&self, q: &QTable) -> RowMatch {
        let s = self.state_index();
        let visited = q.state_visits(s) > 0;
        let a = Action::from_index(q.greedy(s)).unwrap_or(Action {
            motor: Motor::N,
            attention: Attention::NULL,
        });
        RowMatch {
            visited,
            motor: visited && a.motor == self.motor,
            attention: visited && a.attention == self.attention,
        }
    }
}

/// Table 2 checked against `q`, row by row.
pub fn check_table2(q: &QTable) -> [RowMatch; 4] {
    TABLE2.map(|row| row.check(q))
}

/// One line of a learned rule table.
#[derive(Clone, Debug, PartialEq)]
pub struct RuleLine {
    pub state: usize,
    pub action: Action,
    pub q: f64,
    pub visits: u64,
}

/// The greedy rule of every visited state (lowest action index on ties), by state code.
pub fn rule_table(q: &QTable) -> Vec<RuleLine> {
    let mut lines: Vec<RuleLine> = (0..q.n_states())
        .filter(|&s| q.state_visits(s) > 0)
        .map(|s| {
            let a = q.greedy(s);
            RuleLine {
                state: s,
                action: Action::from_index(a).unwrap_or(Action {
                    motor: Motor::N,
                    attention: Attention::NULL,
                }),
                q: q.get(s, a),
                visits: q.state_visits(s),
            }
        })
        .collect();
    lines.sort_by_key(|l| state::format(l.state));
    lines
}

/// The learned rule table in the paper's format (Markdown), Table 2 rows marked.
pub fn format_rule_table(q: &QTable) -> String {
    let mut out = String::from(
        "| State | Action | Attention | Q-value | Visits | Table 2 |\n|---|---|---|---:|---:|---|\n",
    );
    for line in rule_table(q) {
        let code = state::format(line.state);
        let mark = match TABLE2.iter().find(|r| r.state == code) {
            Some(row) => {
                let m = row.check(q);
                if m.full() {
                    format!("rule {}: matched", row.rule)
                } else {
                    format!(
                        "rule {}: not matched (expects {}+{})",
                        row.rule, row.motor, row.attention
                    )
                }
            }
            None => String::new(),
        };
        out.push_str(&format!(
            "| {code} | {} | {} | {:.3} | {} | {mark} |\n",
            line.action.motor, line.action.attention, line.q, line.visits
        ));
    }
    for row in TABLE2 {
        if !row.check(q).visited {
            out.push_str(&format!(
                "| {} | – | – | – | 0 | rule {}: not matched (never visited) |\n",
                row.state, row.rule
            ));
        }
    }
    out
}
