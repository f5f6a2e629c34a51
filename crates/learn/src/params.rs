//! What an agent is told before it learns: its method, step sizes, discount,
//! exploration and initial values, in one struct that is checked once, when
//! the agent is made ([`crate::Agent::new`]); and the typed errors of this crate.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::{Policy, Schedule};

/// How the agent turns a transition into an update.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Method {
    /// Q(s, a) ← (1 − α) Q(s, a) + α (r + γ maxₐ′ Q(s′, a′)) (the paper's eq. 5, corrected).
    QLearning,
    /// On-policy: the target uses the action the policy takes next.
    Sarsa,
    /// The target is the policy's expectation of Q(s′, ·).
    ExpectedSarsa,
    /// Two tables; each update picks one at random, chooses a′ by it and
    /// values a′ by the other, which removes Q-learning's maximisation bias.
    DoubleQ,
    /// Watkins's Q(λ): replacing eligibility traces, cut after an exploratory action.
    QLambda {
        /// Trace decay λ, in [0, 1].
        lambda: f64,
    },
    /// Dyna-Q: the Q-learning update of every real step, then
    /// `planning_steps` updates of pairs (s, a) drawn uniformly among those
    /// seen so far, each toward r̄(s, a) + γ maxₐ′ Q(s′, a′) with s′ drawn
    /// from the model's counts of the pair's next states (see [`crate::Model`]).
    DynaQ {
        /// Planning updates per real step; 0 is Q-learning, bit for bit.
        planning_steps: u32,
    },
    /// Prioritized sweeping: the Q-learning update of every real step, then
    /// up to `planning_steps` expected updates Q(s, a) ← (1 − α) Q(s, a) + α B(s, a),
    /// with B(s, a) = r̄(s, a) + γ Σₛ′ p̂(s′ | s, a) maxₐ′ Q(s′, a′) the model's
    /// backed-up value, of the pairs whose |B − Q| is largest. A pair enters the
    /// queue when its |B − Q| exceeds `threshold`: after a real step the pair
    /// itself, and, whenever an update changes maxₐ Q(s, a), every pair seen to
    /// lead to s (its predecessors); after a planning update the pair itself
    /// again if its remaining |B − Q| still exceeds the threshold (α < 1
    /// leaves some). Ties in priority go to the lower pair index s × actions + a.
    PrioritizedSweeping {
        /// Planning updates per real step, at most; 0 is Q-learning, bit for bit.
        planning_steps: u32,
        /// Priority threshold θ ≥ 0: pairs with |B − Q| ≤ θ are not queued.
        threshold: f64,
    },
    /// Every-visit on-policy Monte-Carlo control: nothing is learned during an
    /// episode; at its end ([`crate::Learner::end_episode`]) every step's pair
    /// moves toward the discounted return that followed it,
    /// Gₜ = rₜ + γ rₜ₊₁ + … + γ^(T−1−t) r_T−1 + γ^(T−t) V(s_T), in time order,
    /// with the configured step size (per-pair ω = 1 makes Q(s, a) the running
    /// mean of its returns). The time limit is not a terminal state, so the
    /// return past it is bootstrapped with V(s_T) = the behaviour's expectation
    /// of Q(s_T, ·) (the convention of the trainer and of the exact solver's
    /// Monte-Carlo fixed point); the behaviour is the configured policy in Q.
    MonteCarlo,
    /// Asymmetric learning (a privileged critic): beside the agent's table
    /// Q(s, a) over what it perceives, a critic H(x, a) over the world's full
    /// state x = (world key, s), which the caller gives after every reset and
    /// step ([`crate::Learner::see_hidden`]) and the agent never acts on. Every
    /// step both move toward one target, y = r + γ V(x′), with V(x′) the
    /// behaviour's expectation of H(x′, ·) (the behaviour is the configured
    /// policy in Q): H by TD on the full state, which is Markov, so it tends to
    /// the behaviour's true values; Q by the configured step size, so it tends
    /// to the mean of r + γ V^μ(x′) over the world states behind each percept,
    /// the fixed point of Monte-Carlo control with the low spread of a one-step
    /// target. H uses the same step-size schedule as Q, with its own per-pair
    /// counts. The greedy policy, evaluation and read-out use Q alone.
    Asymmetric {
        /// Also learn, every step, from the looks not taken: the caller gives,
        /// for each other action with the same motor, the reward and percept
        /// it would have brought in the same step
        /// ([`crate::Learner::learn_counterfactual`]; the world moved as it
        /// did, since a look does not move it); and the critic learns the
        /// step's motor from the percepts the agent could have had at this
        /// step had it looked elsewhere one step before
        /// ([`crate::Learner::learn_critic`]), which the agent's table does
        /// not count (they are not where it stood).
        counterfactual_looks: bool,
        /// Take each target's expectation over the phases the lights could
        /// have come to in the step instead of the ones they came to: the
        /// caller gives, after every step, each outcome with its world key,
        /// percepts, and how many of the lights read flipped, stayed or are
        /// read for the first time ([`crate::Learner::see_outcomes`]), and
        /// V(x′) becomes Σₒ pₒ V(x′ₒ), pₒ = p^flipped (1 − p)^stayed ½^new
        /// with p the flip probability the critic has measured from the
        /// flips it read, (flips + 1) / (reads + 2). The flips are
        /// independent of what the agent does, so over the lights read
        /// before the step the expectation has (as p is learned) the
        /// sampled target's mean; ½ for a light read for the first time
        /// takes its phase as independent of where the agent is. A target
        /// with an outcome whose row was never met is the sampled one.
        expected_flips: bool,
    },
}

