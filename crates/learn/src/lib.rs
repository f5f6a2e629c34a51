//! # glance-learn: the RL box of the paper's loop
//!
//! The "RL" box of Fig. 1: tabular learning over a discrete state index and a
//! discrete action index. It knows nothing of driving, cells or pixels: the
//! caller (the core's one training loop) turns its world into a state number
//! and an action number, and a critic's reward into an `f64`. A leaf of the
//! workspace: it depends on no other glance crate, and only the core uses it.
//!
//! An [`Agent`] is made from one [`AgentParams`] (method, step size, discount,
//! exploration, initial values), checked once by [`Agent::new`]. The episode
//! loop drives it through the [`Learner`] trait. Beside learning it can say how
//! sure it is: [`Agent::pair_stats`] gives the standard error of each Q(s, a),
//! [`Agent::decision`] whether a state's greedy action is decided or noise.
//!
//! ```
//! use glance_learn::{Agent, AgentParams, Learner, Method, Policy, Schedule, StepSize};
//! use rand::SeedableRng;
//!
//! let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
//! for method in [
//!     Method::QLearning,
//!     Method::Sarsa,
//!     Method::DoubleQ,
//!     Method::DynaQ { planning_steps: 5 },
//! ] {
//!     let params = AgentParams {
//!         method,
//!         step_size: StepSize::Constant(0.5),
//!         policy: Policy::EpsilonGreedy(Schedule::Constant(0.1)),
//!         track_stats: true,
//!         ..AgentParams::default()
//!     };
//!     let mut agent = Agent::new(&params, 2, 2)?;
//!     agent.begin_episode(0, 1);
//!     for _ in 0..200 {
//!         let a = agent.act(0, &mut rng);
//!         let r = if a == 1 { 1.0 } else { 0.0 };
//!         agent.learn(0, a, r, 1, &mut rng);
//!     }
//!     assert_eq!(agent.q().greedy(0), 1);
//!     assert!(agent.decision(0).is_some_and(|d| d.decided));
//! }
//! # Ok::<(), glance_learn::LearnError>(())
//! ```

// Nothing that comes from a file, a flag or an image may panic the library.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

mod agent;
mod hidden;
mod model;
mod params;
mod policy;
mod qtable;
mod queue;
mod stats;

pub use agent::{Agent, AgentState, Divergence, FORBIDDEN};
pub use hidden::{HiddenState, Outcome, Outcomes};
pub use model::{Model, ModelState, PairState, Successor};
pub use params::{AgentParams, LearnError, Method, Param, StepSize};
pub use policy::{Policy, Schedule};
pub use qtable::{QTable, Scan};
pub use stats::{Decision, Moments, PairStats};

use rand::Rng;

/// A learner of action values over discrete states and actions.
///
/// The episode loop calls [`Learner::begin_episode`] once per episode, then for
/// every step [`Learner::act`] and [`Learner::learn`], then [`Learner::end_episode`].
pub trait Learner {
    /// Called at the start of episode `episode` of `episodes` (for schedules).
    fn begin_episode(&mut self, episode: usize, episodes: usize);
    /// Choose an action in state `s` with the exploration policy.
    fn act<R: Rng>(&mut self, s: usize, rng: &mut R) -> usize;
    /// Learn from the transition (s, a, r, s′). On-policy methods choose the
    /// next action here, with `rng`, and [`Learner::act`] returns it;
    /// model-based methods plan here, with `rng`.
    fn learn<R: Rng>(&mut self, s: usize, a: usize, r: f64, s_next: usize, rng: &mut R);
    /// Called after the last step of an episode. Methods that learn from whole
    /// episodes ([`Method::MonteCarlo`]) update here; the others do nothing.
    fn end_episode(&mut self) {}
    /// True for learners that learn from the world's hidden state
    /// ([`Method::Asymmetric`]): the loop then calls [`Learner::see_hidden`].
    fn wants_hidden(&self) -> bool {
        false
    }
    /// The world's hidden state, as a key, after a reset and after every step
    /// (before [`Learner::learn`] of that step). Only when learning.
    fn see_hidden(&mut self, _key: u64) {}
    /// True for learners that also learn from the looks they did not take
    /// ([`Learner::learn_counterfactual`]).
    fn wants_counterfactuals(&self) -> bool {
        false
    }
    /// After [`Learner::learn`] of (s, a, r, s′): what action `a` (same motor,
    /// another look) would have given in the same step, its reward `r` and
    /// state `s_next`. The world after the step is the one [`Learner::see_hidden`] named.
    fn learn_counterfactual(&mut self, _s: usize, _a: usize, _r: f64, _s_next: usize) {}
    /// After the step's [`Learner::learn_counterfactual`] calls: what action
    /// `a` (the step's motor) would have brought from state `s`, a percept the
    /// agent could have had at this step had it looked elsewhere one step
    /// before (the world is the one it stood in). Learned by the critic only.
    fn learn_critic(&mut self, _s: usize, _a: usize, _r: f64, _s_next: usize) {}
    /// True for learners that take their targets' expectation over the
    /// step's light flips ([`Learner::see_outcomes`]).
    fn wants_outcomes(&self) -> bool {
        false
    }
    /// After [`Learner::see_hidden`] of a step and before its
    /// [`Learner::learn`]: the outcomes the step's flips could have had
    /// ([`Outcomes`]), the one that happened among them. Valid for the step's
    /// [`Learner::learn`], [`Learner::learn_counterfactual`] and
    /// [`Learner::learn_critic`] calls.
    fn see_outcomes(&mut self, _outcomes: &Outcomes) {}
    /// The greedy action in `s` (evaluation): ties toward the lowest index.
    /// Agents that do not choose every part of their action draw the rest with `rng`.
    fn greedy<R: Rng>(&self, s: usize, _rng: &mut R) -> usize {
        self.q().greedy(s)
    }
    /// The learned action values (the ones the greedy policy reads).
    fn q(&self) -> &QTable;
}
