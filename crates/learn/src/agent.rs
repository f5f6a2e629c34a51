//! Tabular agents: Q-learning (the paper's), SARSA, Expected SARSA, Double
//! Q-learning, Watkins's Q(λ), the model-based Dyna-Q and prioritized
//! sweeping, every-visit Monte-Carlo control, and the asymmetric learner with
//! a critic over the world's hidden state ([`crate::hidden`]), with the
//! step-size schedules of [`StepSize`] and the decision statistics of
//! [`PairStats`] and [`Decision`].

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

#[cfg(test)]
use crate::hidden::Outcome;
use crate::hidden::{Hidden, HiddenState, Outcomes};
use crate::model::{Model, ModelState};
use crate::queue::Queue;
use crate::stats::{Decision, Moments, PairStats, squares};
use crate::{AgentParams, LearnError, Learner, Method, Policy, QTable, StepSize};

/// The first update that made a Q-value NaN or infinite.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Divergence {
    pub state: usize,
    pub action: usize,
    pub value: f64,
    /// 0-based index of the real step whose update (or planning) made it.
    pub update: u64,
}

/// Traces below this are dropped.
const TRACE_FLOOR: f64 = 1e-4;

/// A tabular agent.
#[derive(Clone, Debug)]
pub struct Agent {
    params: AgentParams,
    /// α of every update this episode ([`StepSize::PerPair`] ignores it).
    alpha: f64,
    /// ((1 − α)², α²) of `alpha`, for the target statistics.
    squares: (f64, f64),
    /// [`StepSize::PerPair`]'s ω.
    omega: Option<f64>,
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
    /// Monte Carlo: this episode's steps so far, (s, a, r, s′).
    episode: Vec<(usize, usize, f64, usize)>,
    /// Baselines: each step one group of actions is drawn uniformly and the
    /// agent chooses within it (something outside the agent decides the rest).
    forced: Option<Vec<Vec<usize>>>,
    /// [`StepSize::PerPair`]: updates of each pair so far, real and planned.
    steps: Vec<u32>,
    /// Model-free learners tracking statistics: the moments of each pair's targets.
    moments: Vec<Moments>,
    /// Model-based learners: what followed each pair.
    model: Option<Box<Model>>,
    /// Prioritized sweeping's queue.
    queue: Option<Box<Queue>>,
    /// The asymmetric learner's critic over the world's hidden state.
    hidden: Option<Box<Hidden>>,
    updates: u64,
    divergence: Option<Divergence>,
    /// Q-learning, free to choose, one α for every pair: the path inlined into the episode loop.
    plain: bool,
}

/// The value of actions an agent may never take (see [`Agent::with_forced`]):
/// finite, so that tables stay finite, and below anything that can be learned.
pub const FORBIDDEN: f64 = -1e300;

/// All an agent has learned, for checkpoints. The parts a method does not use
/// are empty and left out of the serialised form, so that states written
/// before they existed still read.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgentState {
    pub n_states: usize,
    pub n_actions: usize,
    /// Values and visits of each table: one, or Double Q's two then their mean.
    pub tables: Vec<(Vec<f64>, Vec<u32>)>,
    pub traces: Vec<(usize, f64)>,
    pub next: Option<(usize, usize)>,
    /// Monte Carlo: the steps of an episode not yet learned from, (s, a, r, s′).
    /// Empty between the trainer's episodes, where checkpoints are taken.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub episode: Vec<(usize, usize, f64, usize)>,
    pub updates: u64,
    /// [`StepSize::PerPair`]: updates of each pair, real and planned, row-major.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub step_counts: Vec<u32>,
    /// Model-free learners tracking statistics: each pair's target moments, row-major.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub moments: Vec<Moments>,
    /// Model-based learners: the model, and prioritized sweeping's queue.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<ModelState>,
    /// The asymmetric learner: its critic over the world's hidden state.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hidden: Option<HiddenState>,
}

impl Agent {
    /// An agent over `n_states × n_actions` with every value at `params.q_init`;
    /// the error names the first parameter out of range, or what is wrong with the shape.
    pub fn new(
        params: &AgentParams,
        n_states: usize,
        n_actions: usize,
    ) -> Result<Agent, LearnError> {
        params.validate()?;
        let shape = |why| LearnError::Shape {
            n_states,
            n_actions,
            why,
        };
        if n_states == 0 || n_actions == 0 {
            return Err(shape("an agent needs at least one state and one action"));
        }
        let n = n_states
            .checked_mul(n_actions)
            .filter(|n| *n <= u32::MAX as usize)
            .ok_or_else(|| shape("states × actions must be at most 2³² − 1"))?;
        let table = QTable::filled(n_states, n_actions, params.q_init);
        let method = params.method;
        let omega = match params.step_size {
            StepSize::PerPair { omega } => Some(omega),
            _ => None,
        };
        let alpha = params.step_size.episode_value(0, 1).unwrap_or(1.0);
        Ok(Agent {
            pair: (method == Method::DoubleQ).then(|| Box::new((table.clone(), table.clone()))),
            q: table,
            alpha,
            squares: squares(alpha),
            omega,
            param: params.policy.schedule().value(0, 1),
            traces: Vec::new(),
            next: None,
            episode: Vec::new(),
            forced: None,
            steps: if omega.is_some() {
                vec![0; n]
            } else {
                Vec::new()
            },
            moments: if params.track_stats && !method.is_model_based() {
                vec![Moments::default(); n]
            } else {
                Vec::new()
            },
            model: method
                .is_model_based()
                .then(|| Box::new(Model::new(n_states, n_actions))),
            queue: matches!(method, Method::PrioritizedSweeping { .. })
                .then(|| Box::new(Queue::new(n))),
            hidden: matches!(method, Method::Asymmetric { .. })
                .then(|| Box::new(Hidden::new(n_states, n_actions, params.q_init))),
            updates: 0,
            divergence: None,
            plain: method == Method::QLearning && omega.is_none(),
            params: *params,
        })
    }

    /// Restrict the agent to `groups`: every step one group is drawn uniformly
    /// and the agent chooses within it, ε-greedily; the target of Q-learning is
    /// the mean over groups of the best value within each. Actions in no group
    /// are worth [`FORBIDDEN`]. Refused when the method is not Q-learning,
    /// there are no groups, a group is empty or an action is out of range.
    pub fn with_forced(mut self, groups: Vec<Vec<usize>>) -> Result<Agent, LearnError> {
        let n = self.q.n_actions();
        if self.params.method != Method::QLearning {
            return Err(LearnError::ForcedMethod(self.params.method));
        }
        if groups.is_empty() {
            return Err(LearnError::NoGroups);
        }
        for (k, g) in groups.iter().enumerate() {
            if g.is_empty() {
                return Err(LearnError::EmptyGroup(k));
            }
            if let Some(&action) = g.iter().find(|a| **a >= n) {
                return Err(LearnError::GroupAction {
                    group: k,
                    action,
                    n_actions: n,
                });
            }
        }
        for a in (0..n).filter(|a| !groups.iter().any(|g| g.contains(a))) {
            for s in 0..self.q.n_states() {
                self.q.set(s, a, FORBIDDEN);
            }
        }
        self.forced = Some(groups);
        self.plain = false;
        Ok(self)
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
    /// every table takes them; visits, per-pair step counts, statistics and the
    /// model start again from nothing. `false` when the shapes differ.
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
        self.steps.fill(0);
        self.moments.fill(Moments::default());
        if let Some(model) = &mut self.model {
            **model = Model::new(ns, na);
        }
        if let Some(queue) = &mut self.queue {
            **queue = Queue::new(ns * na);
        }
        true
    }

