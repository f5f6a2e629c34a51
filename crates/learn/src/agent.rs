//! Tabular agents: Q-learning (the paper's), SARSA, Expected SARSA, Double
//! Q-learning and Watkins's Q(λ), with optional optimistic initial values.

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use crate::{Learner, Policy, QTable};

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
    QLambda { lambda: f64 },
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

/// Traces below this are dropped.
const TRACE_FLOOR: f64 = 1e-4;

/// A tabular agent.
#[derive(Clone, Debug)]
pub struct Agent {
    method: Method,
    alpha: f64,
    gamma: f64,
    policy: Policy,
    /// The policy's parameter (ε or τ) in force this episode.
    param: f64,
    /// The table the agent acts on and is read out from (for Double Q, the mean of the two).
    q: QTable,
    /// Double Q's two tables.
    pair: Option<Box<(QTable, QTable)>>,
    /// Q(λ)'s eligibility traces: (state × actions + action, trace).
    traces: Vec<(usize, f64)>,
    /// The action already chosen for the next state (SARSA, Q(λ)).
    next: Option<(usize, usize)>,
    /// Baselines: each step one group of actions is drawn uniformly and the
    /// agent chooses within it (something outside the agent decides the rest).
    forced: Option<Vec<Vec<usize>>>,
    updates: u64,
    divergence: Option<Divergence>,
}

/// The value of actions an agent may never take (see [`Agent::with_forced`]):
/// finite, so that tables stay finite, and below anything that can be learned.
pub const FORBIDDEN: f64 = -1e300;

/// All an agent has learned, for checkpoints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgentState {
    pub n_states: usize,
    pub n_actions: usize,
    /// Values and visits of each table: one, or Double Q's two then their mean.
    pub tables: Vec<(Vec<f64>, Vec<u32>)>,
    pub traces: Vec<(usize, f64)>,
    pub next: Option<(usize, usize)>,
    pub updates: u64,
}

impl Agent {
    /// An agent with every value at 0.
    pub fn new(
        method: Method,
        n_states: usize,
        n_actions: usize,
        alpha: f64,
        gamma: f64,
        policy: Policy,
    ) -> Agent {
        Agent::with_initial(method, n_states, n_actions, alpha, gamma, policy, 0.0)
    }

    /// An agent with every value at `q_init` (optimistic when above what can be earned).
    pub fn with_initial(
        method: Method,
        n_states: usize,
        n_actions: usize,
        alpha: f64,
        gamma: f64,
        policy: Policy,
        q_init: f64,
    ) -> Agent {
        let table = QTable::filled(n_states, n_actions, q_init);
        Agent {
            pair: (method == Method::DoubleQ).then(|| Box::new((table.clone(), table.clone()))),
            q: table,
            method,
            alpha,
            gamma,
            param: policy.schedule().value(0, 1),
            policy,
            traces: Vec::new(),
            next: None,
            forced: None,
            updates: 0,
            divergence: None,
        }
    }

    /// Restrict the agent to `groups`: every step one group is drawn uniformly
    /// and the agent chooses within it, ε-greedily; the target of Q-learning is
    /// the mean over groups of the best value within each. Actions in no group
    /// are worth [`FORBIDDEN`]. `None` when a group is empty, an action is out of
    /// range, or the method is not Q-learning.
    pub fn with_forced(mut self, groups: Vec<Vec<usize>>) -> Option<Agent> {
        let n = self.q.n_actions();
        if self.method != Method::QLearning
            || groups.is_empty()
            || groups
                .iter()
                .any(|g| g.is_empty() || g.iter().any(|a| *a >= n))
        {
            return None;
        }
        for a in (0..n).filter(|a| !groups.iter().any(|g| g.contains(a))) {
            for s in 0..self.q.n_states() {
                self.q.set(s, a, FORBIDDEN);
            }
        }
        self.forced = Some(groups);
        Some(self)
    }

    /// Best value and action within `group` in state `s` (lowest index on ties).
    fn best_in(&self, s: usize, group: &[usize]) -> (f64, usize) {
        let mut best = (f64::NEG_INFINITY, group[0]);
        for &a in group {
            let v = self.q.get(s, a);
            if v > best.0 {
                best = (v, a);
            }
        }
        best
    }

    /// The value of `s` when the groups are forced: mean over groups of the best within each.
    fn forced_value(&self, s: usize, groups: &[Vec<usize>]) -> f64 {
        groups.iter().map(|g| self.best_in(s, g).0).sum::<f64>() / groups.len() as f64
    }

