//! The model of the model-based learners (Dyna-Q, prioritized sweeping): per
//! pair (s, a) what followed it, learned from the agent's own transitions over
//! its own states. Sparse: a pair lists only the next states it was seen to
//! reach (the paper's agent sees few per pair).
//!
//! Per pair it keeps the number of transitions n, the mean r̄ and Welford's M₂
//! of their rewards, and per next state s′ⱼ its count cⱼ and the mean reward r̄ⱼ
//! of the transitions that reached it (so that the noise of the backed-up value
//! can count the covariance of reward and next state).

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use crate::stats::{Moments, PairStats};
use crate::{LearnError, QTable};

/// One next state of a pair, as the model saw it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Successor {
    /// The next state s′.
    pub state: u32,
    /// Transitions of the pair that reached it.
    pub count: u32,
    /// Their mean reward.
    pub reward_mean: f64,
}

#[derive(Clone, Debug, Default, PartialEq)]
struct PairModel {
    n: u32,
    reward_mean: f64,
    reward_m2: f64,
    next: Vec<Successor>,
}

/// A learned model of transition counts and mean rewards, per pair: the
/// transitions n, the mean r̄ and M₂ of their rewards, and per next state its
/// count and mean reward.
///
/// # The standard error of the backed-up value
///
/// With Vⱼ = maxₐ′ Q(s′ⱼ, a′) as it is now, the backed-up value
/// B = r̄ + γ Σⱼ (cⱼ / n) Vⱼ is exactly the mean of yᵢ = rᵢ + γ V(s′ᵢ) over the
/// pair's n transitions. Its standard error is sd(y) / √n, with
///
/// ```text
/// (n − 1) sd(y)² = Σᵢ (yᵢ − B)²
///                = M₂(r) + γ² Σⱼ cⱼ (Vⱼ − V̄)² + 2γ Σⱼ cⱼ (r̄ⱼ − r̄)(Vⱼ − V̄),   V̄ = Σⱼ cⱼ Vⱼ / n
/// ```
///
/// the reward's variance, the multinomial spread of the next states' values,
/// and their covariance. It is conditional on Q(s′, ·): the noise of the
/// model's estimate, not of the values it bootstraps from.
///
/// Q(s, a) itself need not sit at B yet (planning has not reached it, or the
/// last real step's sample update moved it away), so the standard error
/// reported for Q(s, a) adds that gap:
///
/// ```text
/// se(s, a)² = sd(y)² / n + (Q(s, a) − B)²
/// ```
///
/// With this, a margin between two actions that is only made of their gaps
/// to B can never count as decided (|g₁ − g₂| ≤ √2 √(g₁² + g₂²) < 2 √(se₁² + se₂²)).
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    n_states: usize,
    n_actions: usize,
    pairs: Vec<PairModel>,
    /// Pair indices with at least one transition, ascending: Dyna-Q draws from these.
    seen: Vec<u32>,
    /// Per state: the pairs seen to lead to it, ascending (prioritized sweeping's predecessors).
    preds: Vec<Vec<u32>>,
}

/// One pair of a stored model: `pair` = s × actions + a, then what
/// [`Model`] keeps of it; `next` holds (state, count, mean reward).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairState {
    /// s × actions + a.
    pub pair: usize,
    /// Transitions of the pair.
    pub n: u32,
    /// Their mean reward.
    pub reward_mean: f64,
    /// Welford's M₂ of their rewards.
    pub reward_m2: f64,
    /// (next state, count, mean reward), in the order first seen.
    pub next: Vec<(u32, u32, f64)>,
}

/// A stored model and, for prioritized sweeping, its queue.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ModelState {
    /// Every pair with a transition, by ascending index.
    pub pairs: Vec<PairState>,
    /// Prioritized sweeping: the queued pairs and their priorities, by ascending pair.
    #[serde(default)]
    pub queue: Vec<(usize, f64)>,
}