    /// The parameters it was made with.
    pub fn params(&self) -> &AgentParams {
        &self.params
    }

    /// The method.
    pub fn method(&self) -> Method {
        self.params.method
    }

    /// The exploration parameter (ε or τ) in force this episode.
    pub fn exploration(&self) -> f64 {
        self.param
    }

    /// The first update that made a value NaN or infinite, if any.
    pub fn divergence(&self) -> Option<Divergence> {
        self.divergence
    }

    /// Model-based learners: their model of the transitions.
    pub fn model(&self) -> Option<&Model> {
        self.model.as_deref()
    }

    /// What is known of Q(s, a)'s noise: for model-free learners from its
    /// targets (see [`PairStats`]), for model-based ones from the model's
    /// backed-up value (see [`crate::Model`]). `None` for a model-free learner
    /// that does not track statistics ([`AgentParams::track_stats`], or
    /// restored from a state without them).
    pub fn pair_stats(&self, s: usize, a: usize) -> Option<PairStats> {
        let i = s * self.q.n_actions() + a;
        if let Some(model) = &self.model {
            return Some(model.stats(i, &self.q, self.params.gamma));
        }
        let m = self.moments.get(i)?;
        Some(PairStats::of(self.q.visits(s, a), m))
    }

    /// Whether the greedy action of `s` is decided: its margin over the
    /// runner-up (both read from Q, lowest index on ties) exceeds twice the
    /// standard error of their difference, 2 √(se_greedy² + se_runner_up²).
    /// A pair updated fewer than twice has an infinite se, so a state whose
    /// runner-up was barely tried is undecided. `None` without statistics or
    /// with fewer than two actions.
    pub fn decision(&self, s: usize) -> Option<Decision> {
        let row = self.q.row(s);
        let greedy = self.q.greedy(s);
        let mut runner_up: Option<usize> = None;
        for (a, &v) in row.iter().enumerate() {
            if a != greedy && runner_up.is_none_or(|b| v > row[b]) {
                runner_up = Some(a);
            }
        }
        let runner_up = runner_up?;
        let se = |a| self.pair_stats(s, a).map(|st| st.se);
        Some(Decision::of(
            (greedy, row[greedy], se(greedy)?),
            (runner_up, row[runner_up], se(runner_up)?),
        ))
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
            episode: self.episode.clone(),
            updates: self.updates,
            step_counts: self.steps.clone(),
            moments: self.moments.clone(),
            model: self.model.as_ref().map(|m| ModelState {
                queue: self.queue.as_ref().map(|q| q.entries()).unwrap_or_default(),
                ..m.to_state()
            }),
            hidden: self.hidden.as_ref().map(|h| h.to_state()),
        }
    }

    /// Continue from a stored state, after checking that it fits this agent
    /// and is sound: shapes, finite numbers, indices in range, and counts that
    /// agree (per-pair step counts, target statistics and the model's
    /// transitions against the visits). A state without target statistics
    /// (written before they existed) restores with statistics off.
    pub fn restore(mut self, st: AgentState) -> Result<Agent, LearnError> {
        let (ns, na) = (self.q.n_states(), self.q.n_actions());
        let method = self.params.method;
        if (st.n_states, st.n_actions) != (ns, na) {
            return Err(LearnError::StateShape {
                stored_states: st.n_states,
                stored_actions: st.n_actions,
                n_states: ns,
                n_actions: na,
            });
        }
        let parts = |what: String, needs: &str| LearnError::StateParts {
            what,
            method,
            needs: needs.to_string(),
        };
        let want = if self.pair.is_some() { 3 } else { 1 };
        if st.tables.len() != want {
            return Err(parts(
                format!("holds {} tables", st.tables.len()),
                &format!("needs {want}"),
            ));
        }
        let mut tables = Vec::new();
        for (values, visits) in st.tables {
            if values.iter().any(|v| !v.is_finite()) {
                return Err(LearnError::StateValue(
                    "it holds a value that is not finite".into(),
                ));
            }
            tables.push(QTable::from_parts(ns, na, values, visits).ok_or_else(|| {
                LearnError::StateValue("a table does not match its shape".into())
            })?);
        }
        if st
            .traces
            .iter()
            .any(|(i, e)| *i >= ns * na || !e.is_finite())
            || st.next.is_some_and(|(s, a)| s >= ns || a >= na)
        {
            return Err(LearnError::StateValue(
                "its traces or its next action are out of range".into(),
            ));
        }
        if !st.episode.is_empty() && method != Method::MonteCarlo {
            return Err(parts(
                "holds an episode's steps".into(),
                "learns from each step and keeps none",
            ));
        }
        if st
            .episode
            .iter()
            .any(|&(s, a, r, s2)| s >= ns || a >= na || s2 >= ns || !r.is_finite())
        {
            return Err(LearnError::StateValue(
                "its episode's steps are out of range or not finite".into(),
            ));
        }
        let Some(q) = tables.pop() else {
            return Err(parts("holds no table".into(), "needs one"));
        };
        let visits = q.all_visits();

        // Per-pair step counts: every update of a pair is counted, and planning adds to the real ones.
        match (self.omega.is_some(), st.step_counts.is_empty()) {
            (true, true) => {
                return Err(parts(
                    "holds no per-pair step counts".into(),
                    "with a per-pair step size needs them",
                ));
            }
            (false, false) => {
                return Err(parts(
                    "holds per-pair step counts".into(),
                    "with one step size for every pair has none",
                ));
            }
            _ => {}
        }
        if !st.step_counts.is_empty() {
            if st.step_counts.len() != ns * na {
                return Err(LearnError::StateCounts(format!(
                    "it holds {} per-pair step counts for {} pairs",
                    st.step_counts.len(),
                    ns * na
                )));
            }
            let planned = method.is_model_based();
            if let Some(i) = (0..ns * na).find(|&i| {
                let (c, v) = (st.step_counts[i], visits[i]);
                if planned { c < v } else { c != v }
            }) {
                return Err(LearnError::StateCounts(format!(
                    "pair {i} (state {}, action {}) counts {} updates but {} visits",
                    i / na,
                    i % na,
                    st.step_counts[i],
                    visits[i]
                )));
            }
        }

        // Target statistics.
        let tracks = !self.moments.is_empty();
        if !tracks && !st.moments.is_empty() {
            return Err(parts(
                "holds target statistics".into(),
                "tracks none here (track_stats is off, or the method keeps a model)",
            ));
        }
        if !st.moments.is_empty() {
            if st.moments.len() != ns * na {
                return Err(LearnError::StateCounts(format!(
                    "it holds target statistics for {} pairs; the agent has {}",
                    st.moments.len(),
                    ns * na
                )));
            }
            for (i, m) in st.moments.iter().enumerate() {
                let at = format!("pair {i} (state {}, action {})", i / na, i % na);
                if !(m.mean.is_finite()
                    && m.m2.is_finite()
                    && m.m2 >= 0.0
                    && (0.0..=1.0 + 1e-9).contains(&m.w2))
                {
                    return Err(LearnError::StateValue(format!(
                        "the target statistics of {at} are mean {}, M₂ {}, Σw² {}: they must be finite, M₂ ≥ 0 and Σw² in [0, 1]",
                        m.mean, m.m2, m.w2
                    )));
                }
                if visits[i] == 0 && *m != Moments::default() {
                    return Err(LearnError::StateCounts(format!(
                        "{at} has target statistics but no visits"
                    )));
                }
            }
        }

        // The model and the queue.
        let model = match (&self.model, st.model) {
            (Some(_), None) => return Err(parts("holds no model".into(), "needs one")),
            (None, Some(_)) => return Err(parts("holds a model".into(), "keeps none")),
            (None, None) => None,
            (Some(_), Some(ms)) => {
                let model = Model::from_state(ns, na, &ms)?;
                if let Some(i) = (0..ns * na).find(|&i| model.count(i / na, i % na) != visits[i]) {
                    return Err(LearnError::StateCounts(format!(
                        "its model counts {} transitions of pair {i} (state {}, action {}), its table {} visits",
                        model.count(i / na, i % na),
                        i / na,
                        i % na,
                        visits[i]
                    )));
                }
                let mut queue = Queue::new(ns * na);
                let threshold = match method {
                    Method::PrioritizedSweeping { threshold, .. } => Some(threshold),
                    _ => None,
                };
                if threshold.is_none() && !ms.queue.is_empty() {
                    return Err(parts("holds a priority queue".into(), "has none"));
                }
                let mut last = None;
                for &(i, p) in &ms.queue {
                    if i >= ns * na || model.count(i / na, i % na) == 0 {
                        return Err(LearnError::StateValue(format!(
                            "its queue holds pair {i}, which its model has never seen"
                        )));
                    }
                    if last.is_some_and(|l| l >= i) {
                        return Err(LearnError::StateCounts(format!(
                            "its queue lists pair {i} out of order or twice"
                        )));
                    }
                    last = Some(i);
                    if !(p.is_finite() && threshold.is_some_and(|t| p > t)) {
                        return Err(LearnError::StateValue(format!(
                            "its queue gives pair {i} priority {p}; priorities are finite and above the threshold {}",
                            threshold.unwrap_or(0.0)
                        )));
                    }
                    queue.raise(i, p);
                }
                Some((model, queue))
            }
        };

        let hidden = match (&self.hidden, st.hidden) {
            (Some(_), None) => {
                return Err(parts("holds no hidden-state critic".into(), "needs one"));
            }
            (None, Some(_)) => {
                return Err(parts("holds a hidden-state critic".into(), "keeps none"));
            }
            (None, None) => None,
            (Some(_), Some(hs)) => {
                let h = Hidden::from_state(hs, ns, na, self.params.q_init)?;
                let taken = h.taken_per_pair(ns);
                if let Some(i) = (0..ns * na).find(|&i| taken[i] != visits[i]) {
                    return Err(LearnError::StateCounts(format!(
                        "its hidden-state critic counts {} updates of pair {i} (state {}, action {}), its table {} visits",
                        taken[i],
                        i / na,
                        i % na,
                        visits[i]
                    )));
                }
                Some(h)
            }
        };

        self.q = q;
        if let Some(h) = hidden {
            self.hidden = Some(Box::new(h));
        }
        if let Some(pair) = &mut self.pair {
            let (Some(b), Some(a)) = (tables.pop(), tables.pop()) else {
                return Err(parts("holds too few tables".into(), "needs three"));
            };
            **pair = (a, b);
        }
        self.traces = st.traces;
        self.next = st.next;
        self.episode = st.episode;
        self.updates = st.updates;
        self.steps = st.step_counts;
        // A state from before statistics existed leaves them off: zeros would lie.
        self.moments = st.moments;
        if let Some((model, queue)) = model {
            self.model = Some(Box::new(model));
            if self.queue.is_some() {
                self.queue = Some(Box::new(queue));
            }
        }
        Ok(self)
    }

    /// The policy's expectation of Q(s′, ·).
    fn expected(&self, s: usize) -> f64 {
        let row = self.q.row(s);
        match self.params.policy {
            Policy::EpsilonGreedy(_) => {
                let mean = row.iter().sum::<f64>() / row.len() as f64;
                (1.0 - self.param) * self.q.max(s) + self.param * mean
            }
            Policy::Softmax(_) => self.behaviour_mean(s, row),
        }
    }

    /// The behaviour's expectation, in state `s`, of the values `row` gives
    /// its actions: the policy's weights come from Q(s, ·) (ε-greedy spreads
    /// its greedy mass over tied actions, as [`Policy::select`] does).
    fn behaviour_mean(&self, s: usize, row: &[f64]) -> f64 {
        let q = self.q.row(s);
        match self.params.policy {
            Policy::EpsilonGreedy(_) => {
                let max = self.q.max(s);
                let (mut tied, mut n) = (0.0, 0usize);
                for (v, h) in q.iter().zip(row) {
                    if *v == max {
                        tied += h;
                        n += 1;
                    }
                }
                let mean = row.iter().sum::<f64>() / row.len() as f64;
                (1.0 - self.param) * tied / n.max(1) as f64 + self.param * mean
            }
            Policy::Softmax(_) => {
                let max = self.q.max(s);
                let weights: Vec<f64> = q
                    .iter()
                    .map(|v| libm::exp((v - max) / self.param))
                    .collect();
                let total: f64 = weights.iter().sum();
                weights.iter().zip(row).map(|(w, h)| w * h).sum::<f64>() / total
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

    /// Move Q(s, a) toward `target` by `alpha`.
    #[inline(always)]
    fn step_toward(&mut self, s: usize, a: usize, target: f64, alpha: f64) {
        let v = (1.0 - alpha) * self.q.get(s, a) + alpha * target;
        self.record(s, a, v);
        self.q.set(s, a, v);
    }

    /// The α of the next update of `pair`, counting it under [`StepSize::PerPair`].
    #[inline]
    fn next_alpha(&mut self, pair: usize) -> f64 {
        match self.omega {
            None => self.alpha,
            Some(omega) => {
                let n = &mut self.steps[pair];
                *n = n.saturating_add(1);
                StepSize::nth(omega, *n)
            }
        }
    }

    /// The α a traced pair moves by (its current one; no update is counted).
    #[inline]
    fn current_alpha(&self, pair: usize) -> f64 {
        match self.omega {
            None => self.alpha,
            Some(omega) => StepSize::nth(omega, self.steps[pair]),
        }
    }

    /// Count the real update of (s, a) toward `target` with the step size
    /// whose [`squares`] are `sq`: visits, updates, and the target statistics
    /// when tracked.
    #[inline(always)]
    fn count_update(&mut self, s: usize, a: usize, target: f64, sq: (f64, f64)) {
        let n = self.q.visit(s, a);
        self.updates += 1;
        if !self.moments.is_empty() {
            self.moments[s * self.q.n_actions() + a].push(n, target, sq);
        }
    }
}

impl Learner for Agent {
    fn begin_episode(&mut self, episode: usize, episodes: usize) {
        self.param = self.params.policy.schedule().value(episode, episodes);
        if let Some(alpha) = self.params.step_size.episode_value(episode, episodes) {
            self.alpha = alpha;
            self.squares = squares(alpha);
        }
        self.traces.clear();
        self.next = None;
        // A loop that never called end_episode: learn from what it left before starting again.
        if !self.episode.is_empty() {
            self.learn_episode();
        }
    }

    #[inline(always)]
    fn act<R: Rng>(&mut self, s: usize, rng: &mut R) -> usize {
        if self.forced.is_none() && self.next.is_none() {
            return self.params.policy.select(&self.q, s, self.param, rng);
        }
        self.act_other(s, rng)
    }

    #[inline(always)]
    fn learn<R: Rng>(&mut self, s: usize, a: usize, r: f64, s_next: usize, rng: &mut R) {
        // The paper's Q-learning is the hot path of every benchmark: keep it small
        // enough to inline into the episode loop; every other method goes out of line.
        if self.plain {
            let target = r + self.params.gamma * self.q.max(s_next);
            let alpha = self.alpha;
            self.step_toward(s, a, target, alpha);
            self.count_update(s, a, target, self.squares);
        } else {
            self.learn_other(s, a, r, s_next, rng);
        }
    }

    fn end_episode(&mut self) {
        if !self.episode.is_empty() {
            self.learn_episode();
        }
    }

    fn wants_hidden(&self) -> bool {
        self.hidden.is_some()
    }

    fn wants_counterfactuals(&self) -> bool {
        self.hidden.is_some()
            && matches!(
                self.params.method,
                Method::Asymmetric {
                    counterfactual_looks: true,
                    ..
                }
            )
    }

    fn learn_counterfactual(&mut self, s: usize, a: usize, r: f64, s_next: usize) {
        if let Some((target, alpha)) = self.learn_asymmetric(s, a, r, s_next, false) {
            self.count_update(s, a, target, squares(alpha));
        }
    }

    fn learn_critic(&mut self, s: usize, a: usize, r: f64, s_next: usize) {
        let Some(mut h) = self.hidden.take() else {
            return;
        };
        let (x, target) = self.critic_target(&mut h, s, a, r, s_next);
        let pair = s * self.q.n_actions() + a;
        let v = h.update_critic(x, a, pair, target, self.critic_step());
        let sum = h.sum(pair);
        self.hidden = Some(h);
        self.record(s, a, v);
        // Q(s, a) follows its rows' new values (its weights are unchanged).
        let taken = self.q.visits(s, a);
        if taken > 0 {
            let q = sum / f64::from(taken);
            self.record(s, a, q);
            self.q.set(s, a, q);
        }
    }

    fn see_hidden(&mut self, key: u64) {
        if let Some(h) = self.hidden.as_deref_mut() {
            h.before = h.after;
            h.after = key;
            h.outcomes.clear();
        }
    }

    fn wants_outcomes(&self) -> bool {
        self.hidden.is_some()
            && matches!(
                self.params.method,
                Method::Asymmetric {
                    expected_flips: true,
                    ..
                }
            )
    }

    fn see_outcomes(&mut self, outcomes: &Outcomes) {
        if self.wants_outcomes()
            && let Some(h) = self.hidden.as_deref_mut()
        {
            h.see_outcomes(outcomes);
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
            _ => self.params.policy.select(&self.q, s, self.param, rng),
        }
    }

    /// [`Learner::learn`] for every method and step size but plain Q-learning with one α.
    #[inline(never)]
    fn learn_other<R: Rng>(&mut self, s: usize, a: usize, r: f64, s_next: usize, rng: &mut R) {
        let gamma = self.params.gamma;
        let here = s * self.q.n_actions() + a;
        let max_before = self.q.max(s);
        let (target, alpha) = match self.params.method {
            Method::MonteCarlo => {
                self.episode.push((s, a, r, s_next));
                return;
            }
            Method::Asymmetric { .. } => match self.learn_asymmetric(s, a, r, s_next, true) {
                Some(step) => step,
                None => return,
            },
            Method::QLearning | Method::DynaQ { .. } | Method::PrioritizedSweeping { .. } => {
                let next = match &self.forced {
                    Some(groups) => self.forced_value(s_next, groups),
                    None => self.q.max(s_next),
                };
                let target = r + gamma * next;
                let alpha = self.next_alpha(here);
                self.step_toward(s, a, target, alpha);
                (target, alpha)
            }
            Method::Sarsa => {
                let a_next = self.params.policy.select(&self.q, s_next, self.param, rng);
                let target = r + gamma * self.q.get(s_next, a_next);
                let alpha = self.next_alpha(here);
                self.step_toward(s, a, target, alpha);
                self.next = Some((s_next, a_next));
                (target, alpha)
            }
            Method::ExpectedSarsa => {
                let target = r + gamma * self.expected(s_next);
                let alpha = self.next_alpha(here);
                self.step_toward(s, a, target, alpha);
                (target, alpha)
            }
            Method::DoubleQ => {
                let alpha = self.next_alpha(here);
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
                let target = r + gamma * other.get(s_next, chosen);
                let v = (1.0 - alpha) * upd.get(s, a) + alpha * target;
                upd.set(s, a, v);
                let mean = 0.5 * (pair.0.get(s, a) + pair.1.get(s, a));
                self.record(s, a, v);
                self.q.set(s, a, mean);
                (target, alpha)
            }
            Method::QLambda { lambda } => {
                let a_next = self.params.policy.select(&self.q, s_next, self.param, rng);
                let greedy_next = self.q.get(s_next, a_next) == self.q.max(s_next);
                let target = r + gamma * self.q.max(s_next);
                let delta = target - self.q.get(s, a);
                let n = self.q.n_actions();
                let alpha = self.next_alpha(here);
                match self.traces.iter_mut().find(|(i, _)| *i == here) {
                    Some(t) => t.1 = 1.0,
                    None => self.traces.push((here, 1.0)),
                }
                let decay = if greedy_next { gamma * lambda } else { 0.0 };
                let traces = std::mem::take(&mut self.traces);
                let mut kept = Vec::with_capacity(traces.len());
                for (i, e) in traces {
                    let (ts, ta) = (i / n, i % n);
                    let v = self.q.get(ts, ta) + self.current_alpha(i) * delta * e;
                    self.record(ts, ta, v);
                    self.q.set(ts, ta, v);
                    if e * decay >= TRACE_FLOOR {
                        kept.push((i, e * decay));
                    }
                }
                self.traces = kept;
                self.next = Some((s_next, a_next));
                (target, alpha)
            }
        };
        // Planning before counting, so that a divergence it causes is dated to this step.
        match self.params.method {
            Method::DynaQ { planning_steps } => {
                self.plan_dyna(here, r, s_next, planning_steps, rng)
            }
            Method::PrioritizedSweeping {
                planning_steps,
                threshold,
            } => self.sweep(here, r, s_next, max_before, planning_steps, threshold),
            _ => {}
        }
        self.count_update(s, a, target, squares(alpha));
    }

    /// The asymmetric learner's update of (s, a) from (r, s′), with the world
    /// keys [`Learner::see_hidden`] gave: H(x, a) toward y = r + γ V(x′), then
    /// Q(s, a) = the mean of H(·, a) over the rows behind s, each weighted by
    /// how often the pair was updated there. The target and the step size its
    /// statistics count (a mean's, 1/n); `None` without a critic.
    fn learn_asymmetric(
        &mut self,
        s: usize,
        a: usize,
        r: f64,
        s_next: usize,
        real: bool,
    ) -> Option<(f64, f64)> {
        let mut h = self.hidden.take()?;
        let here = s * self.q.n_actions() + a;
        let (x, target) = self.critic_target(&mut h, s, a, r, s_next);
        if real {
            h.baseline = self.behaviour_mean(s, h.values(x));
        }
        let baseline = h.baseline;
        let (v, sum) = h.update(x, a, here, target, self.critic_step());
        self.hidden = Some(h);
        self.record(s, a, v);
        let taken = self.q.visits(s, a) + 1;
        let q = sum / f64::from(taken);
        self.record(s, a, q);
        self.q.set(s, a, q);
        self.next_alpha(here);
        Some((target - baseline, 1.0 / f64::from(taken)))
    }

    /// The critic's row of (the world before the step, `s`) and the target
    /// r + γ V(x′) of action `a`'s step from it to `s_next` (the world
    /// after): V(x′) of the outcome that happened, or, given the step's
    /// [`Outcomes`], their expectation Σₒ pₒ V(x′ₒ) when every outcome's row
    /// was met.
    fn critic_target(
        &self,
        h: &mut Hidden,
        s: usize,
        a: usize,
        r: f64,
        s_next: usize,
    ) -> (usize, f64) {
        let (x, x_next) = (h.row(h.before, s), h.row(h.after, s_next));
        let next = self
            .expected_next(h, a)
            .unwrap_or_else(|| self.behaviour_mean(s_next, h.values(x_next)));
        (x, r + self.params.gamma * next)
    }

    /// Σₒ pₒ V(x′ₒ) over the step's outcomes, for action `a`'s look; `None`
    /// without outcomes listing `a`, or when an outcome's row was never met
    /// (its value would be the initial one, not a value learned).
    fn expected_next(&self, h: &Hidden, a: usize) -> Option<f64> {
        let o = &h.outcomes;
        let k = o.column(a)?;
        let m = o.actions.len();
        let mut sum = 0.0;
        for (i, (world, &p)) in o.worlds.iter().zip(&h.probs).enumerate() {
            let s = *o.states.get(i * m + k)?;
            let row = h.find(world.key, s)?;
            sum += p * self.behaviour_mean(s, h.values(row));
        }
        Some(sum)
    }

    /// The critic's step size for an entry's n-th update: the configured one,
    /// per entry when it is per pair.
    fn critic_step(&self) -> impl Fn(u32) -> f64 + use<> {
        let (alpha, omega) = (self.alpha, self.omega);
        move |n| omega.map_or(alpha, |w| StepSize::nth(w, n))
    }

    /// Monte Carlo at the end of an episode: the returns of its steps,
    /// bootstrapped past the time limit with the behaviour's expectation of
    /// Q(s_T, ·), then one update of each step's pair toward its return, in
    /// time order (so a pair's per-pair step count and statistics see its
    /// returns in the order they began).
    fn learn_episode(&mut self) {
        let steps = std::mem::take(&mut self.episode);
        let Some(&(_, _, _, last)) = steps.last() else {
            return;
        };
        let gamma = self.params.gamma;
        let mut returns = vec![0.0; steps.len()];
        let mut g = self.expected(last);
        for (t, &(_, _, r, _)) in steps.iter().enumerate().rev() {
            g = r + gamma * g;
            returns[t] = g;
        }
        let n = self.q.n_actions();
        for (&(s, a, _, _), &g) in steps.iter().zip(&returns) {
            let alpha = self.next_alpha(s * n + a);
            self.step_toward(s, a, g, alpha);
            self.count_update(s, a, g, squares(alpha));
        }
        // Keep the buffer's capacity for the next episode.
        self.episode = steps;
        self.episode.clear();
    }

    /// Dyna-Q after the real update of `here`: learn the transition, then
    /// `steps` sample updates of pairs drawn uniformly among those seen.
    fn plan_dyna<R: Rng>(&mut self, here: usize, r: f64, s_next: usize, steps: u32, rng: &mut R) {
        let Some(mut model) = self.model.take() else {
            return;
        };
        model.observe(here, r, s_next);
        let (gamma, n) = (self.params.gamma, self.q.n_actions());
        for _ in 0..steps {
            let seen = model.seen();
            let k = if seen.len() == 1 {
                0
            } else {
                rng.random_range(0..seen.len())
            };
            let pair = seen[k] as usize;
            let next = model.sample_next(pair, rng);
            let target = model.reward_mean(pair / n, pair % n) + gamma * self.q.max(next);
            let alpha = self.next_alpha(pair);
            self.step_toward(pair / n, pair % n, target, alpha);
        }
        self.model = Some(model);
    }

    /// Prioritized sweeping after the real update of `here` (whose state's
    /// maximum was `max_before`): learn the transition, queue what it changed,
    /// then up to `steps` expected updates of the pairs of highest priority.
    /// Without planning the queue would never be read, so it is not kept.
    fn sweep(
        &mut self,
        here: usize,
        r: f64,
        s_next: usize,
        max_before: f64,
        steps: u32,
        threshold: f64,
    ) {
        let (Some(mut model), Some(mut queue)) = (self.model.take(), self.queue.take()) else {
            return;
        };
        model.observe(here, r, s_next);
        if steps > 0 {
            let (gamma, n) = (self.params.gamma, self.q.n_actions());
            self.requeue(&model, &mut queue, here, max_before, threshold);
            for _ in 0..steps {
                let Some(pair) = queue.pop() else {
                    break;
                };
                let (s, a) = (pair / n, pair % n);
                let before = self.q.max(s);
                let target = model.backup(pair, &self.q, gamma);
                let alpha = self.next_alpha(pair);
                self.step_toward(s, a, target, alpha);
                self.requeue(&model, &mut queue, pair, before, threshold);
            }
        }
        self.model = Some(model);
        self.queue = Some(queue);
    }

    /// After an update of `pair`: queue it if |B − Q| still exceeds the
    /// threshold, and, when its state's maximum moved from `max_before`,
    /// every predecessor of its state whose |B − Q| does.
    fn requeue(
        &self,
        model: &Model,
        queue: &mut Queue,
        pair: usize,
        max_before: f64,
        threshold: f64,
    ) {
        let (gamma, n) = (self.params.gamma, self.q.n_actions());
        let error = |p: usize| (model.backup(p, &self.q, gamma) - self.q.get(p / n, p % n)).abs();
        let e = error(pair);
        if e > threshold {
            queue.raise(pair, e);
        }
        let s = pair / n;
        if self.q.max(s) != max_before {
            for &p in model.predecessors(s) {
                let e = error(p as usize);
                if e > threshold {
                    queue.raise(p as usize, e);
                }
            }
        }
    }
}
#[cfg(test)]
mod tests {
    use super::*;
    use crate::Schedule;

    fn make(method: Method, ns: usize, na: usize, alpha: f64, policy: Policy) -> Agent {
        let params = AgentParams {
            method,
            step_size: StepSize::Constant(alpha),
            gamma: 0.9,
            policy,
            ..AgentParams::default()
        };
        Agent::new(&params, ns, na).unwrap()
    }
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// One state, `n` actions whose rewards are noise around 0 and one action
    /// with a known mean: the classic setting where max over noisy estimates is
    /// biased upward.
    fn noisy_estimates(method: Method) -> f64 {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
        let policy = Policy::EpsilonGreedy(Schedule::Constant(1.0));
        let mut agent = make(method, 2, 10, 0.1, policy);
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
            Method::MonteCarlo,
            Method::Asymmetric {
                counterfactual_looks: false,
                expected_flips: false,
            },
        ] {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(8);
            let policy = Policy::EpsilonGreedy(Schedule::Constant(0.2));
            let mut agent = make(method, 6, 2, 0.3, policy);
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
        let mut agent = make(Method::QLearning, 1, 4, 0.3, policy)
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
        let refused = |method, groups: Vec<Vec<usize>>| {
            make(method, 1, 4, 0.3, policy)
                .with_forced(groups)
                .unwrap_err()
                .to_string()
        };
        assert_eq!(
            refused(Method::Sarsa, vec![vec![1]]),
            "forced action groups need the Q-learning method; this agent's is Sarsa"
        );
        assert_eq!(
            refused(Method::QLearning, vec![]),
            "no forced action groups were given; give at least one"
        );
        assert_eq!(
            refused(Method::QLearning, vec![vec![1], vec![]]),
            "forced action group 1 is empty; every group needs an action"
        );
        assert_eq!(
            refused(Method::QLearning, vec![vec![1, 4]]),
            "forced action group 0 holds action 4; this agent has actions 0..4"
        );
    }

    #[test]
    fn state_round_trips_for_every_method() {
        for method in [
            Method::QLearning,
            Method::DoubleQ,
            Method::QLambda { lambda: 0.8 },
            Method::Sarsa,
            Method::MonteCarlo,
            Method::Asymmetric {
                counterfactual_looks: true,
                expected_flips: false,
            },
        ] {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
            let policy = Policy::EpsilonGreedy(Schedule::Constant(0.5));
            let mut agent = make(method, 3, 4, 0.3, policy);
            agent.begin_episode(0, 1);
            for i in 0..100 {
                let a = agent.act(i % 3, &mut rng);
                agent.see_hidden((i % 5) as u64);
                agent.learn(i % 3, a, 1.0, (i + 1) % 3, &mut rng);
                if agent.wants_counterfactuals() {
                    agent.learn_counterfactual(i % 3, (a + 1) % 4, 0.5, (i + 2) % 3);
                }
            }
            let fresh = super::Agent::new(agent.params(), 3, 4).unwrap();
            let restored = fresh.restore(agent.state()).unwrap();
            assert_eq!(restored.state(), agent.state());
            assert!(restored.q() == agent.q());
        }
    }

    /// A loop 0 → 1 → 2 → 0 with one action, paying 1 on leaving state 2, in
    /// episodes of three steps from state 0, γ = ½, α = 1/n: the returns are
    /// hand-computable. Episode 1 (Q = 0, so V(s_T = 0) = 0): G = ¼, ½, 1.
    /// Episode 2 (V(0) = Q(0) = ¼): G₂ = 1 + ½·¼ = 9/8, G₁ = 9/16, G₀ = 9/32;
    /// each Q is the mean of its two returns. Nothing moves before an episode ends.
    #[test]
    fn monte_carlo_learns_the_mean_bootstrapped_return_at_the_end_of_each_episode() {
        let params = AgentParams {
            method: Method::MonteCarlo,
            step_size: StepSize::PerPair { omega: 1.0 },
            gamma: 0.5,
            policy: Policy::EpsilonGreedy(Schedule::Constant(0.1)),
            track_stats: true,
            ..AgentParams::default()
        };
        let mut agent = Agent::new(&params, 3, 1).unwrap();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let mut episode = |agent: &mut Agent| {
            agent.begin_episode(0, 2);
            for s in 0..3 {
                let a = agent.act(s, &mut rng);
                agent.learn(s, a, if s == 2 { 1.0 } else { 0.0 }, (s + 1) % 3, &mut rng);
                assert_eq!(agent.updates, 0, "Monte Carlo waits for the episode's end");
            }
            let before = agent.q().clone();
            agent.end_episode();
            before
        };
        let first = episode(&mut agent);
        assert_eq!(first.values(), &[0.0; 3]);
        assert_eq!(agent.q().values(), &[0.25, 0.5, 1.0]);
        agent.updates = 0;
        episode(&mut agent);
        assert_eq!(
            agent.q().values(),
            &[
                (0.25 + 0.28125) / 2.0,
                (0.5 + 0.5625) / 2.0,
                (1.0 + 1.125) / 2.0
            ]
        );
        // Returns 1 and 9/8: sd = (1/8)/√2, Σw² = ½, se = 1/16.
        let st = agent.pair_stats(2, 0).unwrap();
        assert_eq!((st.n, st.sum_w2), (2, 0.5));
        assert!((st.se - 0.0625).abs() < 1e-15, "{st:?}");
        // An agent of another method refuses an episode's steps.
        let mut state = agent.state();
        state.episode = vec![(0, 0, 0.0, 1)];
        let q = Agent::new(
            &AgentParams {
                method: Method::QLearning,
                ..params
            },
            3,
            1,
        )
        .unwrap();
        let err = q.restore(state).unwrap_err().to_string();
        assert!(err.contains("holds an episode's steps"), "{err}");
    }

    /// Halfway through an episode the steps are part of the state: a restored
    /// agent ends the episode with the same table.
    #[test]
    fn monte_carlo_keeps_an_unfinished_episode_across_restore() {
        let policy = Policy::EpsilonGreedy(Schedule::Constant(0.5));
        let mut agent = make(Method::MonteCarlo, 3, 2, 0.3, policy);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        agent.begin_episode(0, 1);
        for i in 0..7 {
            let a = agent.act(i % 3, &mut rng);
            agent.learn(i % 3, a, a as f64, (i + 1) % 3, &mut rng);
        }
        let st = agent.state();
        assert_eq!(st.episode.len(), 7);
        let mut restored = Agent::new(agent.params(), 3, 2)
            .unwrap()
            .restore(st)
            .unwrap();
        agent.end_episode();
        restored.end_episode();
        assert!(agent.q() == restored.q() && agent.state() == restored.state());
        assert!(agent.state().episode.is_empty() && agent.q().max(0) > 0.0);
    }

    /// An aliased case: from observation 0, action 0 leads to hidden state
    /// x₁ and action 1 (paying 0.05) to x₂, both seen as observation 1; there
    /// action 0 pays 1 in x₁ and action 1 pays 0.6 in x₂, then the episode
    /// ends (observation 2, never acted in). Q-learning's targets at
    /// observation 0 both bootstrap on maxₐ Q(1, a), so its fixed point prefers
    /// action 1 by the 0.05; Monte Carlo averages the returns that really
    /// followed. Under uniform exploration that is γ·½·1 = 0.45 against
    /// 0.05 + γ·½·0.6 = 0.32, and the fixed point iterated from there is
    /// action 0 then 0, the best memoryless policy (return 0.9 against 0.59).
    /// (Action 1 then 1 is a Monte-Carlo fixed point too, self-consistent under
    /// its own ε-greedy behaviour: from a start that locks into it, such as
    /// ε = 0.1 from the first episode, Monte Carlo stays there. So ε starts at 1.)
    #[test]
    fn on_an_aliased_state_monte_carlo_prefers_what_its_fixed_point_prefers() {
        for seed in 1..=20 {
            let mc = aliased_case(Method::MonteCarlo, seed);
            let row = mc.q().row(0).to_vec();
            assert_eq!(
                (mc.q().greedy(0), mc.q().greedy(1)),
                (0, 0),
                "Monte Carlo, seed {seed}: {row:?}"
            );
            assert!(
                row[0] - row[1] > 0.5,
                "Monte Carlo's margin, seed {seed}: {row:?}"
            );
            let q = aliased_case(Method::QLearning, seed);
            let row = q.q().row(0).to_vec();
            assert_eq!(q.q().greedy(0), 1, "Q-learning, seed {seed}: {row:?}");
        }
    }

    /// An agent of `method` after 3000 episodes of the aliased case above
    /// (per-pair α = 1/n, γ = 0.9, ε from 1 to 0.1 over the first 20%),
    /// told the world's state (worlds 0, 1 + its first action, then 3), which
    /// only a learner with a critic over it reads.
    fn aliased_case(method: Method, seed: u64) -> Agent {
        let params = AgentParams {
            method,
            step_size: StepSize::PerPair { omega: 1.0 },
            gamma: 0.9,
            policy: Policy::EpsilonGreedy(Schedule::Linear {
                start: 1.0,
                end: 0.1,
                fraction: 0.2,
            }),
            track_stats: true,
            ..AgentParams::default()
        };
        let mut agent = Agent::new(&params, 3, 2).unwrap();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        for ep in 0..3000 {
            agent.begin_episode(ep, 3000);
            agent.see_hidden(0);
            let a = agent.act(0, &mut rng);
            agent.see_hidden(1 + a as u64);
            agent.learn(0, a, if a == 1 { 0.05 } else { 0.0 }, 1, &mut rng);
            let b = agent.act(1, &mut rng);
            let r = match (a, b) {
                (0, 0) => 1.0,
                (1, 1) => 0.6,
                _ => 0.0,
            };
            agent.see_hidden(3);
            agent.learn(1, b, r, 2, &mut rng);
            agent.end_episode();
        }
        agent
    }

    /// The aliased case above, with the world's state told: observation 0 is
    /// world 0; action 0 leads to world 1, action 1 (paying 0.05) to world 2,
    /// both seen as observation 1; there action 0 pays 1 in world 1 and action
    /// 1 pays 0.6 in world 2, then world 3 (observation 2) ends the episode.
    /// The asymmetric learner's targets at observation 0 bootstrap on
    /// H(world, observation 1), which tells the two apart, so it prefers what
    /// Monte Carlo prefers, action 0 then 0, where Q-learning prefers action 1
    /// (the test above). By hand at ε = 0.1 with greedy action 0 in
    /// observation 1: V(x₁) = 0.9·1 + 0.1·½ = 0.95 and V(x₂) = 0.1·½·0.6 = 0.03,
    /// so Q(0, 0) → 0.9·0.95 = 0.855 and Q(0, 1) → 0.05 + 0.9·0.03 = 0.077 (H
    /// with ω = 1 still averages in the targets of the early, more random
    /// episodes). Like Monte Carlo it has the second, self-consistent fixed
    /// point "1 then 1", so ε starts at 1 here too.
    #[test]
    fn on_an_aliased_state_the_asymmetric_learner_prefers_the_best_memoryless_action() {
        for seed in 1..=20 {
            let method = Method::Asymmetric {
                counterfactual_looks: false,
                expected_flips: false,
            };
            let agent = aliased_case(method, seed);
            assert!(agent.wants_hidden() && !agent.wants_counterfactuals());
            let row = agent.q().row(0).to_vec();
            assert_eq!(agent.q().greedy(0), 0, "seed {seed}: {row:?}");
            assert_eq!(
                agent.q().greedy(1),
                0,
                "seed {seed}: {:?}",
                agent.q().row(1)
            );
            assert!(row[0] - row[1] > 0.5, "seed {seed}: {row:?}");
            assert!(
                row[0] < 0.855 + 1e-9 && row[1] > 0.05,
                "seed {seed}: {row:?}"
            );
            assert!(agent.decision(0).is_some_and(|d| d.decided), "seed {seed}");
        }
    }

    /// Counterfactual looks: an action never taken is learned from what it
    /// would have brought, and counted as that pair's update; an agent of
    /// another method, or one without them, learns nothing from them.
    #[test]
    fn counterfactual_updates_teach_the_action_not_taken() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let greedy_only = Policy::EpsilonGreedy(Schedule::Constant(0.0));
        let asym = |looks| {
            make(
                Method::Asymmetric {
                    counterfactual_looks: looks,
                    expected_flips: false,
                },
                1,
                2,
                0.5,
                greedy_only,
            )
        };
        let mut agent = asym(true);
        agent.begin_episode(0, 1);
        for _ in 0..50 {
            agent.see_hidden(0);
            let a = agent.act(0, &mut rng);
            assert_eq!(
                a, 0,
                "ties go to the lowest index until action 1 is learned"
            );
            agent.learn(0, a, 0.0, 0, &mut rng);
            agent.learn_counterfactual(0, 1, -1.0, 0);
        }
        assert_eq!(agent.q().visits(0, 1), 50);
        assert!(agent.q().get(0, 1) < -0.9, "{:?}", agent.q().row(0));
        let mut plain = asym(false);
        assert!(!plain.wants_counterfactuals());
        let mut q = make(Method::QLearning, 1, 2, 0.5, greedy_only);
        assert!(!q.wants_hidden() && !q.wants_counterfactuals());
        q.learn_counterfactual(0, 1, -1.0, 0);
        assert_eq!(q.q().visits(0, 1), 0);
        // A saved critic does not fit an agent that keeps none, and the reverse.
        plain.see_hidden(0);
        plain.learn(0, 0, 1.0, 0, &mut rng);
        let err = make(Method::QLearning, 1, 2, 0.5, greedy_only)
            .restore(plain.state())
            .unwrap_err()
            .to_string();
        assert!(err.contains("holds a hidden-state critic"), "{err}");
        let err = asym(false).restore(q.state()).unwrap_err().to_string();
        assert!(err.contains("holds no hidden-state critic"), "{err}");
        let mut bad = plain.state();
        if let Some(h) = bad.hidden.as_mut() {
            h.values[0] = f64::NAN;
        }
        let err = asym(false).restore(bad).unwrap_err().to_string();
        assert!(err.contains("not finite"), "{err}");
    }

    /// The critic learns from a percept the agent did not have: the agent's
    /// visits stay, its Q(s, a) follows the critic's rows with the weights it
    /// had, and Q stays the count-weighted mean of the rows behind it.
    #[test]
    fn critic_only_updates_move_the_critic_and_not_the_agents_counts() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
        let policy = Policy::EpsilonGreedy(Schedule::Constant(0.3));
        let mut agent = make(
            Method::Asymmetric {
                counterfactual_looks: true,
                expected_flips: false,
            },
            2,
            2,
            0.5,
            policy,
        );
        agent.begin_episode(0, 1);
        for i in 0..40u64 {
            agent.see_hidden(i % 3);
            let a = agent.act(0, &mut rng);
            agent.learn(0, a, 1.0, 1, &mut rng);
            agent.learn_counterfactual(0, 1 - a, 0.5, 1);
            // State 1 is a percept it could have had in the same world.
            agent.learn_critic(1, a, -1.0, 0);
        }
        assert_eq!(agent.q().visits(1, 0) + agent.q().visits(1, 1), 0);
        assert_eq!(agent.q().visits(0, 0) + agent.q().visits(0, 1), 80);
        let st = agent.state();
        let h = st.hidden.as_ref().unwrap();
        let rows_of = |s: u32| h.rows.iter().enumerate().filter(move |(_, r)| r.1 == s);
        assert!(rows_of(1).count() > 0, "the critic met state 1's rows");
        for a in 0..2 {
            let (mut sum, mut taken) = (0.0, 0);
            for (i, _) in rows_of(0) {
                sum += f64::from(h.taken[i * 2 + a]) * h.values[i * 2 + a];
                taken += h.taken[i * 2 + a];
            }
            assert_eq!(taken, agent.q().visits(0, a));
            assert!((sum / f64::from(taken) - agent.q().get(0, a)).abs() < 1e-12);
        }
        for (i, _) in rows_of(1) {
            assert_eq!(h.taken[i * 2] + h.taken[i * 2 + 1], 0);
            assert!(h.counts[i * 2] + h.counts[i * 2 + 1] > 0);
        }
    }

    /// Given the step's outcomes, the critic's target is their expectation
    /// r + γ Σₒ pₒ V(x′ₒ), pₒ under the flip probability it has measured,
    /// when every outcome's row was met, the sampled one otherwise, and
    /// outcomes are ignored by a learner that did not ask.
    #[test]
    fn expected_flips_take_the_targets_expectation_over_the_outcomes() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
        let policy = Policy::EpsilonGreedy(Schedule::Constant(0.0));
        let mut target_of = |expected_flips: bool, second_key: u64| {
            // α = 1: a critic entry is its last target.
            let mut agent = make(
                Method::Asymmetric {
                    counterfactual_looks: false,
                    expected_flips,
                },
                2,
                2,
                1.0,
                policy,
            );
            assert_eq!(agent.wants_outcomes(), expected_flips);
            agent.begin_episode(0, 1);
            // Rows (20, 1) worth 4 and (21, 1) worth 2 (action 1, greedy there).
            for (key, next, r) in [(20, 30, 4.0), (21, 31, 2.0)] {
                agent.see_hidden(key);
                agent.learn(0, 0, 0.0, 1, &mut rng);
                agent.see_hidden(next);
                agent.learn(1, 1, r, 0, &mut rng);
            }
            // The step under test: from (31, 0) to (20, 1), where one light
            // it read stayed, or to (second_key, 1), had it flipped. The
            // first light read makes the measured flip probability
            // (0 + 1) / (1 + 2) = ⅓.
            agent.see_hidden(20);
            let world = |key, flipped, stayed| Outcome {
                key,
                flipped,
                stayed,
                new: 0,
            };
            agent.see_outcomes(&Outcomes {
                actions: vec![0, 1],
                worlds: vec![world(20, 0, 1), world(second_key, 1, 0)],
                states: vec![1, 1, 1, 1],
            });
            agent.learn(0, 0, 1.0, 1, &mut rng);
            let st = agent.state();
            let h = st.hidden.unwrap();
            assert_eq!(
                (h.flips, h.reads),
                if expected_flips { (0, 1) } else { (0, 0) }
            );
            let row = h.rows.iter().position(|&r| r == (31, 0)).unwrap();
            h.values[row * 2]
        };
        let expected = 1.0 + 0.9 * (2.0 / 3.0 * 4.0 + 1.0 / 3.0 * 2.0);
        assert!((target_of(true, 21) - expected).abs() < 1e-12);
        // Without the flag, or with an outcome never met: the sampled target.
        let sampled = 1.0 + 0.9 * 4.0;
        assert!((target_of(false, 21) - sampled).abs() < 1e-12);
        assert!((target_of(true, 99) - sampled).abs() < 1e-12);
        let o = Outcome {
            key: 0,
            flipped: 2,
            stayed: 1,
            new: 1,
        };
        assert!((o.probability(0.1) - 0.1 * 0.1 * 0.9 * 0.5).abs() < 1e-15);
    }
}
