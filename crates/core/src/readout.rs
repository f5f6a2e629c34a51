//! Reading a Q-table back as the paper's rule table (Table 2), and checking
//! which of the configured rules the agent found by itself. The rules compared
//! with are the run's rules file ([`crate::setup::Setup::rules`]), by default
//! Table 2 from `rules/table2.toml`: Table 2 is written down once.

use glance_learn::{Agent, Decision, Learner, QTable};
use glance_world::Action;

use crate::critic::Rule;
use crate::state;

/// A Q-table that is not over the paper's states and actions, where only those make sense.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "the Q-table is {states} states × {actions} actions, not the paper's {} × {}: rule tables and Table 2 read only the paper's seven-digit states",
    state::N_STATES,
    Action::COUNT
)]
pub struct NotPaperShaped {
    pub states: usize,
    pub actions: usize,
}

/// A Q-table over the paper's 192 states × 28 actions, the only one Table 2 can be read from.
pub fn paper_shaped(q: &QTable) -> bool {
    q.n_states() == state::N_STATES && q.n_actions() == Action::COUNT
}

fn require_paper(q: &QTable) -> Result<(), NotPaperShaped> {
    if paper_shaped(q) {
        Ok(())
    } else {
        Err(NotPaperShaped {
            states: q.n_states(),
            actions: q.n_actions(),
        })
    }
}

/// Whether a greedy policy matches one rule.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RowMatch {
    /// The agent ever updated a value in this state.
    pub visited: bool,
    /// Its greedy motor action is the rule's.
    pub motor: bool,
    /// Its greedy attention is the rule's.
    pub attention: bool,
}

impl RowMatch {
    /// Motor action and attention both match.
    pub fn full(&self) -> bool {
        self.motor && self.attention
    }
}

/// The greedy action of a paper-shaped table in state `s` (lowest index on ties).
fn greedy_action(q: &QTable, s: usize) -> Result<Action, NotPaperShaped> {
    require_paper(q)?;
    Action::from_index(q.greedy(s)).ok_or(NotPaperShaped {
        states: q.n_states(),
        actions: q.n_actions(),
    })
}

/// Compare the greedy action of `q` (lowest index on ties) with `rule`.
pub fn check_rule(rule: &Rule, q: &QTable) -> Result<RowMatch, NotPaperShaped> {
    let a = greedy_action(q, rule.state)?;
    let visited = q.state_visits(rule.state) > 0;
    Ok(RowMatch {
        visited,
        motor: visited && a.motor == rule.action.motor,
        attention: visited && a.attention == rule.action.attention,
    })
}

/// `rules` checked against `q`, rule by rule.
pub fn check_rules(rules: &[Rule], q: &QTable) -> Result<Vec<RowMatch>, NotPaperShaped> {
    rules.iter().map(|r| check_rule(r, q)).collect()
}

/// Per state (by index), whether its greedy choice is decided or noise
/// (learn's [`Decision`]); empty when the learner kept no statistics.
pub type Decisions = Vec<Option<Decision>>;

/// The decision of every state of `agent`, or none at all when it keeps no
/// statistics (a model-free learner without `decision_stats`).
pub fn decisions_of(agent: &Agent) -> Decisions {
    let d: Decisions = (0..agent.q().n_states())
        .map(|s| agent.decision(s))
        .collect();
    if d.iter().all(Option::is_none) {
        Vec::new()
    } else {
        d
    }
}

/// One line of a learned rule table.
#[derive(Clone, Debug, PartialEq)]
pub struct RuleLine {
    pub state: usize,
    pub action: Action,
    pub q: f64,
    pub visits: u64,
    /// Q(greedy) − Q(runner-up), the runner-up the best other action (lowest index on ties).
    pub margin: f64,
    /// Whether the margin exceeds twice the standard error of the
    /// difference ([`Decision::decided`]); `None` without statistics.
    pub decided: Option<bool>,
}

/// The lead of the greedy action of `s` over the best other action.
fn margin(q: &QTable, s: usize) -> f64 {
    let row = q.row(s);
    let g = q.greedy(s);
    let next = row
        .iter()
        .enumerate()
        .filter(|&(a, _)| a != g)
        .map(|(_, &v)| v)
        .fold(f64::NEG_INFINITY, f64::max);
    if next.is_finite() { row[g] - next } else { 0.0 }
}

/// The greedy rule of every visited state (lowest action index on ties), by state code.
pub fn rule_table(q: &QTable) -> Result<Vec<RuleLine>, NotPaperShaped> {
    rule_table_decided(q, &[])
}

/// [`rule_table`] with each state's decision from `decisions` (by state
/// index; a state it does not cover reads as unknown).
pub fn rule_table_decided(
    q: &QTable,
    decisions: &[Option<Decision>],
) -> Result<Vec<RuleLine>, NotPaperShaped> {
    require_paper(q)?;
    let mut lines = Vec::new();
    for s in (0..q.n_states()).filter(|&s| q.state_visits(s) > 0) {
        let action = greedy_action(q, s)?;
        let decision = decisions.get(s).copied().flatten();
        lines.push(RuleLine {
            state: s,
            action,
            q: q.get(s, action.index()),
            visits: q.state_visits(s),
            margin: decision.map_or_else(|| margin(q, s), |d| d.margin),
            decided: decision.map(|d| d.decided),
        });
    }
    lines.sort_by_key(|l| state::format(l.state));
    Ok(lines)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::critic::{TABLE2_RULES, parse_rules, table2};

    /// Table 2 as SPEC §5 gives it, written here independently of `rules/table2.toml`.
    const SPEC_TABLE2: [(&str, &str, &str, &str, f64); 4] = [
        ("1", "0001019", "F", "FR", 3.0),
        ("2", "1010002", "N", "FR", 3.0),
        ("3", "1010003", "F", "N", 2.0),
        ("4–5", "1011019", "F", "N", 2.0),
    ];

    #[test]
    fn the_table2_file_holds_exactly_the_four_rows_of_the_spec() {
        let rules = parse_rules("rules/table2.toml", TABLE2_RULES).unwrap();
        assert_eq!(rules.len(), SPEC_TABLE2.len());
        for (rule, (label, st, motor, att, reward)) in rules.iter().zip(SPEC_TABLE2) {
            assert_eq!(rule.label, label);
            assert_eq!(state::format(rule.state), st);
            assert_eq!(rule.action.motor.name(), motor);
            assert_eq!(rule.action.attention.name(), att);
            assert_eq!(rule.reward, reward);
        }
        assert_eq!(table2(), rules);
    }

    #[test]
    fn a_table_of_other_shape_is_refused_not_read_as_zero() {
        let q = QTable::new(64, 4);
        let e = rule_table(&q).unwrap_err();
        assert!(e.to_string().contains("64 states × 4 actions"), "{e}");
        assert!(check_rules(&table2(), &q).is_err());
    }
}