impl Model {
    /// An empty model of `n_states × n_actions` pairs.
    pub(crate) fn new(n_states: usize, n_actions: usize) -> Model {
        Model {
            n_states,
            n_actions,
            pairs: vec![PairModel::default(); n_states * n_actions],
            seen: Vec::new(),
            preds: vec![Vec::new(); n_states],
        }
    }

    /// Transitions seen from (s, a).
    pub fn count(&self, s: usize, a: usize) -> u32 {
        self.pairs[s * self.n_actions + a].n
    }

    /// The mean reward r̄(s, a) (0 before any transition).
    pub fn reward_mean(&self, s: usize, a: usize) -> f64 {
        self.pairs[s * self.n_actions + a].reward_mean
    }

    /// The next states seen from (s, a), in the order first seen.
    pub fn successors(&self, s: usize, a: usize) -> &[Successor] {
        &self.pairs[s * self.n_actions + a].next
    }

    /// Pair indices s × actions + a with at least one transition, ascending.
    pub fn seen(&self) -> &[u32] {
        &self.seen
    }

    /// The pairs seen to lead to state `s`, ascending.
    pub fn predecessors(&self, s: usize) -> &[u32] {
        &self.preds[s]
    }

    /// Record the transition (pair, r, s′).
    pub(crate) fn observe(&mut self, pair: usize, r: f64, s_next: usize) {
        let p = &mut self.pairs[pair];
        if p.n == 0 {
            let at = self.seen.partition_point(|&i| (i as usize) < pair);
            self.seen.insert(at, pair as u32);
        }
        p.n = p.n.saturating_add(1);
        let d = r - p.reward_mean;
        p.reward_mean += d / f64::from(p.n);
        p.reward_m2 += d * (r - p.reward_mean);
        match p.next.iter_mut().find(|j| j.state as usize == s_next) {
            Some(j) => {
                j.count = j.count.saturating_add(1);
                j.reward_mean += (r - j.reward_mean) / f64::from(j.count);
            }
            None => {
                p.next.push(Successor {
                    state: s_next as u32,
                    count: 1,
                    reward_mean: r,
                });
                let preds = &mut self.preds[s_next];
                let at = preds.partition_point(|&i| (i as usize) < pair);
                preds.insert(at, pair as u32);
            }
        }
    }

    /// A next state of `pair` drawn in proportion to its counts (a draw only
    /// when the pair has more than one next state).
    pub(crate) fn sample_next<R: Rng>(&self, pair: usize, rng: &mut R) -> usize {
        let next = &self.pairs[pair].next;
        if next.len() == 1 {
            return next[0].state as usize;
        }
        let total: u32 = next.iter().map(|j| j.count).fold(0, u32::saturating_add);
        let mut u = rng.random_range(0..total.max(1));
        for j in next {
            if u < j.count {
                return j.state as usize;
            }
            u -= j.count;
        }
        next.last().map_or(0, |j| j.state as usize)
    }

    /// The backed-up value B = r̄ + γ Σⱼ (cⱼ / n) maxₐ′ Q(s′ⱼ, a′) of `pair`.
    pub(crate) fn backup(&self, pair: usize, q: &QTable, gamma: f64) -> f64 {
        let p = &self.pairs[pair];
        let mut sum = 0.0;
        let mut n = 0.0;
        for j in &p.next {
            let c = f64::from(j.count);
            sum += c * q.max(j.state as usize);
            n += c;
        }
        if n == 0.0 {
            return p.reward_mean;
        }
        p.reward_mean + gamma * (sum / n)
    }

