//! The asymmetric learner's critic ([`crate::Method::Asymmetric`]): action
//! values over the *world's* state, which the agent does not perceive, beside
//! the agent's own table over what it perceives.
//!
//! The caller names the world's hidden state by a number (a key) after every
//! reset and every step ([`crate::Learner::see_hidden`]); a row of this table
//! is one (world key, agent state) pair met so far, numbered in the order met,
//! so that the table, its saved form and a resumed run are the same on every
//! machine. The agent's state belongs in the row because the policy acts on it:
//! (world, percept) is what the next step depends on.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use crate::LearnError;

/// Rows of values over (world key, agent state), with per-pair update counts,
/// and per pair of the agent's (state, action) the count-weighted sum of the
/// values of the rows behind it, Σₓ n(x, a) H(x, a), from which the agent's
/// Q(s, a) is read: the mean of H(·, a) over the world states met with s,
/// each as often as the pair was taken there.
#[derive(Clone, Debug, Default)]
pub(crate) struct Hidden {
    n_actions: usize,
    index: HashMap<(u64, u32), u32>,
    rows: Vec<(u64, u32)>,
    values: Vec<f64>,
    counts: Vec<u32>,
    /// Per entry: the updates that count in the agent's Q (not those of
    /// [`Hidden::update_critic`]), the weights of `sums`.
    taken: Vec<u32>,
    sums: Vec<f64>,
    q_init: f64,
    /// The world key before the last step, and after it.
    pub(crate) before: u64,
    pub(crate) after: u64,
    /// This step's V(x) (the behaviour's expectation of H(x, ·) before the
    /// step's updates), which the targets' statistics are centred on.
    pub(crate) baseline: f64,
    /// This step's outcomes of the light flips (empty: the targets are
    /// sampled), and the probability of each.
    pub(crate) outcomes: Outcomes,
    pub(crate) probs: Vec<f64>,
    /// Of the lights the critic read before and after a step (in the steps
    /// it was given outcomes): how many flipped, and how many it read.
    pub(crate) flips: u64,
    pub(crate) reads: u64,
}

/// One outcome of a step's light flips: the world key after it, and how it
/// comes about: of the lights the critic read before the step and reads
/// after it, how many flipped and how many stayed; and how many lights it
/// starts reading.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Outcome {
    /// The world key after the step ([`crate::Learner::see_hidden`]'s kind).
    pub key: u64,
    /// Lights read before and after the step whose phase changed.
    pub flipped: u8,
    /// Lights read before and after the step whose phase stayed.
    pub stayed: u8,
    /// Lights read after the step and not before it.
    pub new: u8,
}

impl Outcome {
    /// Its probability when each light flips independently with probability
    /// `p` and a light read for the first time is either phase with
    /// probability ½: p^flipped (1 − p)^stayed ½^new.
    pub fn probability(&self, p: f64) -> f64 {
        p.powi(i32::from(self.flipped))
            * (1.0 - p).powi(i32::from(self.stayed))
            * 0.5f64.powi(i32::from(self.new))
    }
}

/// The outcomes one step's light flips could have had, for a critic that
/// takes its targets' expectation over them ([`crate::Method::Asymmetric`]
/// with `expected_flips`): per outcome its world key and how it comes about
/// ([`Outcome`]), and per outcome and action the percept that action's look
/// would have brought. The first outcome is the one that happened.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Outcomes {
    /// The actions whose percepts are listed (the step's motor with each look).
    pub actions: Vec<usize>,
    /// Per outcome: the world after the step and how it came about.
    pub worlds: Vec<Outcome>,
    /// Outcome-major: `states[o * actions.len() + k]` is the percept
    /// `actions[k]` would have brought after outcome `o`.
    pub states: Vec<usize>,
}

impl Outcomes {
    /// No outcome, no action (buffers kept).
    pub fn clear(&mut self) {
        self.actions.clear();
        self.worlds.clear();
        self.states.clear();
    }

    /// The column of action `a` in `states`, if it is listed.
    pub(crate) fn column(&self, a: usize) -> Option<usize> {
        self.actions.iter().position(|&b| b == a)
    }
}