impl Method {
    /// True for the learners that keep a model of their transitions.
    pub fn is_model_based(&self) -> bool {
        matches!(
            self,
            Method::DynaQ { .. } | Method::PrioritizedSweeping { .. }
        )
    }

    /// Planning updates per real step (0 for model-free methods).
    pub fn planning_steps(&self) -> u32 {
        match *self {
            Method::DynaQ { planning_steps }
            | Method::PrioritizedSweeping { planning_steps, .. } => planning_steps,
            _ => 0,
        }
    }
}

/// The step size α of each update.
///
/// Episodes are counted from 0 (`e`) of `E`, as [`crate::Learner::begin_episode`]
/// gives them; the episode schedules reach their end value in the last episode.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum StepSize {
    /// α in every update (the paper's, with α = 0.3), α ∈ (0, 1].
    Constant(f64),
    /// Per pair: the n-th update of (s, a), counting real and planning updates,
    /// has αₙ = 1 / n^ω, ω ∈ (0.5, 1] (so α₁ = 1; ω = 1 makes Q(s, a) the
    /// running mean of its targets). Q(λ)'s traces move each traced pair with
    /// that pair's current αₙ; Double Q counts the updates of a pair in either table.
    /// With bootstrapping ω = 1 is slow (Q-learning's error can fall as slowly
    /// as n^−(1−γ): Szepesvári 1997, Even-Dar and Mansour 2003); ω around
    /// 0.7–0.8 learns this crate's test chain far faster.
    PerPair {
        /// The exponent ω, in (0.5, 1]: the range where Σ αₙ diverges and Σ αₙ² converges.
        omega: f64,
    },
    /// Per episode, linear: αₑ = start + (end − start) · e / (E − 1), then `end`
    /// (αₑ = start when E = 1). Both in (0, 1].
    Linear {
        /// α in the first episode.
        start: f64,
        /// α in the last episode.
        end: f64,
    },
    /// Per episode, geometric: αₑ = start · (end / start)^(e / (E − 1)), then
    /// `end` (αₑ = start when E = 1), with the power from a portable
    /// implementation. Both in (0, 1].
    Exponential {
        /// α in the first episode.
        start: f64,
        /// α in the last episode.
        end: f64,
    },
}

impl StepSize {
    /// The α of every update in episode `episode` of `episodes`; `None` for
    /// [`StepSize::PerPair`], whose α depends on the pair (see [`StepSize::nth`]).
    pub fn episode_value(&self, episode: usize, episodes: usize) -> Option<f64> {
        let x = if episodes <= 1 {
            0.0
        } else {
            (episode as f64 / (episodes - 1) as f64).min(1.0)
        };
        match *self {
            StepSize::Constant(a) => Some(a),
            StepSize::PerPair { .. } => None,
            StepSize::Linear { start, end } => Some(if x >= 1.0 {
                end
            } else {
                start + (end - start) * x
            }),
            StepSize::Exponential { start, end } => Some(if x >= 1.0 {
                end
            } else {
                start * libm::pow(end / start, x)
            }),
        }
    }

    /// The α of the `n`-th update (n ≥ 1) of a pair under [`StepSize::PerPair`]
    /// with exponent `omega`: 1/n exactly when ω = 1.
    #[inline]
    pub fn nth(omega: f64, n: u32) -> f64 {
        let n = f64::from(n.max(1));
        if omega == 1.0 {
            1.0 / n
        } else {
            libm::pow(n, -omega)
        }
    }
}