    /// The pair's statistics (the formula is on [`Model`]).
    pub(crate) fn stats(&self, pair: usize, q: &QTable, gamma: f64) -> PairStats {
        let p = &self.pairs[pair];
        let n: f64 = p.next.iter().map(|j| f64::from(j.count)).sum();
        if p.n == 0 || n == 0.0 {
            return PairStats::of(0, &Moments::default());
        }
        let v_bar = p
            .next
            .iter()
            .map(|j| f64::from(j.count) * q.max(j.state as usize))
            .sum::<f64>()
            / n;
        let (mut spread, mut cov) = (0.0, 0.0);
        for j in &p.next {
            let c = f64::from(j.count);
            let dv = q.max(j.state as usize) - v_bar;
            spread += c * dv * dv;
            cov += c * (j.reward_mean - p.reward_mean) * dv;
        }
        let ss = p.reward_m2 + gamma * gamma * spread + 2.0 * gamma * cov;
        let backup = p.reward_mean + gamma * v_bar;
        let mut st = PairStats::of(
            p.n,
            &Moments {
                mean: backup,
                m2: ss,
                w2: 1.0 / n,
            },
        );
        let gap = q.get(pair / self.n_actions, pair % self.n_actions) - backup;
        st.se = (st.se * st.se + gap * gap).sqrt();
        st
    }

    /// The model as stored in a checkpoint (without a queue).
    pub(crate) fn to_state(&self) -> ModelState {
        let pairs = self
            .seen
            .iter()
            .map(|&i| {
                let p = &self.pairs[i as usize];
                PairState {
                    pair: i as usize,
                    n: p.n,
                    reward_mean: p.reward_mean,
                    reward_m2: p.reward_m2,
                    next: p
                        .next
                        .iter()
                        .map(|j| (j.state, j.count, j.reward_mean))
                        .collect(),
                }
            })
            .collect();
        ModelState {
            pairs,
            queue: Vec::new(),
        }
    }