    /// Choose within a drawn group: ε-greedy, greedy ties at random, or
    /// greedy with ties toward the lowest index when `greedy`.
    fn choose_forced<R: Rng>(
        &self,
        s: usize,
        groups: &[Vec<usize>],
        greedy: bool,
        rng: &mut R,
    ) -> usize {
        let g = if groups.len() == 1 {
            0
        } else {
            rng.random_range(0..groups.len())
        };
        let group = &groups[g];
        if !greedy && self.param > 0.0 && rng.random::<f64>() < self.param {
            return group[rng.random_range(0..group.len())];
        }
        let (best, first) = self.best_in(s, group);
        if greedy {
            return first;
        }
        let ties: Vec<usize> = group
            .iter()
            .copied()
            .filter(|a| self.q.get(s, *a) == best)
            .collect();
        if ties.len() == 1 {
            ties[0]
        } else {
            ties[rng.random_range(0..ties.len())]
        }
    }

    /// Start from the values of `q` (learned elsewhere, e.g. on another map):
    /// every table takes them; visits start again from zero. `false` when the
    /// shapes differ.
    pub fn seed_values(&mut self, q: &QTable) -> bool {
        let (ns, na) = (self.q.n_states(), self.q.n_actions());
        if (q.n_states(), q.n_actions()) != (ns, na) {
            return false;
        }
        let fresh = |q: &QTable| QTable::from_parts(ns, na, q.values().to_vec(), vec![0; ns * na]);
        let Some(table) = fresh(q) else {
            return false;
        };
        if let Some(pair) = &mut self.pair {
            **pair = (table.clone(), table.clone());
        }
        self.q = table;
        true
    }

    /// The method.
    pub fn method(&self) -> Method {
        self.method
    }

    /// The exploration parameter (ε or τ) in force this episode.
    pub fn exploration(&self) -> f64 {
        self.param
    }

    /// The first update that made a value NaN or infinite, if any.
    pub fn divergence(&self) -> Option<Divergence> {
        self.divergence
    }

    /// All it has learned.
    pub fn state(&self) -> AgentState {
        let part = |t: &QTable| (t.values().to_vec(), t.all_visits().to_vec());
        let mut tables = Vec::new();
        if let Some(pair) = &self.pair {
            tables.push(part(&pair.0));
            tables.push(part(&pair.1));
        }
        tables.push(part(&self.q));
        AgentState {
            n_states: self.q.n_states(),
            n_actions: self.q.n_actions(),
            tables,
            traces: self.traces.clone(),
            next: self.next,
            updates: self.updates,
        }
    }

    /// Continue from a stored state; the error says what does not fit.
    pub fn restore(mut self, st: AgentState) -> Result<Agent, String> {
        let (ns, na) = (self.q.n_states(), self.q.n_actions());
        if (st.n_states, st.n_actions) != (ns, na) {
            return Err(format!(
                "its tables are {} × {}, this agent's {ns} × {na}",
                st.n_states, st.n_actions
            ));
        }
        let want = if self.pair.is_some() { 3 } else { 1 };
        if st.tables.len() != want {
            return Err(format!(
                "it holds {} tables; this method needs {want}",
                st.tables.len()
            ));
        }
        let mut tables = Vec::new();
        for (values, visits) in st.tables {
            if values.iter().any(|v| !v.is_finite()) {
                return Err("it holds a value that is not finite".into());
            }
            tables.push(
                QTable::from_parts(ns, na, values, visits)
                    .ok_or("a table does not match its shape")?,
            );
        }
        if st
            .traces
            .iter()
            .any(|(i, e)| *i >= ns * na || !e.is_finite())
            || st.next.is_some_and(|(s, a)| s >= ns || a >= na)
        {
            return Err("its traces or its next action are out of range".into());
        }
        self.q = tables.pop().ok_or("no table")?;
        if let Some(pair) = &mut self.pair {
            let b = tables.pop().ok_or("no second table")?;
            let a = tables.pop().ok_or("no first table")?;
            **pair = (a, b);
        }
        self.traces = st.traces;
        self.next = st.next;
        self.updates = st.updates;
        Ok(self)
    }

    /// The policy's expectation of Q(s′, ·).
    fn expected(&self, s: usize) -> f64 {
        let row = self.q.row(s);
        match self.policy {
            Policy::EpsilonGreedy(_) => {
                let mean = row.iter().sum::<f64>() / row.len() as f64;
                (1.0 - self.param) * self.q.max(s) + self.param * mean
            }
            Policy::Softmax(_) => {
                let max = self.q.max(s);
                let weights: Vec<f64> = row
                    .iter()
                    .map(|v| libm::exp((v - max) / self.param))
                    .collect();
                let total: f64 = weights.iter().sum();
                weights.iter().zip(row).map(|(w, v)| w * v).sum::<f64>() / total
            }
        }
    }

    #[inline(always)]
    fn record(&mut self, s: usize, a: usize, v: f64) {
        if !v.is_finite() && self.divergence.is_none() {
            self.divergence = Some(Divergence {
                state: s,
                action: a,
                value: v,
                update: self.updates,
            });
        }
    }

