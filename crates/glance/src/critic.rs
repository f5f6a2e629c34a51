//! The critic (Fig. 1): the reward for an augmented action (SPEC §5).
//!
//! Two critics: the paper's designer rules (Table 2, read from a TOML file) and
//! a traffic critic that judges only consequences. Off-road earns
//! `off_road_reward` under both, replacing every other reward of the step.

use std::fmt;

use glance_world::{Action, Motor, StepOutcome};
use serde::Deserialize;

use crate::config::Config;
use crate::state;

/// The built-in rules: Table 2 of the paper (the same file as `rules/table2.toml`).
pub const TABLE2_RULES: &str = include_str!("../../../rules/table2.toml");

/// One designer rule: in `state`, `action` earns `reward`.
#[derive(Clone, Debug, PartialEq)]
pub struct Rule {
    pub state: usize,
    pub action: Action,
    pub reward: f64,
    pub comment: String,
}

/// A rules file that could not be read, with where and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RulesError(pub String);

impl fmt::Display for RulesError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for RulesError {}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RulesFile {
    #[serde(default)]
    rule: Vec<RuleEntry>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RuleEntry {
    state: toml::Spanned<String>,
    action: toml::Spanned<String>,
    attention: toml::Spanned<String>,
    reward: toml::Spanned<f64>,
    #[serde(default)]
    comment: String,
}

/// Parse a rules file; `file` names it in error messages.
pub fn parse_rules(file: &str, src: &str) -> Result<Vec<Rule>, RulesError> {
    let at = |offset: usize, what: String, fix: &str| {
        let (line, col) = crate::config::line_col(src, offset);
        RulesError(format!("{file}:{line}:{col}: {what}; {fix}"))
    };
    let parsed: RulesFile = toml::from_str(src).map_err(|e| {
        let off = e.span().map_or(0, |s| s.start);
        at(
            off,
            e.message().trim().replace("field", "key"),
            "a rules file is a list of [[rule]] tables with state, action, attention, reward and an optional comment",
        )
    })?;
    let mut rules: Vec<Rule> = Vec::new();
    for entry in parsed.rule {
        let s = entry.state.get_ref();
        let st = state::parse(s).ok_or_else(|| {
            at(
                entry.state.span().start,
                format!("state {s:?} is not a seven-digit state"),
                "write six occupancy digits 0/1 (FL FF FR L F R) and a sign digit 9, 2 or 3",
            )
        })?;
        let motor = Motor::parse(entry.action.get_ref()).ok_or_else(|| {
            at(
                entry.action.span().start,
                format!("unknown action {:?}", entry.action.get_ref()),
                "use one of F, TR, TL, N",
            )
        })?;
        let attention =
            glance_world::Attention::parse(entry.attention.get_ref()).ok_or_else(|| {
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
            state: st,
            action: Action { motor, attention },
            reward,
            comment: entry.comment,
        });
    }
    Ok(rules)
}

/// The rewards of a critic, as configuration keys.
#[derive(Clone, Debug, PartialEq)]
pub enum Critic {
    /// The paper's designer rules (Table 2).
    Rules {
        /// Per state: the rule's action index and reward.
        table: Vec<Option<(u8, f64)>>,
        wrong: f64,
        default: f64,
        off_road: f64,
    },
    /// Consequences only: moving, stopping, red lights, attention cost.
    Traffic {
        move_reward: f64,
        stop: f64,
        red_light: f64,
        attention: f64,
        off_road: f64,
    },
}

impl Critic {
    /// The rule critic for `rules`, with the rewards of `config`.
    pub fn rules(rules: &[Rule], config: &Config) -> Critic {
        let mut table = vec![None; state::N_STATES];
        for r in rules {
            table[r.state] = Some((r.action.index() as u8, r.reward));
        }
        Critic::Rules {
            table,
            wrong: config.wrong_rule_reward,
            default: config.default_reward,
            off_road: config.off_road_reward,
        }
    }

    /// The traffic critic with the rewards of `config`.
    pub fn traffic(config: &Config) -> Critic {
        Critic::Traffic {
            move_reward: config.move_reward,
            stop: config.stop_reward,
            red_light: config.red_light_reward,
            attention: config.attention_reward,
            off_road: config.off_road_reward,
        }
    }

    /// The reward for action `a` (index) taken in state `s` with outcome `out`.
    #[inline]
    pub fn reward(&self, s: usize, a: usize, out: StepOutcome) -> f64 {
        match self {
            Critic::Rules {
                table,
                wrong,
                default,
                off_road,
            } => {
                if out.off_road {
                    *off_road
                } else {
                    match table[s] {
                        Some((ra, rr)) if ra as usize == a => rr,
                        Some(_) => *wrong,
                        None => *default,
                    }
                }
            }
            Critic::Traffic {
                move_reward,
                stop,
                red_light,
                attention,
                off_road,
            } => {
                if out.off_road {
                    return *off_road;
                }
                let motor = a / glance_world::Attention::COUNT;
                let mut r = if motor == Motor::N as usize {
                    *stop
                } else {
                    *move_reward
                };
                if out.red_light {
                    r += red_light;
                }
                if a % glance_world::Attention::COUNT != glance_world::Attention::NULL.index() {
                    r += attention;
                }
                r
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn act(s: &str) -> usize {
        Action::parse(s).unwrap().index()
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
        assert_eq!(critic.reward(s, act("F+FR"), ok), 3.0);
        assert_eq!(critic.reward(s, act("F+N"), ok), -1.0);
        let other = state::parse("1110009").unwrap();
        assert_eq!(critic.reward(other, act("TR+N"), ok), 0.0);
        let off = StepOutcome {
            off_road: true,
            ..StepOutcome::default()
        };
        assert_eq!(critic.reward(s, act("F+FR"), off), -2.0);
    }

    #[test]
    fn traffic_critic_judges_consequences() {
        let critic = Critic::traffic(&Config::default());
        let s = 0;
        let ok = StepOutcome::default();
        assert_eq!(critic.reward(s, act("F+N"), ok), 1.0);
        assert_eq!(critic.reward(s, act("N+N"), ok), -0.5);
        assert_eq!(critic.reward(s, act("N+FR"), ok), -0.55);
        let red = StepOutcome {
            red_light: true,
            signal_entry: true,
            ..StepOutcome::default()
        };
        assert_eq!(critic.reward(s, act("F+FR"), red), 1.0 - 10.0 - 0.05);
        let off = StepOutcome {
            off_road: true,
            ..StepOutcome::default()
        };
        assert_eq!(critic.reward(s, act("TR+FR"), off), -2.0);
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