/// Everything an agent needs to know before it learns. [`Default`] is the
/// paper's setting (SPEC §6): Q-learning, α = 0.3, γ = 0.9, ε-greedy with ε
/// falling linearly from 1.0 to 0.02 over the first 80% of the episodes, Q = 0;
/// and no target statistics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AgentParams {
    /// How transitions become updates (and, for model-based methods, planning).
    pub method: Method,
    /// The step size α of each update, real or planned.
    pub step_size: StepSize,
    /// The discount factor γ, in [0, 1).
    pub gamma: f64,
    /// The exploration policy and the schedule of its ε or τ: ε in [0, 1],
    /// τ in (0, ∞), the schedule's fraction in [0, 1].
    pub policy: Policy,
    /// Every Q(s, a) before learning; finite. Above what can be earned it is optimistic.
    pub q_init: f64,
    /// Model-free methods: keep, per (s, a), the running mean and variance of
    /// the TD targets and the sum of their squared weights, so that
    /// [`crate::Agent::pair_stats`] and [`crate::Agent::decision`] can say
    /// whether a greedy choice is decided or noise. Bookkeeping only: no value
    /// and no random draw changes. Model-based methods always can (their model
    /// holds what is needed), whatever this says.
    ///
    /// Off by default: in the paper's loop it costs about 5% of the steps per
    /// second (`cargo bench -p glance --bench steps`, fastest of 5–6
    /// interleaved runs at load 2–9: rule critic 28.1–28.6 → 26.4–27.0 M steps/s,
    /// traffic critic 25.8–26.1 → 24.7–24.9), more than the 5% it was allowed.
    pub track_stats: bool,
}

impl Default for AgentParams {
    fn default() -> AgentParams {
        AgentParams {
            method: Method::QLearning,
            step_size: StepSize::Constant(0.3),
            gamma: 0.9,
            policy: Policy::EpsilonGreedy(Schedule::Linear {
                start: 1.0,
                end: 0.02,
                fraction: 0.8,
            }),
            q_init: 0.0,
            track_stats: false,
        }
    }
}

/// A parameter of [`AgentParams`], as errors name it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Param {
    /// [`StepSize::Constant`]'s α, or the start of an episode schedule.
    Alpha,
    /// The end of an episode schedule of α.
    AlphaEnd,
    /// [`StepSize::PerPair`]'s ω.
    Omega,
    /// [`AgentParams::gamma`].
    Gamma,
    /// [`Method::QLambda`]'s λ.
    Lambda,
    /// [`Method::PrioritizedSweeping`]'s θ.
    Threshold,
    /// [`AgentParams::q_init`].
    QInit,
    /// ε in the first episode (or always, when constant).
    EpsilonStart,
    /// ε at the end of its schedule.
    EpsilonEnd,
    /// The fraction of the episodes over which ε changes.
    EpsilonDecay,
    /// τ in the first episode (or always, when constant).
    TauStart,
    /// τ at the end of its schedule.
    TauEnd,
    /// The fraction of the episodes over which τ changes.
    TauDecay,
}

impl Param {
    /// The parameter's name, in snake case.
    pub fn name(self) -> &'static str {
        match self {
            Param::Alpha => "alpha",
            Param::AlphaEnd => "alpha_end",
            Param::Omega => "omega",
            Param::Gamma => "gamma",
            Param::Lambda => "lambda",
            Param::Threshold => "threshold",
            Param::QInit => "q_init",
            Param::EpsilonStart => "epsilon_start",
            Param::EpsilonEnd => "epsilon_end",
            Param::EpsilonDecay => "epsilon_decay",
            Param::TauStart => "tau_start",
            Param::TauEnd => "tau_end",
            Param::TauDecay => "tau_decay",
        }
    }
}