/// The saved form of the asymmetric learner's critic ([`crate::Method::Asymmetric`]): its rows in the order met, their values and
/// update counts (row-major).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HiddenState {
    /// (world key, agent state) of each row.
    pub rows: Vec<(u64, u32)>,
    pub values: Vec<f64>,
    pub counts: Vec<u32>,
    /// Per entry, the updates counted in the agent's Q (the weights of `sums`).
    pub taken: Vec<u32>,
    /// Per agent (state, action), row-major: Σₓ n(x, a) H(x, a).
    pub sums: Vec<f64>,
    /// `expected_flips`: of the lights the critic read before and after a
    /// step, how many flipped and how many it read (absent before they were
    /// kept: none).
    #[serde(default)]
    pub flips: u64,
    #[serde(default)]
    pub reads: u64,
}

impl Hidden {
    pub(crate) fn new(n_states: usize, n_actions: usize, q_init: f64) -> Hidden {
        Hidden {
            n_actions,
            q_init,
            sums: vec![0.0; n_states * n_actions],
            ..Hidden::default()
        }
    }

    /// The row of (world key `key`, agent state `s`), made on first meeting.
    pub(crate) fn row(&mut self, key: u64, s: usize) -> usize {
        let n = self.rows.len() as u32;
        let at = *self.index.entry((key, s as u32)).or_insert(n);
        if at == n {
            self.rows.push((key, s as u32));
            self.values
                .extend(std::iter::repeat_n(self.q_init, self.n_actions));
            self.counts.extend(std::iter::repeat_n(0, self.n_actions));
            self.taken.extend(std::iter::repeat_n(0, self.n_actions));
        }
        at as usize
    }

    /// The step's outcomes: kept with the probability of each under the
    /// flip probability measured so far, (flips + 1) / (reads + 2) (the
    /// mean of its posterior from a uniform prior), after counting the
    /// flips of the outcome that happened.
    pub(crate) fn see_outcomes(&mut self, outcomes: &Outcomes) {
        self.outcomes.clone_from(outcomes);
        if let Some(real) = outcomes.worlds.first() {
            self.flips += u64::from(real.flipped);
            self.reads += u64::from(real.flipped) + u64::from(real.stayed);
        }
        let p = (self.flips as f64 + 1.0) / (self.reads as f64 + 2.0);
        self.probs.clear();
        self.probs
            .extend(outcomes.worlds.iter().map(|o| o.probability(p)));
    }

    /// The row of (world key `key`, agent state `s`) if it was met.
    pub(crate) fn find(&self, key: u64, s: usize) -> Option<usize> {
        let s = u32::try_from(s).ok()?;
        self.index.get(&(key, s)).map(|&i| i as usize)
    }

    pub(crate) fn values(&self, row: usize) -> &[f64] {
        &self.values[row * self.n_actions..(row + 1) * self.n_actions]
    }

    /// Move H(row, a) toward `target`, with the step size `step` gives the
    /// pair's n-th update (n from 1), and keep the agent's pair `pair` (its
    /// state × actions + action) summing it: the new H and the new sum.
    pub(crate) fn update(
        &mut self,
        row: usize,
        a: usize,
        pair: usize,
        target: f64,
        step: impl Fn(u32) -> f64,
    ) -> (f64, f64) {
        // The value moves with the weight it had, then gains one more weight.
        let v = self.update_critic(row, a, pair, target, step);
        let i = row * self.n_actions + a;
        self.taken[i] = self.taken[i].saturating_add(1);
        self.sums[pair] += v;
        (v, self.sums[pair])
    }