    /// Move Q(s, a) toward `target` by α.
    #[inline(always)]
    fn step_toward(&mut self, s: usize, a: usize, target: f64) {
        let v = (1.0 - self.alpha) * self.q.get(s, a) + self.alpha * target;
        self.record(s, a, v);
        self.q.set(s, a, v);
    }
}

impl Learner for Agent {
    fn begin_episode(&mut self, episode: usize, episodes: usize) {
        self.param = self.policy.schedule().value(episode, episodes);
        self.traces.clear();
        self.next = None;
    }

    #[inline(always)]
    fn act<R: Rng>(&mut self, s: usize, rng: &mut R) -> usize {
        if self.forced.is_none() && self.next.is_none() {
            return self.policy.select(&self.q, s, self.param, rng);
        }
        self.act_other(s, rng)
    }

    #[inline(always)]
    fn learn<R: Rng>(&mut self, s: usize, a: usize, r: f64, s_next: usize, rng: &mut R) {
        // The paper's Q-learning is the hot path of every benchmark: keep it small
        // enough to inline into the episode loop; every other method goes out of line.
        if self.method == Method::QLearning && self.forced.is_none() {
            let target = r + self.gamma * self.q.max(s_next);
            self.step_toward(s, a, target);
            self.q.visit(s, a);
            self.updates += 1;
        } else {
            self.learn_other(s, a, r, s_next, rng);
        }
    }

    fn greedy<R: Rng>(&self, s: usize, rng: &mut R) -> usize {
        match &self.forced {
            Some(groups) => self.choose_forced(s, groups, true, rng),
            None => self.q.greedy(s),
        }
    }

    fn q(&self) -> &QTable {
        &self.q
    }
}

impl Agent {
    /// [`Learner::act`] for baselines and for methods that chose the next action already.
    #[inline(never)]
    fn act_other<R: Rng>(&mut self, s: usize, rng: &mut R) -> usize {
        if let Some(groups) = &self.forced {
            return self.choose_forced(s, groups, false, rng);
        }
        match self.next.take() {
            Some((ns, a)) if ns == s => a,
            _ => self.policy.select(&self.q, s, self.param, rng),
        }
    }

