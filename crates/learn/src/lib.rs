//! # glance-learn: the RL box of the paper's loop
//!
//! Tabular learning over a discrete state index and a discrete action index. It
//! knows nothing of driving, cells or pixels: the caller turns its world into a
//! state number and an action number, and a critic's reward into an `f64`.
//!
//! ```
//! use glance_learn::{Learner, Policy, QLearner, Schedule};
//! use rand::SeedableRng;
//!
//! let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
//! let policy = Policy::EpsilonGreedy(Schedule::Constant(0.1));
//! let mut agent = QLearner::new(2, 2, 0.5, 0.9, policy);
//! agent.begin_episode(0, 1);
//! for _ in 0..200 {
//!     let a = agent.act(0, &mut rng);
//!     let r = if a == 1 { 1.0 } else { 0.0 };
//!     agent.learn(0, a, r, 1);
//! }
//! assert_eq!(agent.q().greedy(0), 1);
//! ```

// Nothing that comes from a file, a flag or an image may panic the library.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

mod policy;
mod qtable;

pub use policy::{Policy, Schedule};
pub use qtable::{QTable, Scan};

use rand::Rng;

/// A learner of action values over discrete states and actions.
///
/// The episode loop calls [`Learner::begin_episode`] once per episode, then for
/// every step [`Learner::act`] and [`Learner::learn`].
pub trait Learner {
    /// Called at the start of episode `episode` of `episodes` (for schedules).
    fn begin_episode(&mut self, episode: usize, episodes: usize);
    /// Choose an action in state `s` with the exploration policy.
    fn act<R: Rng>(&mut self, s: usize, rng: &mut R) -> usize;
    /// Learn from the transition (s, a, r, s′).
    fn learn(&mut self, s: usize, a: usize, r: f64, s_next: usize);
    /// The learned action values.
    fn q(&self) -> &QTable;
}

/// Q-learning (the paper's eq. 5, bootstrapping from the next state):
/// Q(s, a) ← (1 − α) Q(s, a) + α (r + γ max_a′ Q(s′, a′)).
#[derive(Clone, Debug)]
pub struct QLearner {
    q: QTable,
    alpha: f64,
    gamma: f64,
    policy: Policy,
    /// The policy's parameter (ε or τ) for the current episode.
    param: f64,
    /// Updates made so far.
    updates: u64,
    /// The first update that made a value NaN or infinite.
    divergence: Option<Divergence>,
}

/// The first update that made a Q-value NaN or infinite.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Divergence {
    pub state: usize,
    pub action: usize,
    pub value: f64,
    /// 0-based index of the update (one update per learning step).
    pub update: u64,
}

impl QLearner {
    /// A learner with Q = 0 everywhere.
    pub fn new(
        n_states: usize,
        n_actions: usize,
        alpha: f64,
        gamma: f64,
        policy: Policy,
    ) -> QLearner {
        QLearner {
            q: QTable::new(n_states, n_actions),
            alpha,
            gamma,
            param: policy.schedule().value(0, 1),
            policy,
            updates: 0,
            divergence: None,
        }
    }

    /// Continue from a stored table, `updates` updates into the run.
    pub fn with_table(mut self, q: QTable, updates: u64) -> QLearner {
        self.q = q;
        self.updates = updates;
        self
    }

    /// The first update that made a value NaN or infinite, if any: the values
    /// after it are meaningless.
    pub fn divergence(&self) -> Option<Divergence> {
        self.divergence
    }

    /// The exploration parameter (ε or τ) in force this episode.
    pub fn exploration(&self) -> f64 {
        self.param
    }
}

impl Learner for QLearner {
    fn begin_episode(&mut self, episode: usize, episodes: usize) {
        self.param = self.policy.schedule().value(episode, episodes);
    }

    #[inline]
    fn act<R: Rng>(&mut self, s: usize, rng: &mut R) -> usize {
        self.policy.select(&self.q, s, self.param, rng)
    }

    #[inline]
    fn learn(&mut self, s: usize, a: usize, r: f64, s_next: usize) {
        let target = r + self.gamma * self.q.max(s_next);
        let v = (1.0 - self.alpha) * self.q.get(s, a) + self.alpha * target;
        if !v.is_finite() && self.divergence.is_none() {
            self.divergence = Some(Divergence {
                state: s,
                action: a,
                value: v,
                update: self.updates,
            });
        }
        self.q.set(s, a, v);
        self.q.visit(s, a);
        self.updates += 1;
    }

    fn q(&self) -> &QTable {
        &self.q
    }
}
