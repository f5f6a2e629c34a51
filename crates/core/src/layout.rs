//! What the rows and columns of a saved Q-table are: the paper's 192
//! seven-digit states × 28 actions, or, on a map with other road users, the
//! states of [`RoadView`] for a sight × that sight's attention sets.
//!
//! `qtable.json`, the rule tables, the run page and `glance rules` read a
//! table through its layout, so that a road-user run is saved and read back
//! like a paper run, its states in their printed form (`1010002@FR`).

use glance_world::Motor;

use crate::action::{ActionSpace, Look, PaperActions, SetActions, Sight};
use crate::critic::{Rule, StateFormat};
use crate::perception::Perception;
use crate::perception::road::RoadView;
use crate::state;

/// The states and actions of a Q-table.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Layout {
    /// The paper's seven-digit states and 28 actions (symbolic and visual runs).
    Paper,
    /// A map with road users: [`RoadView`]'s states and the sets of `sight`.
    Roads(Box<RoadLayout>),
}

/// The states and actions of a road-user run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RoadLayout {
    view: RoadView,
    actions: SetActions,
}

impl Layout {
    /// The layout of a road-user run with `sight`.
    pub fn roads(sight: Sight) -> Layout {
        Layout::Roads(Box::new(RoadLayout {
            view: RoadView::new(sight),
            actions: SetActions::new(sight),
        }))
    }

    /// The sight of the agent whose table this is (the paper's: one cell).
    pub fn sight(&self) -> Sight {
        match self {
            Layout::Paper => Sight::Cells(1),
            Layout::Roads(r) => r.view.sight(),
        }
    }

    /// Whether these are the paper's states and actions.
    pub fn is_paper(&self) -> bool {
        matches!(self, Layout::Paper)
    }

    /// The format the states of this layout's rules files are written in.
    pub fn rules_format(&self) -> StateFormat {
        match self {
            Layout::Paper => StateFormat::Paper,
            Layout::Roads(_) => StateFormat::RoadUsers,
        }
    }

    /// Number of states.
    pub fn n_states(&self) -> usize {
        match self {
            Layout::Paper => state::N_STATES,
            Layout::Roads(r) => r.view.n_states(),
        }
    }

    /// Number of actions.
    pub fn n_actions(&self) -> usize {
        match self {
            Layout::Paper => PaperActions.n_actions(),
            Layout::Roads(r) => r.actions.n_actions(),
        }
    }

    /// A state as a person reads it (`1010002`, `1010002@FR`).
    pub fn format_state(&self, s: usize) -> String {
        match self {
            Layout::Paper => state::format(s),
            Layout::Roads(r) => r.view.format(s),
        }
    }

    /// Parse [`Layout::format_state`].
    pub fn parse_state(&self, code: &str) -> Option<usize> {
        match self {
            Layout::Paper => state::parse(code),
            Layout::Roads(r) => r.view.parse(code),
        }
    }

    /// An action as a person reads it (`N+FR`, `F+FR+F`).
    pub fn action_name(&self, a: usize) -> String {
        match self {
            Layout::Paper => PaperActions.name(a),
            Layout::Roads(r) => r.actions.name(a),
        }
    }

    /// Parse [`Layout::action_name`].
    pub fn parse_action(&self, name: &str) -> Option<usize> {
        match self {
            Layout::Paper => PaperActions.parse(name),
            Layout::Roads(r) => r.actions.parse(name),
        }
    }

    /// The motor action and the attended cells of action `a` (`a < n_actions()`).
    pub fn decode(&self, a: usize) -> (Motor, Look) {
        match self {
            Layout::Paper => PaperActions.decode(a),
            Layout::Roads(r) => r.actions.decode(a),
        }
    }

    /// What the states are, for messages: `the paper's seven-digit states`,
    /// `the states of a map with road users (sight k=1)`.
    pub fn describe(&self) -> String {
        match self {
            Layout::Paper => "the paper's seven-digit states".into(),
            Layout::Roads(r) => format!(
                "the states of a map with road users (sight {})",
                r.view.sight().name()
            ),
        }
    }

    /// Whether `n_states × n_actions` is this layout's shape.
    pub fn fits(&self, n_states: usize, n_actions: usize) -> bool {
        n_states == self.n_states() && n_actions == self.n_actions()
    }

    /// A rule's state and action as indices of this layout, `None` when the
    /// rule's state does not exist here. Rules files on a map with road users
    /// are written in the one-cell states (`1010002@FR`); a run with more
    /// cells holds the same state when it attended that one cell alone, and
    /// the oracle (which always sees all six) holds none of them.
    pub fn rule_cell(&self, rule: &Rule) -> Option<(usize, usize)> {
        match self {
            Layout::Paper => Some((rule.state, rule.action.index())),
            Layout::Roads(r) => {
                let code = StateFormat::RoadUsers.format(rule.state);
                let s = r.view.parse(&code)?;
                let a = r.actions.parse(&rule.action.to_string())?;
                Some((s, a))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::critic::parse_rules_for;

    #[test]
    fn rules_of_one_cell_land_on_the_same_states_and_actions_at_every_sight() {
        let rules = parse_rules_for(
            "road-users.toml",
            crate::critic::ROAD_USERS_RULES,
            StateFormat::RoadUsers,
        )
        .unwrap();
        let one = Layout::roads(Sight::Cells(1));
        let two = Layout::roads(Sight::Cells(2));
        for rule in &rules {
            // At k = 1 the indices are the rule's own.
            assert_eq!(one.rule_cell(rule), Some((rule.state, rule.action.index())));
            let (s, a) = two.rule_cell(rule).unwrap();
            assert_eq!(two.format_state(s), one.format_state(rule.state));
            assert_eq!(two.action_name(a), rule.action.to_string());
        }
        assert!(
            rules
                .iter()
                .all(|r| Layout::roads(Sight::Oracle).rule_cell(r).is_none())
        );
        assert_eq!(Layout::Paper.n_states(), state::N_STATES);
        assert!(one.fits(64 * 19, 28) && !one.fits(state::N_STATES, 28));
        assert_eq!(
            one.describe(),
            "the states of a map with road users (sight k=1)"
        );
    }
}
