//! The critic (Fig. 1): the reward for an augmented action (SPEC §5).
//!
//! Two critics: the paper's designer rules (Table 2, read from a TOML file) and
//! a traffic critic that judges only consequences. Off-road earns
//! `off_road_reward` under both, replacing every other reward of the step, and
//! a collision with a road user `collision_reward` (it wins over off-road when
//! both happen in one step: a red-running car hit the agent as it tried to leave).
//! The world never pays: it only says what happened ([`StepOutcome`]).

use glance_world::{Action, Attention, Motor, StepOutcome};
use serde::Deserialize;

use std::borrow::Cow;

use crate::action::{ActionSpace, Look, PaperActions, Sight};
use crate::config::Config;
use crate::perception::{Perception, RoadView};
use crate::state;

/// The built-in rules: Table 2 of the paper, the file `rules/table2.toml`
/// (the one source of Table 2: the read-out's expectations come from it too),
/// built in from this crate's copy `crates/core/rules/table2.toml` so that the
/// crate builds from its own files (`tests/builtin_copies.rs` holds the copy
/// equal to the repository's file).
pub const TABLE2_RULES: &str = include_str!("../rules/table2.toml");

/// What the built-in rules file is called in messages.
pub const TABLE2_NAME: &str = "<built-in Table 2 rules>";

/// The built-in rules of a map with road users, the file `rules/road-users.toml`
/// (its states are those of [`RoadView`] with one attended cell), built in from
/// this crate's copy `crates/core/rules/road-users.toml` as Table 2 is.
pub const ROAD_USERS_RULES: &str = include_str!("../rules/road-users.toml");

/// What the built-in road-user rules file is called in messages.
pub const ROAD_USERS_NAME: &str = "<built-in road-user rules>";

/// One designer rule: in `state`, `action` earns `reward`.
#[derive(Clone, Debug, PartialEq)]
pub struct Rule {
    /// How tables name the rule: its `label` key, else its 1-based place in the file.
    pub label: String,
    pub state: usize,
    pub action: Action,
    pub reward: f64,
    /// The situation the rule is for (its `comment` key).
    pub comment: String,
}

/// A rules file that could not be read, with where and why.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct RulesError(pub String);

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RulesFile {
    #[serde(default)]
    rule: Vec<RuleEntry>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RuleEntry {
    #[serde(default)]
    label: Option<String>,
    state: toml::Spanned<String>,
    action: toml::Spanned<String>,
    attention: toml::Spanned<String>,
    reward: toml::Spanned<f64>,
    #[serde(default)]
    comment: String,
}

/// Parse a rules file of the paper's seven-digit states; `file` names it in error messages.
pub fn parse_rules(file: &str, src: &str) -> Result<Vec<Rule>, RulesError> {
    parse_rules_for(file, src, StateFormat::Paper)
}

/// The states a rules file names: the paper's seven digits, or the states of a
/// map with road users ([`RoadView`] of one attended cell).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StateFormat {
    /// Six occupancy digits and a sign digit 9, 2 or 3.
    Paper,
    /// Six occupancy digits, then `9` or `D@LOC` (see [`crate::perception::road`]).
    RoadUsers,
}

impl StateFormat {
    /// The state index of a printed state, if it is one.
    pub fn parse(self, code: &str) -> Option<usize> {
        match self {
            StateFormat::Paper => state::parse(code),
            StateFormat::RoadUsers => RoadView::new(Sight::Cells(1)).parse(code),
        }
    }

    /// A state index as printed.
    pub fn format(self, s: usize) -> String {
        match self {
            StateFormat::Paper => state::format(s),
            StateFormat::RoadUsers => RoadView::new(Sight::Cells(1)).format(s),
        }
    }

    /// Number of states.
    pub fn n_states(self) -> usize {
        match self {
            StateFormat::Paper => state::N_STATES,
            StateFormat::RoadUsers => RoadView::new(Sight::Cells(1)).n_states(),
        }
    }

    fn what(self) -> &'static str {
        match self {
            StateFormat::Paper => "a seven-digit state",
            StateFormat::RoadUsers => "a state of a map with road users",
        }
    }

    fn fix(self) -> &'static str {
        match self {
            StateFormat::Paper => {
                "write six occupancy digits 0/1 (FL FF FR L F R) and a sign digit 9, 2 or 3"
            }
            StateFormat::RoadUsers => {
                "write six occupancy digits 0/1 (FL FF FR L F R), then 9 (nothing attended) or D@LOC: the attended location and what is there, 9 nothing, 2 red or 3 green on a building, 4 car or 5 pedestrian on a road (e.g. 1010002@FR, 0001014@F)"
            }
        }
    }
}

