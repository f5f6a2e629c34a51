//! Reading a Q-table back as the paper's rule table (Table 2), and checking
//! which of the configured rules the agent found by itself. The rules compared
//! with are the run's rules file ([`crate::setup::Setup::rules`]), by default
//! Table 2 from `rules/table2.toml`: Table 2 is written down once.

use glance_learn::{Agent, Decision, Learner, QTable};
use glance_world::{Action, Motor};

use crate::action::Look;
use crate::critic::Rule;
use crate::layout::Layout;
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

/// A Q-table whose shape is not that of the layout it is read through.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "the Q-table is {states} states × {actions} actions, not the {want_states} × {want_actions} of {layout}"
)]
pub struct WrongShape {
    pub states: usize,
    pub actions: usize,
    pub want_states: usize,
    pub want_actions: usize,
    /// What the layout's states are ([`Layout::describe`]).
    pub layout: String,
}

fn require(layout: &Layout, q: &QTable) -> Result<(), WrongShape> {
    if layout.fits(q.n_states(), q.n_actions()) {
        Ok(())
    } else {
        Err(WrongShape {
            states: q.n_states(),
            actions: q.n_actions(),
            want_states: layout.n_states(),
            want_actions: layout.n_actions(),
            layout: layout.describe(),
        })
    }
}

/// [`check_rule`] for a table of any layout: the rule's state and action are
/// found in the layout ([`Layout::rule_cell`]); a rule whose state the layout
/// does not hold is never visited. On [`Layout::Paper`] it is [`check_rule`].
pub fn check_rule_in(layout: &Layout, rule: &Rule, q: &QTable) -> Result<RowMatch, WrongShape> {
    require(layout, q)?;
    let Some((s, a)) = layout.rule_cell(rule) else {
        return Ok(RowMatch::default());
    };
    let visited = q.state_visits(s) > 0;
    let (motor, look) = layout.decode(q.greedy(s));
    let (want_motor, want_look) = layout.decode(a);
    Ok(RowMatch {
        visited,
        motor: visited && motor == want_motor,
        attention: visited && look == want_look,
    })
}

/// `rules` checked against a table of `layout`, rule by rule.
pub fn check_rules_in(
    layout: &Layout,
    rules: &[Rule],
    q: &QTable,
) -> Result<Vec<RowMatch>, WrongShape> {
    rules.iter().map(|r| check_rule_in(layout, r, q)).collect()
}

/// One line of a learned rule table of any layout.
#[derive(Clone, Debug, PartialEq)]
pub struct LayoutLine {
    pub state: usize,
    /// The greedy action's index, motor action and attended cells.
    pub action: usize,
    pub motor: Motor,
    pub look: Look,
    pub q: f64,
    pub visits: u64,
    /// Q(greedy) − Q(runner-up).
    pub margin: f64,
    /// Whether the greedy choice is decided; `None` without statistics.
    pub decided: Option<bool>,
}

/// [`rule_table_decided`] for a table of any layout, sorted by printed state.
pub fn rule_table_in(
    layout: &Layout,
    q: &QTable,
    decisions: &[Option<Decision>],
) -> Result<Vec<LayoutLine>, WrongShape> {
    require(layout, q)?;
    let mut lines: Vec<(String, LayoutLine)> = (0..q.n_states())
        .filter(|&s| q.state_visits(s) > 0)
        .map(|s| {
            let a = q.greedy(s);
            let (motor, look) = layout.decode(a);
            let decision = decisions.get(s).copied().flatten();
            let line = LayoutLine {
                state: s,
                action: a,
                motor,
                look,
                q: q.get(s, a),
                visits: q.state_visits(s),
                margin: decision.map_or_else(|| margin(q, s), |d| d.margin),
                decided: decision.map(|d| d.decided),
            };
            (layout.format_state(s), line)
        })
        .collect();
    lines.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(lines.into_iter().map(|(_, l)| l).collect())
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
    fn the_layout_read_out_is_the_papers_on_its_states_and_reads_road_user_rules() {
        use crate::action::Sight;
        use crate::critic::{ROAD_USERS_RULES, StateFormat, parse_rules_for};
        // The paper's: the same matches and lines as the paper-only functions.
        let mut q = QTable::new(state::N_STATES, Action::COUNT);
        let s = state::parse("1010002").unwrap();
        q.set(s, Action::parse("N+FR").unwrap().index(), 1.0);
        q.visit(s, 0);
        let t = state::parse("0001019").unwrap();
        q.set(t, Action::parse("N+FR").unwrap().index(), 1.0);
        q.visit(t, 0);
        assert_eq!(
            check_rules_in(&Layout::Paper, &table2(), &q).unwrap(),
            check_rules(&table2(), &q).unwrap()
        );
        let paper = rule_table(&q).unwrap();
        let any = rule_table_in(&Layout::Paper, &q, &[]).unwrap();
        assert_eq!(paper.len(), any.len());
        for (p, a) in paper.iter().zip(&any) {
            assert_eq!(
                (p.state, p.action.index(), p.q, p.visits),
                (a.state, a.action, a.q, a.visits)
            );
        }
        // A road-user table: rule 2 (red at FR: N+FR) matched, rule 1c not visited.
        let rules = parse_rules_for("r.toml", ROAD_USERS_RULES, StateFormat::RoadUsers).unwrap();
        let layout = Layout::roads(Sight::Cells(1));
        let mut q = QTable::new(layout.n_states(), layout.n_actions());
        let red = layout.parse_state("1010002@FR").unwrap();
        q.set(red, layout.parse_action("N+FR").unwrap(), 2.0);
        q.visit(red, 0);
        let m = check_rules_in(&layout, &rules, &q).unwrap();
        let of = |label: &str| m[rules.iter().position(|r| r.label == label).unwrap()];
        assert!(of("2").full());
        assert!(!of("1c").visited);
        let lines = rule_table_in(&layout, &q, &[]).unwrap();
        assert_eq!(lines.len(), 1);
        assert_eq!(
            (lines[0].motor, lines[0].look.name()),
            (Motor::N, "FR".to_string())
        );
        // A table of the wrong shape names both shapes.
        let e = check_rules_in(&layout, &rules, &QTable::new(192, 28)).unwrap_err();
        assert!(
            e.to_string().contains("192 states × 28 actions, not the 1216 × 28 of the states of a map with road users (sight k=1)"),
            "{e}"
        );
    }

    #[test]
    fn a_table_of_other_shape_is_refused_not_read_as_zero() {
        let q = QTable::new(64, 4);
        let e = rule_table(&q).unwrap_err();
        assert!(e.to_string().contains("64 states × 4 actions"), "{e}");
        assert!(check_rules(&table2(), &q).is_err());
    }
}