    /// Move H(row, a) toward `target` as [`Hidden::update`] does, without
    /// counting the update in the agent's Q: for rows of percepts the agent
    /// could have had (another look one step before) but did not. The sum of
    /// the pair `pair` follows the new value with the weight it had.
    pub(crate) fn update_critic(
        &mut self,
        row: usize,
        a: usize,
        pair: usize,
        target: f64,
        step: impl Fn(u32) -> f64,
    ) -> f64 {
        let i = row * self.n_actions + a;
        let old = self.values[i];
        let n = self.counts[i].saturating_add(1);
        let beta = step(n);
        let v = (1.0 - beta) * old + beta * target;
        self.values[i] = v;
        self.counts[i] = n;
        self.sums[pair] += f64::from(self.taken[i]) * (v - old);
        v
    }

    /// Σₓ n(x, a) H(x, a) of the agent's pair `pair`.
    pub(crate) fn sum(&self, pair: usize) -> f64 {
        self.sums[pair]
    }

    /// Per agent pair (state × actions + action): the updates of its rows
    /// counted in the agent's table, which must equal the pair's visits.
    pub(crate) fn taken_per_pair(&self, n_states: usize) -> Vec<u32> {
        let mut out = vec![0u32; n_states * self.n_actions];
        for (i, &(_, s)) in self.rows.iter().enumerate() {
            for a in 0..self.n_actions {
                let pair = s as usize * self.n_actions + a;
                out[pair] = out[pair].saturating_add(self.taken[i * self.n_actions + a]);
            }
        }
        out
    }

    pub(crate) fn to_state(&self) -> HiddenState {
        HiddenState {
            rows: self.rows.clone(),
            values: self.values.clone(),
            counts: self.counts.clone(),
            taken: self.taken.clone(),
            sums: self.sums.clone(),
            flips: self.flips,
            reads: self.reads,
        }
    }

    /// The table of a saved state, checked: shapes, agent states below
    /// `n_states`, no row twice, finite values.
    pub(crate) fn from_state(
        st: HiddenState,
        n_states: usize,
        n_actions: usize,
        q_init: f64,
    ) -> Result<Hidden, LearnError> {
        let cells = st.rows.len().checked_mul(n_actions);
        if cells != Some(st.values.len())
            || cells != Some(st.counts.len())
            || cells != Some(st.taken.len())
        {
            return Err(LearnError::StateCounts(format!(
                "its hidden-state critic has {} rows but {} values and {} counts ({} actions a row)",
                st.rows.len(),
                st.values.len(),
                st.counts.len(),
                n_actions
            )));
        }
        if st.sums.len() != n_states * n_actions {
            return Err(LearnError::StateCounts(format!(
                "its hidden-state critic has {} sums for {} pairs",
                st.sums.len(),
                n_states * n_actions
            )));
        }
        if st.values.iter().chain(&st.sums).any(|v| !v.is_finite()) {
            return Err(LearnError::StateValue(
                "its hidden-state critic holds a value that is not finite".into(),
            ));
        }
        if let Some(i) = (0..st.taken.len()).find(|&i| st.taken[i] > st.counts[i]) {
            return Err(LearnError::StateCounts(format!(
                "its hidden-state critic's entry {i} counts {} updates in the agent's table but {} in all",
                st.taken[i], st.counts[i]
            )));
        }
        if st.flips > st.reads {
            return Err(LearnError::StateCounts(format!(
                "its hidden-state critic counts {} light flips in {} lights read",
                st.flips, st.reads
            )));
        }
        let mut index = HashMap::with_capacity(st.rows.len());
        for (i, &(key, s)) in st.rows.iter().enumerate() {
            if s as usize >= n_states {
                return Err(LearnError::StateValue(format!(
                    "its hidden-state critic's row {i} is for agent state {s}; there are {n_states}"
                )));
            }
            if index.insert((key, s), i as u32).is_some() {
                return Err(LearnError::StateCounts(format!(
                    "its hidden-state critic lists (world {key}, state {s}) twice"
                )));
            }
        }
        Ok(Hidden {
            n_actions,
            index,
            rows: st.rows,
            values: st.values,
            counts: st.counts,
            taken: st.taken,
            sums: st.sums,
            q_init,
            before: 0,
            after: 0,
            baseline: 0.0,
            outcomes: Outcomes::default(),
            probs: Vec::new(),
            flips: st.flips,
            reads: st.reads,
        })
    }
}