/// Parse a rules file whose states are in `format`; `file` names it in error messages.
pub fn parse_rules_for(
    file: &str,
    src: &str,
    format: StateFormat,
) -> Result<Vec<Rule>, RulesError> {
    let at = |offset: usize, what: String, fix: &str| {
        let (line, col) = crate::config::line_col(src, offset);
        RulesError(format!("{file}:{line}:{col}: {what}; {fix}"))
    };
    let parsed: RulesFile = toml::from_str(src).map_err(|e| {
        let off = e.span().map_or(0, |s| s.start);
        at(
            off,
            e.message().trim().replace("field", "key"),
            "a rules file is a list of [[rule]] tables with state, action, attention, reward and an optional label and comment",
        )
    })?;
    let mut rules: Vec<Rule> = Vec::new();
    for (i, entry) in parsed.rule.into_iter().enumerate() {
        let s = entry.state.get_ref();
        let st = format.parse(s).ok_or_else(|| {
            at(
                entry.state.span().start,
                format!("state {s:?} is not {}", format.what()),
                format.fix(),
            )
        })?;
        let motor = Motor::parse(entry.action.get_ref()).ok_or_else(|| {
            at(
                entry.action.span().start,
                format!("unknown action {:?}", entry.action.get_ref()),
                "use one of F, TR, TL, N",
            )
        })?;
        let attention = Attention::parse(entry.attention.get_ref()).ok_or_else(|| {
            at(
                entry.attention.span().start,
                format!("unknown attention {:?}", entry.attention.get_ref()),
                "use one of FL, FF, FR, L, F, R, N",
            )
        })?;
        let reward = *entry.reward.get_ref();
        if !reward.is_finite() {
            return Err(at(
                entry.reward.span().start,
                format!("reward {reward} is not finite"),
                "give a finite number",
            ));
        }
        if rules.iter().any(|r| r.state == st) {
            return Err(at(
                entry.state.span().start,
                format!("a second rule for state {s}"),
                "give each state at most one rule",
            ));
        }
        rules.push(Rule {
            label: entry.label.unwrap_or_else(|| (i + 1).to_string()),
            state: st,
            action: Action { motor, attention },
            reward,
            comment: entry.comment,
        });
    }
    Ok(rules)
}

/// Table 2 of the paper, from the built-in rules file.
pub fn table2() -> Vec<Rule> {
    // The built-in file is checked by a test; it cannot fail to parse.
    parse_rules(TABLE2_NAME, TABLE2_RULES).unwrap_or_default()
}

/// A typed action as one number, for the rule critic's comparison.
#[inline(always)]
fn key(motor: Motor, look: Look) -> u16 {
    (motor as u16) << 8 | look.0 as u16
}

/// The rewards of a critic, as configuration keys.
#[derive(Clone, Debug, PartialEq)]
pub enum Critic {
    /// The paper's designer rules (Table 2).
    Rules {
        /// Per state: the rule's action (motor and look as one key) and reward.
        table: Vec<Option<(u16, f64)>>,
        wrong: f64,
        default: f64,
        off_road: f64,
        collision: f64,
        /// The same rewards, compiled for the paper's 28 actions (see [`Payoff`]).
        paper: Vec<f64>,
    },
    /// Consequences only: moving, stopping, red lights, attention cost.
    Traffic {
        move_reward: f64,
        stop: f64,
        red_light: f64,
        /// Added once per attended cell (0 when the agent does not choose: the oracle).
        per_cell: f64,
        off_road: f64,
        collision: f64,
    },
}

impl Critic {
    /// The rule critic for `rules` over the paper's states, with the rewards of `config`.
    pub fn rules(rules: &[Rule], config: &Config) -> Critic {
        Critic::rules_over(rules, config, state::N_STATES)
    }

    /// The rule critic for `rules` over states `0..n_states` (the rules' states
    /// must be below it), with the rewards of `config`.
    pub fn rules_over(rules: &[Rule], config: &Config, n_states: usize) -> Critic {
        let mut table = vec![None; n_states];
        for r in rules.iter().filter(|r| r.state < n_states) {
            table[r.state] = Some((
                key(r.action.motor, Look::attention(r.action.attention)),
                r.reward,
            ));
        }
        let mut critic = Critic::Rules {
            table,
            wrong: config.wrong_rule_reward,
            default: config.default_reward,
            off_road: config.off_road_reward,
            collision: config.collision_reward,
            paper: Vec::new(),
        };
        let paper = Payoff::tabulate(&critic, &PaperActions, n_states);
        if let Critic::Rules { paper: p, .. } = &mut critic {
            *p = paper;
        }
        critic
    }