impl fmt::Display for Param {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Everything this crate refuses, and why.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LearnError {
    /// A parameter outside its range.
    #[error("{param} = {value} is outside {allowed}")]
    Parameter {
        /// Which parameter.
        param: Param,
        /// The value given.
        value: f64,
        /// The allowed range, e.g. `(0, 1]`.
        allowed: &'static str,
    },
    /// An agent cannot have this many states and actions.
    #[error("an agent of {n_states} states × {n_actions} actions: {why}")]
    Shape {
        /// States asked for.
        n_states: usize,
        /// Actions asked for.
        n_actions: usize,
        /// What is wrong with them.
        why: &'static str,
    },
    /// [`crate::Agent::with_forced`] refused the groups: only Q-learning chooses within groups.
    #[error("forced action groups need the Q-learning method; this agent's is {0:?}")]
    ForcedMethod(Method),
    /// [`crate::Agent::with_forced`] refused the groups: there are none.
    #[error("no forced action groups were given; give at least one")]
    NoGroups,
    /// [`crate::Agent::with_forced`] refused the groups: group `0` is empty.
    #[error("forced action group {0} is empty; every group needs an action")]
    EmptyGroup(usize),
    /// [`crate::Agent::with_forced`] refused the groups: an action is not one of the agent's.
    #[error(
        "forced action group {group} holds action {action}; this agent has actions 0..{n_actions}"
    )]
    GroupAction {
        /// The group's index.
        group: usize,
        /// The action out of range.
        action: usize,
        /// The agent's number of actions.
        n_actions: usize,
    },
    /// [`crate::Agent::restore`] refused a stored state whose shape differs from the agent's.
    #[error(
        "its tables are {stored_states} × {stored_actions}, this agent's {n_states} × {n_actions}"
    )]
    StateShape {
        /// States of the stored tables.
        stored_states: usize,
        /// Actions of the stored tables.
        stored_actions: usize,
        /// States of the agent.
        n_states: usize,
        /// Actions of the agent.
        n_actions: usize,
    },
    /// [`crate::Agent::restore`] refused a stored state that lacks a part the
    /// agent's method needs, or holds one it has no use for.
    #[error("it {what}; this agent's method {method:?} {needs}")]
    StateParts {
        /// What the state holds (or lacks).
        what: String,
        /// The agent's method.
        method: Method,
        /// What the method needs instead.
        needs: String,
    },
    /// [`crate::Agent::restore`] refused a stored state with a number that is NaN, infinite or out of range.
    #[error("{0}")]
    StateValue(String),
    /// [`crate::Agent::restore`] refused a stored state whose counts disagree with one another.
    #[error("{0}")]
    StateCounts(String),
}

/// A check of one parameter against its range.
type Check = fn(Param, f64) -> Result<(), LearnError>;

fn check(param: Param, value: f64, ok: bool, allowed: &'static str) -> Result<(), LearnError> {
    if ok {
        Ok(())
    } else {
        Err(LearnError::Parameter {
            param,
            value,
            allowed,
        })
    }
}

fn unit_open_closed(param: Param, v: f64) -> Result<(), LearnError> {
    check(param, v, v > 0.0 && v <= 1.0, "(0, 1]")
}

fn unit_closed(param: Param, v: f64) -> Result<(), LearnError> {
    check(param, v, (0.0..=1.0).contains(&v), "[0, 1]")
}

fn positive(param: Param, v: f64) -> Result<(), LearnError> {
    check(
        param,
        v,
        v > 0.0 && v.is_finite(),
        "(0, ∞): a temperature must be positive",
    )
}