    /// A model from a stored one, checked: pairs and next states in range,
    /// pairs ascending and unique, counts adding up, numbers finite.
    pub(crate) fn from_state(
        n_states: usize,
        n_actions: usize,
        st: &ModelState,
    ) -> Result<Model, LearnError> {
        let mut m = Model::new(n_states, n_actions);
        let mut last = None;
        for p in &st.pairs {
            let (s, a) = (p.pair / n_actions.max(1), p.pair % n_actions.max(1));
            let at = || format!("its model's pair {} (state {s}, action {a})", p.pair);
            if p.pair >= n_states * n_actions {
                return Err(LearnError::StateValue(format!(
                    "its model names pair {}; this agent has pairs 0..{}",
                    p.pair,
                    n_states * n_actions
                )));
            }
            if last.is_some_and(|l| l >= p.pair) {
                return Err(LearnError::StateCounts(format!(
                    "{} comes after pair {}: the model's pairs must be ascending and unique",
                    at(),
                    last.unwrap_or(0)
                )));
            }
            last = Some(p.pair);
            if !(p.reward_mean.is_finite() && p.reward_m2.is_finite() && p.reward_m2 >= 0.0) {
                return Err(LearnError::StateValue(format!(
                    "{} has reward mean {} and M₂ {}: they must be finite, M₂ ≥ 0",
                    at(),
                    p.reward_mean,
                    p.reward_m2
                )));
            }
            if p.n == 0 || p.next.is_empty() {
                return Err(LearnError::StateCounts(format!(
                    "{} is stored with {} transitions and {} next states; a stored pair has at least one of each",
                    at(),
                    p.n,
                    p.next.len()
                )));
            }
            let mut total: u64 = 0;
            let mut next = Vec::with_capacity(p.next.len());
            for (k, &(state, count, reward_mean)) in p.next.iter().enumerate() {
                if state as usize >= n_states {
                    return Err(LearnError::StateValue(format!(
                        "{} leads to state {state}; this agent has states 0..{n_states}",
                        at()
                    )));
                }
                if p.next[..k].iter().any(|j| j.0 == state) {
                    return Err(LearnError::StateCounts(format!(
                        "{} lists next state {state} twice",
                        at()
                    )));
                }
                if count == 0 || !reward_mean.is_finite() {
                    return Err(LearnError::StateValue(format!(
                        "{} reaches state {state} {count} times with mean reward {reward_mean}: counts must be positive, means finite",
                        at()
                    )));
                }
                total += u64::from(count);
                next.push(Successor {
                    state,
                    count,
                    reward_mean,
                });
            }
            // Counts saturate at u32::MAX, so a saturated total may exceed n.
            if total != u64::from(p.n) && p.n != u32::MAX {
                return Err(LearnError::StateCounts(format!(
                    "{} counts {} transitions but its next states {total}",
                    at(),
                    p.n
                )));
            }
            for j in &next {
                m.preds[j.state as usize].push(p.pair as u32);
            }
            m.seen.push(p.pair as u32);
            m.pairs[p.pair] = PairModel {
                n: p.n,
                reward_mean: p.reward_mean,
                reward_m2: p.reward_m2,
                next,
            };
        }
        // Pairs come ascending, so every list of predecessors is too.
        Ok(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn counts_means_and_predecessors_follow_the_transitions() {
        let mut m = Model::new(3, 2);
        m.observe(1, 1.0, 2);
        m.observe(1, 3.0, 2);
        m.observe(1, -1.0, 0);
        m.observe(4, 0.5, 2);
        assert_eq!(m.count(0, 1), 3);
        assert_eq!(m.reward_mean(0, 1), 1.0);
        assert_eq!(
            m.successors(0, 1),
            &[
                Successor {
                    state: 2,
                    count: 2,
                    reward_mean: 2.0
                },
                Successor {
                    state: 0,
                    count: 1,
                    reward_mean: -1.0
                }
            ]
        );
        assert_eq!(m.seen(), &[1, 4]);
        assert_eq!(m.predecessors(2), &[1, 4]);
        assert_eq!(m.predecessors(0), &[1]);
        let back = Model::from_state(3, 2, &m.to_state()).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn draws_follow_the_counts() {
        let mut m = Model::new(4, 1);
        for (s, k) in [(1, 1), (2, 3)] {
            for _ in 0..k {
                m.observe(0, 0.0, s);
            }
        }
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let twos = (0..4000)
            .filter(|_| m.sample_next(0, &mut rng) == 2)
            .count();
        assert!((twos as f64 / 4000.0 - 0.75).abs() < 0.03, "{twos}");
    }

    /// The se of the backed-up value against the direct sum over transitions.
    #[test]
    fn the_backed_up_values_error_counts_reward_spread_and_their_covariance() {
        let mut q = QTable::new(3, 1);
        q.set(1, 0, 4.0);
        q.set(2, 0, -2.0);
        let gamma = 0.9;
        let transitions = [(1.0, 1), (2.0, 1), (0.0, 2), (5.0, 1), (-1.0, 2), (0.5, 2)];
        let mut m = Model::new(3, 1);
        for &(r, s) in &transitions {
            m.observe(0, r, s);
        }
        let ys: Vec<f64> = transitions
            .iter()
            .map(|&(r, s)| r + gamma * q.max(s))
            .collect();
        let n = ys.len() as f64;
        let mean = ys.iter().sum::<f64>() / n;
        let sd = (ys.iter().map(|y| (y - mean) * (y - mean)).sum::<f64>() / (n - 1.0)).sqrt();
        let st = m.stats(0, &q, gamma);
        assert!((st.mean - mean).abs() < 1e-12, "{st:?} {mean}");
        assert!((m.backup(0, &q, gamma) - mean).abs() < 1e-12);
        assert!((st.sd - sd).abs() < 1e-12, "{st:?} {sd}");
        // Q(0, 0) = 0 is `mean` away from the backed-up value: that gap counts too.
        assert!((st.se - (sd * sd / n + mean * mean).sqrt()).abs() < 1e-12);
        q.set(0, 0, m.backup(0, &q, gamma));
        assert!((m.stats(0, &q, gamma).se - sd / n.sqrt()).abs() < 1e-12);
    }
}