    /// The traffic critic with the rewards of `config`; `chooses` is false for
    /// an agent that does not choose its attention (the oracle: no cost).
    pub fn traffic(config: &Config, chooses: bool) -> Critic {
        Critic::Traffic {
            move_reward: config.move_reward,
            stop: config.stop_reward,
            red_light: config.red_light_reward,
            per_cell: if chooses {
                config.attention_reward
            } else {
                0.0
            },
            off_road: config.off_road_reward,
            collision: config.collision_reward,
        }
    }

    /// The reward for the action (`motor`, `look`) taken in state `s`, whose move did `out`.
    #[inline(always)]
    pub fn reward(&self, s: usize, motor: Motor, look: Look, out: StepOutcome) -> f64 {
        match self {
            Critic::Rules {
                table,
                wrong,
                default,
                off_road,
                collision,
                ..
            } => {
                if out.collision {
                    *collision
                } else if out.off_road {
                    *off_road
                } else {
                    match table[s] {
                        Some((k, rr)) if k == key(motor, look) => rr,
                        Some(_) => *wrong,
                        None => *default,
                    }
                }
            }
            Critic::Traffic {
                move_reward,
                stop,
                red_light,
                per_cell,
                off_road,
                collision,
            } => {
                if out.collision {
                    return *collision;
                }
                if out.off_road {
                    return *off_road;
                }
                let mut r = if motor == Motor::N {
                    *stop
                } else {
                    *move_reward
                };
                if out.red_light {
                    r += red_light;
                }
                let cells = look.count();
                if cells > 0 {
                    r += per_cell * f64::from(cells);
                }
                r
            }
        }
    }
}

/// A critic compiled for one action space: every reward it can pay, by
/// state, action index and whether the move ran a red light, so that the
/// step loop looks a reward up instead of working it out. Built from
/// [`Critic::reward`] itself, so the two cannot disagree.
#[derive(Clone, Debug, PartialEq)]
pub struct Payoff<'a> {
    /// `[(s × stride + a) × 2 + red]`.
    table: Cow<'a, [f64]>,
    /// Actions per state in the table, or 0 when the reward does not depend on the state.
    stride: usize,
    off_road: f64,
    collision: f64,
}