impl AgentParams {
    /// Check every parameter; the error names the first one out of range and its range.
    pub fn validate(&self) -> Result<(), LearnError> {
        match self.step_size {
            StepSize::Constant(a) => unit_open_closed(Param::Alpha, a)?,
            StepSize::PerPair { omega } => {
                check(Param::Omega, omega, omega > 0.5 && omega <= 1.0, "(0.5, 1]")?
            }
            StepSize::Linear { start, end } | StepSize::Exponential { start, end } => {
                unit_open_closed(Param::Alpha, start)?;
                unit_open_closed(Param::AlphaEnd, end)?;
            }
        }
        check(
            Param::Gamma,
            self.gamma,
            (0.0..1.0).contains(&self.gamma),
            "[0, 1)",
        )?;
        match self.method {
            Method::QLambda { lambda } => unit_closed(Param::Lambda, lambda)?,
            Method::PrioritizedSweeping { threshold, .. } => check(
                Param::Threshold,
                threshold,
                threshold >= 0.0 && threshold.is_finite(),
                "[0, ∞)",
            )?,
            _ => {}
        }
        check(
            Param::QInit,
            self.q_init,
            self.q_init.is_finite(),
            "the finite numbers",
        )?;
        let (start, end, decay, range): (_, _, _, Check) = match self.policy {
            Policy::EpsilonGreedy(_) => (
                Param::EpsilonStart,
                Param::EpsilonEnd,
                Param::EpsilonDecay,
                unit_closed,
            ),
            Policy::Softmax(_) => (Param::TauStart, Param::TauEnd, Param::TauDecay, positive),
        };
        match *self.policy.schedule() {
            Schedule::Constant(v) => range(start, v)?,
            Schedule::Linear {
                start: a,
                end: b,
                fraction,
            } => {
                range(start, a)?;
                range(end, b)?;
                unit_closed(decay, fraction)?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_is_the_papers_and_valid() {
        let p = AgentParams::default();
        p.validate().unwrap();
        assert_eq!(p.method, Method::QLearning);
        assert_eq!(p.step_size, StepSize::Constant(0.3));
        assert_eq!((p.gamma, p.q_init), (0.9, 0.0));
        assert_eq!(p.policy.schedule().value(0, 2000), 1.0);
        assert_eq!(p.policy.schedule().value(1600, 2000), 0.02);
    }

    #[test]
    fn out_of_range_parameters_name_themselves_and_their_range() {
        let d = AgentParams::default();
        let greedy = |s| Policy::EpsilonGreedy(s);
        for (p, want) in [
            (
                AgentParams {
                    step_size: StepSize::Constant(0.0),
                    ..d
                },
                "alpha = 0 is outside (0, 1]",
            ),
            (
                AgentParams {
                    step_size: StepSize::Constant(f64::NAN),
                    ..d
                },
                "alpha = NaN is outside (0, 1]",
            ),
            (
                AgentParams {
                    step_size: StepSize::PerPair { omega: 0.5 },
                    ..d
                },
                "omega = 0.5 is outside (0.5, 1]",
            ),
            (
                AgentParams {
                    step_size: StepSize::Exponential {
                        start: 0.5,
                        end: 0.0,
                    },
                    ..d
                },
                "alpha_end = 0 is outside (0, 1]",
            ),
            (
                AgentParams {
                    step_size: StepSize::Linear {
                        start: 1.5,
                        end: 0.1,
                    },
                    ..d
                },
                "alpha = 1.5 is outside (0, 1]",
            ),
            (
                AgentParams { gamma: 1.0, ..d },
                "gamma = 1 is outside [0, 1)",
            ),
            (
                AgentParams {
                    method: Method::QLambda { lambda: 1.1 },
                    ..d
                },
                "lambda = 1.1 is outside [0, 1]",
            ),
            (
                AgentParams {
                    method: Method::PrioritizedSweeping {
                        planning_steps: 3,
                        threshold: -1.0,
                    },
                    ..d
                },
                "threshold = -1 is outside [0, ∞)",
            ),
            (
                AgentParams {
                    q_init: f64::INFINITY,
                    ..d
                },
                "q_init = inf is outside the finite numbers",
            ),
            (
                AgentParams {
                    policy: greedy(Schedule::Constant(2.0)),
                    ..d
                },
                "epsilon_start = 2 is outside [0, 1]",
            ),
            (
                AgentParams {
                    policy: greedy(Schedule::Linear {
                        start: 1.0,
                        end: 0.0,
                        fraction: 1.5,
                    }),
                    ..d
                },
                "epsilon_decay = 1.5 is outside [0, 1]",
            ),
            (
                AgentParams {
                    policy: Policy::Softmax(Schedule::Linear {
                        start: 1.0,
                        end: 0.0,
                        fraction: 0.5,
                    }),
                    ..d
                },
                "tau_end = 0 is outside (0, ∞): a temperature must be positive",
            ),
        ] {
            assert_eq!(p.validate().unwrap_err().to_string(), want);
        }
    }

    #[test]
    fn episode_schedules_run_from_start_to_end() {
        let lin = StepSize::Linear {
            start: 0.5,
            end: 0.1,
        };
        let exp = StepSize::Exponential {
            start: 0.5,
            end: 0.1,
        };
        for s in [lin, exp] {
            assert_eq!(s.episode_value(0, 11), Some(0.5));
            assert_eq!(s.episode_value(10, 11), Some(0.1));
            assert_eq!(s.episode_value(50, 11), Some(0.1));
            assert_eq!(s.episode_value(0, 1), Some(0.5));
        }
        assert!((lin.episode_value(5, 11).unwrap() - 0.3).abs() < 1e-15);
        // The geometric mean of 0.5 and 0.1 halfway.
        assert!((exp.episode_value(5, 11).unwrap() - 0.05f64.sqrt()).abs() < 1e-15);
        assert_eq!(StepSize::Constant(0.3).episode_value(7, 9), Some(0.3));
        assert_eq!(StepSize::PerPair { omega: 1.0 }.episode_value(0, 1), None);
        assert_eq!(StepSize::nth(1.0, 4), 0.25);
        assert_eq!(StepSize::nth(0.5 + 0.25, 16), 0.125);
        assert_eq!(StepSize::nth(0.8, 1), 1.0);
    }
}