    /// [`Learner::learn`] for every method but plain Q-learning.
    #[inline(never)]
    fn learn_other<R: Rng>(&mut self, s: usize, a: usize, r: f64, s_next: usize, rng: &mut R) {
        match self.method {
            Method::QLearning => {
                let next = match &self.forced {
                    Some(groups) => self.forced_value(s_next, groups),
                    None => self.q.max(s_next),
                };
                let target = r + self.gamma * next;
                self.step_toward(s, a, target);
            }
            Method::Sarsa => {
                let a_next = self.policy.select(&self.q, s_next, self.param, rng);
                let target = r + self.gamma * self.q.get(s_next, a_next);
                self.step_toward(s, a, target);
                self.next = Some((s_next, a_next));
            }
            Method::ExpectedSarsa => {
                let target = r + self.gamma * self.expected(s_next);
                self.step_toward(s, a, target);
            }
            Method::DoubleQ => {
                let Some(pair) = self.pair.as_deref_mut() else {
                    return;
                };
                let first = rng.random_bool(0.5);
                let (upd, other) = if first {
                    (&mut pair.0, &pair.1)
                } else {
                    (&mut pair.1, &pair.0)
                };
                let chosen = upd.greedy(s_next);
                let target = r + self.gamma * other.get(s_next, chosen);
                let v = (1.0 - self.alpha) * upd.get(s, a) + self.alpha * target;
                upd.set(s, a, v);
                let mean = 0.5 * (pair.0.get(s, a) + pair.1.get(s, a));
                self.record(s, a, v);
                self.q.set(s, a, mean);
            }
            Method::QLambda { lambda } => {
                let a_next = self.policy.select(&self.q, s_next, self.param, rng);
                let greedy_next = self.q.get(s_next, a_next) == self.q.max(s_next);
                let delta = r + self.gamma * self.q.max(s_next) - self.q.get(s, a);
                let n = self.q.n_actions();
                let here = s * n + a;
                match self.traces.iter_mut().find(|(i, _)| *i == here) {
                    Some(t) => t.1 = 1.0,
                    None => self.traces.push((here, 1.0)),
                }
                let decay = if greedy_next {
                    self.gamma * lambda
                } else {
                    0.0
                };
                let traces = std::mem::take(&mut self.traces);
                let mut kept = Vec::with_capacity(traces.len());
                for (i, e) in traces {
                    let (ts, ta) = (i / n, i % n);
                    let v = self.q.get(ts, ta) + self.alpha * delta * e;
                    self.record(ts, ta, v);
                    self.q.set(ts, ta, v);
                    if e * decay >= TRACE_FLOOR {
                        kept.push((i, e * decay));
                    }
                }
                self.traces = kept;
                self.next = Some((s_next, a_next));
            }
        }
        self.q.visit(s, a);
        self.updates += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Schedule;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// One state, `n` actions whose rewards are noise around 0 and one action
    /// with a known mean: the classic setting where max over noisy estimates is
    /// biased upward.
    fn noisy_estimates(method: Method) -> f64 {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
        let policy = Policy::EpsilonGreedy(Schedule::Constant(1.0));
        let mut agent = Agent::new(method, 2, 10, 0.1, 0.9, policy);
        agent.begin_episode(0, 1);
        for _ in 0..20_000 {
            let a = agent.act(1, &mut rng);
            // From state 1 every action leads to state 0 with a reward of mean 0.
            let r = rng.random::<f64>() * 2.0 - 1.0;
            agent.learn(1, a, r, 0, &mut rng);
            let a0 = agent.act(0, &mut rng);
            let r0 = rng.random::<f64>() * 2.0 - 1.0;
            agent.learn(0, a0, r0, 1, &mut rng);
        }
        agent.q().max(0)
    }

    #[test]
    fn double_q_estimates_lower_than_q_learning_on_noisy_actions() {
        let q = noisy_estimates(Method::QLearning);
        let dq = noisy_estimates(Method::DoubleQ);
        assert!(q > 1.0, "Q-learning overestimates: {q}");
        assert!(dq < q - 0.5, "Double Q {dq} vs Q-learning {q}");
    }

    /// A chain 0 → 1 → … → 5 where only the last step pays: every method learns
    /// to go right (action 1), and Q(λ)'s traces carry the reward back faster.
    #[test]
    fn every_method_learns_a_chain() {
        for method in [
            Method::QLearning,
            Method::Sarsa,
            Method::ExpectedSarsa,
            Method::DoubleQ,
            Method::QLambda { lambda: 0.9 },
        ] {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(8);
            let policy = Policy::EpsilonGreedy(Schedule::Constant(0.2));
            let mut agent = Agent::new(method, 6, 2, 0.3, 0.9, policy);
            for ep in 0..300 {
                agent.begin_episode(ep, 300);
                let mut s = 0;
                for _ in 0..20 {
                    let a = agent.act(s, &mut rng);
                    let s2 = if a == 1 {
                        (s + 1).min(5)
                    } else {
                        s.saturating_sub(1)
                    };
                    let r = if s == 4 && s2 == 5 { 1.0 } else { 0.0 };
                    agent.learn(s, a, r, s2, &mut rng);
                    s = if s2 == 5 { 0 } else { s2 };
                }
            }
            for s in 0..5 {
                assert_eq!(
                    agent.q().greedy(s),
                    1,
                    "{method:?}, state {s}: {:?}",
                    agent.q().row(s)
                );
            }
        }
    }

    /// Forced to one group, the agent never leaves it, and learns the best action within it.
    #[test]
    fn forced_groups_restrict_choice_and_learning() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(6);
        let policy = Policy::EpsilonGreedy(Schedule::Constant(0.3));
        let mut agent = Agent::new(Method::QLearning, 1, 4, 0.3, 0.9, policy)
            .with_forced(vec![vec![1, 3]])
            .unwrap();
        agent.begin_episode(0, 1);
        for _ in 0..500 {
            let a = agent.act(0, &mut rng);
            assert!(a == 1 || a == 3);
            agent.learn(0, a, if a == 3 { 1.0 } else { 0.0 }, 0, &mut rng);
        }
        assert_eq!(agent.greedy(0, &mut rng), 3);
        assert_eq!(
            agent.q().greedy(0),
            3,
            "forbidden actions stay below learned ones"
        );
        assert_eq!(agent.q().get(0, 0), FORBIDDEN);
        assert!(
            Agent::new(Method::Sarsa, 1, 4, 0.3, 0.9, policy)
                .with_forced(vec![vec![1]])
                .is_none()
        );
    }

    #[test]
    fn state_round_trips_for_every_method() {
        for method in [
            Method::QLearning,
            Method::DoubleQ,
            Method::QLambda { lambda: 0.8 },
            Method::Sarsa,
        ] {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
            let policy = Policy::EpsilonGreedy(Schedule::Constant(0.5));
            let mut agent = Agent::new(method, 3, 4, 0.3, 0.9, policy);
            agent.begin_episode(0, 1);
            for i in 0..100 {
                let a = agent.act(i % 3, &mut rng);
                agent.learn(i % 3, a, 1.0, (i + 1) % 3, &mut rng);
            }
            let fresh = Agent::new(method, 3, 4, 0.3, 0.9, policy);
            let restored = fresh.restore(agent.state()).unwrap();
            assert_eq!(restored.state(), agent.state());
            assert!(restored.q() == agent.q());
        }
    }
}