impl<'a> Payoff<'a> {
    /// `critic` compiled for `actions` over states `0..n_states`.
    pub fn new<A: ActionSpace>(critic: &'a Critic, actions: &A, n_states: usize) -> Payoff<'a> {
        let collision = match critic {
            Critic::Rules { collision, .. } | Critic::Traffic { collision, .. } => *collision,
        };
        match critic {
            Critic::Rules {
                paper, off_road, ..
            } if actions.n_actions() == PaperActions.n_actions()
                && (0..PaperActions.n_actions())
                    .all(|a| actions.decode(a) == PaperActions.decode(a))
                && paper.len() == n_states * actions.n_actions() * 2 =>
            {
                Payoff {
                    table: Cow::Borrowed(paper),
                    stride: actions.n_actions(),
                    off_road: *off_road,
                    collision,
                }
            }
            Critic::Rules { off_road, .. } => Payoff {
                table: Cow::Owned(Payoff::tabulate(critic, actions, n_states)),
                stride: actions.n_actions(),
                off_road: *off_road,
                collision,
            },
            Critic::Traffic { off_road, .. } => Payoff {
                table: Cow::Owned(Payoff::tabulate(critic, actions, 1)),
                stride: 0,
                off_road: *off_road,
                collision,
            },
        }
    }

    /// Every reward of `critic` for `actions` in states `0..n_states`, red or not.
    fn tabulate<A: ActionSpace>(critic: &Critic, actions: &A, n_states: usize) -> Vec<f64> {
        let mut out = Vec::with_capacity(n_states * actions.n_actions() * 2);
        for s in 0..n_states {
            for a in 0..actions.n_actions() {
                let (motor, look) = actions.decode(a);
                for red in [false, true] {
                    let outcome = StepOutcome {
                        red_light: red,
                        signal_entry: red,
                        ..StepOutcome::default()
                    };
                    out.push(critic.reward(s, motor, look, outcome));
                }
            }
        }
        out
    }

    /// The reward for action index `a` taken in state `s`, whose move did `out`.
    #[inline(always)]
    pub fn reward(&self, s: usize, a: usize, out: StepOutcome) -> f64 {
        if out.off_road | out.collision {
            if out.collision {
                self.collision
            } else {
                self.off_road
            }
        } else {
            self.table[(s * self.stride + a) * 2 + out.red_light as usize]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn act(s: &str) -> (Motor, Look) {
        let a = Action::parse(s).unwrap();
        (a.motor, Look::attention(a.attention))
    }

    fn pay(critic: &Critic, s: usize, a: &str, out: StepOutcome) -> f64 {
        let (m, l) = act(a);
        critic.reward(s, m, l, out)
    }

    #[test]
    fn table2_file_parses_to_four_rules() {
        let rules = parse_rules("table2.toml", TABLE2_RULES).unwrap();
        assert_eq!(rules.len(), 4);
        assert_eq!(state::format(rules[1].state), "1010002");
        assert_eq!(rules[1].action.to_string(), "N+FR");
    }

    #[test]
    fn rule_critic_pays_the_rule_the_wrong_action_and_the_default() {
        let cfg = Config::default();
        let critic = Critic::rules(&parse_rules("t", TABLE2_RULES).unwrap(), &cfg);
        let s = state::parse("0001019").unwrap();
        let ok = StepOutcome::default();
        assert_eq!(pay(&critic, s, "F+FR", ok), 3.0);
        assert_eq!(pay(&critic, s, "F+N", ok), -1.0);
        let other = state::parse("1110009").unwrap();
        assert_eq!(pay(&critic, other, "TR+N", ok), 0.0);
        let off = StepOutcome {
            off_road: true,
            ..StepOutcome::default()
        };
        assert_eq!(pay(&critic, s, "F+FR", off), -2.0);
    }

    #[test]
    fn traffic_critic_judges_consequences() {
        let critic = Critic::traffic(&Config::default(), true);
        let s = 0;
        let ok = StepOutcome::default();
        assert_eq!(pay(&critic, s, "F+N", ok), 1.0);
        assert_eq!(pay(&critic, s, "N+N", ok), -0.5);
        assert_eq!(pay(&critic, s, "N+FR", ok), -0.55);
        let red = StepOutcome {
            red_light: true,
            signal_entry: true,
            ..StepOutcome::default()
        };
        assert_eq!(pay(&critic, s, "F+FR", red), 1.0 - 10.0 - 0.05);
        let off = StepOutcome {
            off_road: true,
            ..StepOutcome::default()
        };
        assert_eq!(pay(&critic, s, "TR+FR", off), -2.0);
    }

    #[test]
    fn compiled_payoffs_pay_what_the_critics_pay() {
        use crate::action::{SetActions, Sight};
        let rules = Critic::rules(&table2(), &Config::default());
        let traffic = Critic::traffic(&Config::default(), true);
        let sets = SetActions::new(Sight::Cells(2));
        for critic in [&rules, &traffic] {
            let paper = Payoff::new(critic, &PaperActions, state::N_STATES);
            for s in 0..state::N_STATES {
                for a in 0..Action::COUNT {
                    let (m, l) = PaperActions.decode(a);
                    for (off_road, red_light) in [(false, false), (false, true), (true, false)] {
                        let out = StepOutcome {
                            off_road,
                            red_light,
                            signal_entry: red_light,
                            ..StepOutcome::default()
                        };
                        let want = critic.reward(s, m, l, out);
                        assert_eq!(paper.reward(s, a, out).to_bits(), want.to_bits());
                    }
                }
            }
        }
        let on_sets = Payoff::new(&traffic, &sets, 64 * 9);
        for a in 0..sets.n_actions() {
            let (m, l) = sets.decode(a);
            let out = StepOutcome {
                red_light: true,
                signal_entry: true,
                ..StepOutcome::default()
            };
            assert_eq!(on_sets.reward(7, a, out), traffic.reward(7, m, l, out));
        }
    }

    #[test]
    fn rules_errors_name_file_line_and_column() {
        let bad = "[[rule]]\nstate = \"0001014\"\naction = \"F\"\nattention = \"FR\"\nreward = 3\n";
        let e = parse_rules("my.toml", bad).unwrap_err().0;
        assert!(e.starts_with("my.toml:2:9: state \"0001014\""), "{e}");
        let dup = format!(
            "{}{}",
            "[[rule]]\nstate = \"0001019\"\naction = \"F\"\nattention = \"FR\"\nreward = 3\n",
            "[[rule]]\nstate = \"0001019\"\naction = \"N\"\nattention = \"N\"\nreward = 1\n"
        );
        let e = parse_rules("my.toml", &dup).unwrap_err().0;
        assert!(
            e.starts_with("my.toml:7:9: a second rule for state 0001019"),
            "{e}"
        );
        let e = parse_rules(
            "my.toml",
            "[[rule]]\nstate = \"0001019\"\naction = \"JUMP\"\nattention = \"FR\"\nreward = 3\n",
        )
        .unwrap_err()
        .0;
        assert!(
            e.contains("my.toml:3:10: unknown action \"JUMP\"; use one of F, TR, TL, N"),
            "{e}"
        );
        let e = parse_rules("my.toml", "[[rule]]\nstate = \"0001019\"\nactoin = \"F\"\n")
            .unwrap_err()
            .0;
        assert!(e.starts_with("my.toml:3:1: unknown key `actoin`"), "{e}");
    }
}
