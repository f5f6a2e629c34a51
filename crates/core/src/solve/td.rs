//! The fixed point of Q-learning over the seven-digit state, computed exactly
//! on the chain (no sampling): what a tabular TD learner over the paper's
//! aliased state converges to, if it converges, under a given behaviour.
//!
//! Over a partially observable chain, a table Q(o, a) over state codes o that
//! is updated at every step toward r + γ max_a′ Q(o′, a′) has, for a fixed
//! behaviour μ, the fixed point
//!
//! Q(o, a) = Σ_{x of code o} d(x) μ(a | o) [r(x, a) + γ Σ_x′ P(x′ | x, a) max_a′ Q(o(x′), a′)]
//!           / Σ_{x of code o} d(x) μ(a | o),
//!
//! where d(x) = Σ_{t<T} P(xₜ = x) is the behaviour's visitation of chain state
//! x over an episode (each step is one update; the time limit is not a
//! terminal state, so every step bootstraps). μ(a | o) is the same for every
//! chain state of a code, so it cancels: for any behaviour that tries every
//! action, the fixed point depends on the behaviour only through d(x | o), and
//! for a fixed d it is unique (the map is a γ-contraction in the max norm: an
//! average of Bellman optimality backups). It is found by iterating that map
//! ([`Model::td_q`]).
//!
//! The behaviour itself depends on Q (ε-greedy in Q), so the learner's fixed
//! point is a Q that reproduces itself: Q → ε-greedy behaviour → d → Q.
//! [`Model::td_fixed_point`] iterates that loop and reports whether it
//! settles (the behaviour's greedy actions repeat) or chatters (a cycle of
//! greedy policies, none of which reproduces itself: Gordon's chattering).
//! Singh, Jaakkola and Jordan (1994) showed that over aliased states this
//! fixed point need not be the best memoryless policy; this module measures
//! whether it is on a given map.
//!
//! Two other learners ([`Learner`]) have other fixed points under the same
//! behaviour, and the same loop finds theirs:
//!
//! - **SARSA(0)** bootstraps on the behaviour's own next action: the max
//!   above becomes Σ_a′ μ(a′ | o′) Q(o′, a′), a linear γ-contraction, so
//!   the fixed point now depends on μ beyond d;
//! - **on-policy Monte Carlo (λ = 1)** averages the returns that follow:
//!   Q(o, a) = Σ_{x of code o} d(x) [r(x, a) + γ Σ_x′ P(x′ | x, a) V^μ(x′)] / Σ d(x),
//!   with V^μ the behaviour's exact value on the full chain (policy
//!   evaluation to 10⁻¹³), so no code's aliasing enters a successor's
//!   value; only the average over the chain states of o itself remains.
//!   The time limit is bootstrapped as above (V^μ is the stationary,
//!   infinite-horizon value): this is the limit of TD(λ → 1) under the same
//!   convention, not of a learner that truncates each return at step 100.

use glance_world::Action;

use super::{Forward, Model, Policy, Value};
use crate::state;

/// Actions per state code.
const A: usize = Action::COUNT;

/// Per state code, the bit set (bit a = action a) of the actions the
/// behaviour treats as greedy: ties share the greedy mass, as the learner
/// picks among tied maxima uniformly.
pub type Greedy = Vec<u32>;

/// Every action greedy: the uniform behaviour, whatever ε.
const ALL: u32 = (1 << A) - 1;

/// Q-values closer than this (relative to the larger, at least 1) are a tie.
const TIE: f64 = 1e-10;

/// The value iteration of [`Model::td_q`] stops when no Q-value moves by more
/// than this (relative to the largest, at least 1): the fixed point is then
/// within γ/(1 − γ) times that.
const CONVERGED: f64 = 1e-13;

/// The most value-iteration sweeps of one [`Model::td_q`] (γ = 0.9 needs about 300 from 0).
const MAX_SWEEPS: usize = 100_000;

/// Whose fixed point: what the update bootstraps on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Learner {
    /// Q-learning: r + γ max_a′ Q(o′, a′).
    Q,
    /// SARSA(0): r + γ Σ_a′ μ(a′ | o′) Q(o′, a′).
    Sarsa,
    /// On-policy Monte Carlo (λ = 1): r + γ V^μ(x′), the behaviour's exact
    /// value of the true successor chain state.
    MonteCarlo,
}

impl Learner {
    /// Every learner, in the order of their names.
    pub const ALL: [Learner; 3] = [Learner::Q, Learner::Sarsa, Learner::MonteCarlo];

    /// The short name (`q`, `sarsa`, `mc`).
    pub fn name(self) -> &'static str {
        match self {
            Learner::Q => "q",
            Learner::Sarsa => "sarsa",
            Learner::MonteCarlo => "mc",
        }
    }

    /// The learner of a short name.
    pub fn parse(name: &str) -> Option<Learner> {
        Learner::ALL.into_iter().find(|l| l.name() == name)
    }

    /// The name in prose (`Q-learning`, `SARSA(0)`, `Monte-Carlo control (λ = 1)`).
    pub fn title(self) -> &'static str {
        match self {
            Learner::Q => "Q-learning",
            Learner::Sarsa => "SARSA(0)",
            Learner::MonteCarlo => "Monte-Carlo control (λ = 1)",
        }
    }
}

/// The Q-learning fixed point under one behaviour, with its greedy policy.
#[derive(Clone, Debug)]
pub struct TdQ {
    /// Q(o, a), state code × 28 actions; 0 (the learner's initial value)
    /// for the codes the behaviour never visits.
    pub q: Vec<f64>,
    /// Per state code: the behaviour's expected visits per episode
    /// (Σ_{t<T} P(codeₜ = o)), i.e. the weight of the code's updates.
    pub weight: Vec<f64>,
    /// The greedy policy of `q` (lowest action index among ties).
    pub greedy: Policy,
    /// Per state code, the greedy actions of `q` (ties within 10⁻¹⁰).
    pub ties: Greedy,
    /// The exact value of the greedy policy (as [`Model::evaluate`]).
    pub value: Value,
    /// Per state code: the greedy policy's expected visits per episode.
    pub visits: Vec<f64>,
    /// Value-iteration sweeps the fixed point took.
    pub sweeps: usize,
    /// For Monte Carlo only: the spread of the returns it averages.
    pub spread: Option<Spread>,
}

/// The returns a Monte-Carlo learner averages, per state code × action,
/// under the behaviour that made the fixed point: how many it collects per
/// episode and how far they scatter (exact, from the chain).
#[derive(Clone, Debug)]
pub struct Spread {
    /// The standard deviation of one return G = r + γ G′ after taking a in
    /// code o (over the chain states behind o, weighted by d, the lights'
    /// flips and the behaviour's own choices).
    pub sd: Vec<f64>,
    /// The behaviour's expected tries of a in o per episode, W(o) μ(a | o).
    pub tries: Vec<f64>,
}

impl TdQ {
    /// Q(o, a).
    pub fn get(&self, code: usize, a: usize) -> f64 {
        self.q[code * A + a]
    }

    /// The best action of `code` other than its greedy one, and how far the
    /// greedy action leads it (≥ 0).
    pub fn runner_up(&self, code: usize) -> (usize, f64) {
        let g = self.greedy[code] as usize;
        let (mut best, mut at) = (f64::NEG_INFINITY, 0);
        for a in (0..A).filter(|&a| a != g) {
            if self.get(code, a) > best {
                best = self.get(code, a);
                at = a;
            }
        }
        (at, self.get(code, g) - best)
    }

    /// Monte Carlo only: the episodes after which the greedy action's lead
    /// over the runner-up at `code` exceeds twice the standard error of the
    /// difference of their two means (issue 12's "decided"), if each return
    /// were an independent sample: 4 (sd_g²/n_g + sd_r²/n_r) / margin², with
    /// n the tries per episode. Returns within an episode are correlated,
    /// so this is an optimistic estimate. `None` at a tie or for other learners.
    pub fn episodes_to_decide(&self, code: usize) -> Option<f64> {
        let s = self.spread.as_ref()?;
        let (r, margin) = self.runner_up(code);
        let g = self.greedy[code] as usize;
        let var = |a: usize| s.sd[code * A + a].powi(2) / s.tries[code * A + a];
        (margin > TIE).then(|| 4.0 * (var(g) + var(r)) / (margin * margin))
    }
}

/// How the iteration Q → behaviour → d → Q ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TdEnd {
    /// The greedy actions the behaviour used came back: a fixed point.
    Converged,
    /// The greedy actions cycle with this period (> 1): no member of the
    /// cycle reproduces itself.
    Chatters(usize),
    /// Neither within the round limit.
    Unsettled,
}

/// The iteration of [`Model::td_fixed_point`].
#[derive(Clone, Debug)]
pub struct TdRun {
    /// Whose fixed point.
    pub learner: Learner,
    /// The exploration ε of the behaviour.
    pub epsilon: f64,
    pub end: TdEnd,
    /// Rounds computed (one visitation and one fixed point each).
    pub rounds: usize,
    /// The fixed point (one member) or the cycle's members, in order, or the
    /// last round when unsettled.
    pub cycle: Vec<TdQ>,
}

impl TdRun {
    /// The last round's result (the fixed point when converged).
    pub fn last(&self) -> &TdQ {
        // `td_fixed_point` always pushes at least one round.
        &self.cycle[self.cycle.len() - 1]
    }
}

/// The rest point of a chattering between two actions in one state code
/// ([`Model::td_mixed`]).
#[derive(Clone, Debug)]
pub struct TdMixed {
    /// The state code whose greedy action chatters.
    pub code: usize,
    /// The two actions (a₁ greedy in one behaviour of the cycle, a₂ in the other).
    pub a1: usize,
    pub a2: usize,
    /// The probability with which the behaviour's greedy mass goes to a₁ at the rest point.
    pub lambda: f64,
    /// The fixed point there: Q(code, a₁) = Q(code, a₂) to the bisection's precision.
    pub q: TdQ,
}

impl Model {
    /// The behaviour that is ε-greedy about `greedy`: μ(a | o) = ε/28 +
    /// (1 − ε)/k for the k greedy actions of o, ε/28 for the others.
    fn mu(greedy: u32, epsilon: f64) -> [f64; A] {
        let k = greedy.count_ones().max(1) as f64;
        let mut mu = [epsilon / A as f64; A];
        for (a, m) in mu.iter_mut().enumerate() {
            if greedy >> a & 1 == 1 {
                *m += (1.0 - epsilon) / k;
            }
        }
        mu
    }

    /// d(x) = Σ_{t<T} P(xₜ = x) over an episode from the start distribution,
    /// acting ε-greedily about `greedy`.
    pub fn behaviour_visitation(&self, greedy: &[u32], epsilon: f64) -> Vec<f64> {
        let mus: Vec<[f64; A]> = greedy.iter().map(|&g| Model::mu(g, epsilon)).collect();
        self.visitation(&mus)
    }

    /// d(x) = Σ_{t<T} P(xₜ = x) under the behaviour μ(a | o) = `mus[o][a]`.
    fn visitation(&self, mus: &[[f64; A]]) -> Vec<f64> {
        let n = self.n_states();
        let mut d = self.start();
        let mut next = vec![0.0; n];
        let mut total = vec![0.0; n];
        let mut m = self.buffers();
        let used = [true; glance_world::Attention::COUNT];
        for t in 0..self.steps {
            for (s, &w) in total.iter_mut().zip(&d) {
                *s += w;
            }
            if t + 1 == self.steps {
                break;
            }
            for mb in m.iter_mut() {
                mb.iter_mut().for_each(|v| *v = 0.0);
            }
            for (x, &w) in d.iter().enumerate() {
                if w == 0.0 {
                    continue;
                }
                let mu = &mus[self.code(x)];
                for (a, &p) in mu.iter().enumerate() {
                    if p > 0.0 {
                        let (_, to, b, _) = self.outcome(x, a);
                        m[b][to] += w * p;
                    }
                }
            }
            self.arrive(&mut m, &used, &mut next);
            std::mem::swap(&mut d, &mut next);
        }
        total
    }

    /// The Q-learning fixed point for the visitation `d` of a behaviour that
    /// tries every action: value iteration of the averaged Bellman optimality
    /// map from `warm` (any start gives the same fixed point). Returns Q, the
    /// per-code weights Σ_{x of code o} d(x), and the sweeps taken.
    pub fn td_q(&self, d: &[f64], warm: &[f64]) -> (Vec<f64>, Vec<f64>, usize) {
        self.fixed_q(Learner::Q, &[], d, warm)
    }

    /// [`Model::td_q`] for `learner` under the behaviour μ(a | o) =
    /// `mus[o][a]` (not read by Q-learning) whose visitation is `d`. For
    /// Monte Carlo the sweeps are those of the policy evaluation, and `warm`
    /// is not needed (there is nothing to iterate on Q).
    fn fixed_q(
        &self,
        learner: Learner,
        mus: &[[f64; A]],
        d: &[f64],
        warm: &[f64],
    ) -> (Vec<f64>, Vec<f64>, usize) {
        let n = self.n_states();
        let mut weight = vec![0.0; state::N_STATES];
        for (x, &w) in d.iter().enumerate() {
            weight[self.code(x)] += w;
        }
        // The expected reward part is fixed: R̄(o, a) = Σ d(x) r(x, a) / W(o).
        let mut rbar = vec![0.0; state::N_STATES * A];
        self.visit_sums(d, &mut rbar, |x, a| self.outcome(x, a).0);
        let mut q: Vec<f64> = warm.to_vec();
        for o in 0..state::N_STATES {
            let row = &mut q[o * A..][..A];
            if weight[o] > 0.0 {
                rbar[o * A..][..A].iter_mut().for_each(|r| *r /= weight[o]);
            } else {
                row.iter_mut().for_each(|v| *v = 0.0);
            }
        }
        let mut v = vec![0.0; n];
        let mut g = self.buffers();
        let mut acc = vec![0.0; state::N_STATES * A];
        let mut sweeps = 0;
        if learner == Learner::MonteCarlo {
            sweeps = self.behaviour_value(mus, &mut v, &mut g);
            // One pass of the map below with V^μ in place of the codes' values.
            self.next_values(d, &v, &mut g, &mut acc);
            for o in (0..state::N_STATES).filter(|&o| weight[o] > 0.0) {
                for a in 0..A {
                    let i = o * A + a;
                    q[i] = rbar[i] + self.gamma * acc[i] / weight[o];
                }
            }
            return (q, weight, sweeps);
        }
        while sweeps < MAX_SWEEPS {
            sweeps += 1;
            let best: Vec<f64> = match learner {
                Learner::Sarsa => q
                    .chunks_exact(A)
                    .zip(mus)
                    .map(|(row, mu)| row.iter().zip(mu).map(|(q, p)| q * p).sum())
                    .collect(),
                _ => q
                    .chunks_exact(A)
                    .map(|row| row.iter().copied().fold(f64::NEG_INFINITY, f64::max))
                    .collect(),
            };
            for (x, vx) in v.iter_mut().enumerate() {
                *vx = best[self.code(x)];
            }
            self.next_values(d, &v, &mut g, &mut acc);
            let (mut delta, mut scale) = (0.0f64, 1.0f64);
            for o in (0..state::N_STATES).filter(|&o| weight[o] > 0.0) {
                for a in 0..A {
                    let i = o * A + a;
                    let new = rbar[i] + self.gamma * acc[i] / weight[o];
                    delta = delta.max((new - q[i]).abs());
                    scale = scale.max(new.abs());
                    q[i] = new;
                }
            }
            if delta <= CONVERGED * scale {
                break;
            }
        }
        (q, weight, sweeps)
    }

    /// `acc[o·A + a]` = Σ_{x of code o} d(x) E[v(x′) | x, a]: the visit-weighted
    /// expected value after each action, from the chain values `v` (`g` is
    /// the backup's scratch).
    fn next_values(&self, d: &[f64], v: &[f64], g: &mut [Vec<f64>], acc: &mut [f64]) {
        self.backup(v, g);
        self.visit_sums(d, acc, |x, a| {
            let (_, to, b, _) = self.outcome(x, a);
            g[b][to]
        });
    }

    /// `acc[o·A + a]` = Σ_{x of code o} d(x) f(x, a), over the chain states
    /// the visitation `d` reaches, in chain order (`acc` is overwritten).
    fn visit_sums(&self, d: &[f64], acc: &mut [f64], f: impl Fn(usize, usize) -> f64) {
        acc.iter_mut().for_each(|s| *s = 0.0);
        for (x, &w) in d.iter().enumerate() {
            if w == 0.0 {
                continue;
            }
            let o = self.code(x);
            for a in 0..A {
                acc[o * A + a] += w * f(x, a);
            }
        }
    }

    /// V^μ(x) = Σ_a μ(a | o(x)) [r(x, a) + γ Σ_x′ P(x′ | x, a) V^μ(x′)] on
    /// the full chain, by iteration from `v` (overwritten) to 10⁻¹³
    /// (relative); `g` is scratch. Returns the sweeps taken.
    fn behaviour_value(&self, mus: &[[f64; A]], v: &mut [f64], g: &mut [Vec<f64>]) -> usize {
        let mut sweeps = 0;
        while sweeps < MAX_SWEEPS {
            sweeps += 1;
            self.backup(v, g);
            let (mut delta, mut scale) = (0.0f64, 1.0f64);
            for (x, vx) in v.iter_mut().enumerate() {
                let mu = &mus[self.code(x)];
                let mut new = 0.0;
                for (a, &p) in mu.iter().enumerate() {
                    if p > 0.0 {
                        let (r, to, b, _) = self.outcome(x, a);
                        new += p * (r + self.gamma * g[b][to]);
                    }
                }
                delta = delta.max((new - *vx).abs());
                scale = scale.max(new.abs());
                *vx = new;
            }
            if delta <= CONVERGED * scale {
                break;
            }
        }
        sweeps
    }

    /// The fixed point of Q-learning whose behaviour is ε-greedy about
    /// `greedy` (held fixed), with its greedy policy evaluated exactly.
    pub fn td_under(&self, greedy: &[u32], epsilon: f64, warm: Option<&[f64]>) -> TdQ {
        self.td_under_with(Learner::Q, greedy, epsilon, warm)
    }

    /// [`Model::td_under`] for `learner`.
    pub fn td_under_with(
        &self,
        learner: Learner,
        greedy: &[u32],
        epsilon: f64,
        warm: Option<&[f64]>,
    ) -> TdQ {
        let mus: Vec<[f64; A]> = greedy.iter().map(|&g| Model::mu(g, epsilon)).collect();
        self.td_under_mu(learner, &mus, warm)
    }

    /// [`Model::td_under_with`] for any behaviour μ(a | o) = `mus[o][a]` that tries every action.
    fn td_under_mu(&self, learner: Learner, mus: &[[f64; A]], warm: Option<&[f64]>) -> TdQ {
        let d = self.visitation(mus);
        let zero = vec![0.0; state::N_STATES * A];
        let (q, weight, sweeps) = self.fixed_q(learner, mus, &d, warm.unwrap_or(&zero));
        let mut ties = vec![ALL; state::N_STATES];
        let mut policy: Policy = vec![0; state::N_STATES];
        for o in (0..state::N_STATES).filter(|&o| weight[o] > 0.0) {
            let row = &q[o * A..][..A];
            let max = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let tol = TIE * max.abs().max(1.0);
            let mut set = 0u32;
            for (a, &v) in row.iter().enumerate() {
                if v >= max - tol {
                    set |= 1 << a;
                }
            }
            ties[o] = set;
            policy[o] = set.trailing_zeros() as u8;
        }
        let spread = (learner == Learner::MonteCarlo).then(|| self.spread(mus, &d, &q, &weight));
        let Forward { value, visits, .. } = self.forward(&policy);
        TdQ {
            q,
            weight,
            greedy: policy,
            ties,
            value,
            visits,
            sweeps,
            spread,
        }
    }

    /// The spread of the Monte-Carlo returns behind `q` (the Monte-Carlo
    /// fixed point under μ = `mus` with visitation `d`): the second moment
    /// M(x) = E[G² | x] = Σ_a μ(a | o) [r² + 2γ r E V^μ(x′) + γ² E M(x′)] by
    /// iteration to 10⁻¹³ on the full chain, then per code and action
    /// Var G = Σ_x d(x) [r² + 2γ r E V^μ(x′) + γ² E M(x′)] / W(o) − Q(o, a)².
    fn spread(&self, mus: &[[f64; A]], d: &[f64], q: &[f64], weight: &[f64]) -> Spread {
        let n = self.n_states();
        let (mut v, mut m) = (vec![0.0; n], vec![0.0; n]);
        let (mut gv, mut gm) = (self.buffers(), self.buffers());
        self.behaviour_value(mus, &mut v, &mut gv);
        self.backup(&v, &mut gv);
        let g2 = self.gamma * self.gamma;
        for _ in 0..MAX_SWEEPS {
            self.backup(&m, &mut gm);
            let (mut delta, mut scale) = (0.0f64, 1.0f64);
            for (x, mx) in m.iter_mut().enumerate() {
                let mu = &mus[self.code(x)];
                let mut new = 0.0;
                for (a, &p) in mu.iter().enumerate() {
                    if p > 0.0 {
                        let (r, to, b, _) = self.outcome(x, a);
                        new += p * (r * r + 2.0 * self.gamma * r * gv[b][to] + g2 * gm[b][to]);
                    }
                }
                delta = delta.max((new - *mx).abs());
                scale = scale.max(new.abs());
                *mx = new;
            }
            if delta <= CONVERGED * scale {
                break;
            }
        }
        self.backup(&m, &mut gm);
        let mut second = vec![0.0; state::N_STATES * A];
        self.visit_sums(d, &mut second, |x, a| {
            let (r, to, b, _) = self.outcome(x, a);
            r * r + 2.0 * self.gamma * r * gv[b][to] + g2 * gm[b][to]
        });
        let mut sd = vec![0.0; state::N_STATES * A];
        let mut tries = vec![0.0; state::N_STATES * A];
        for o in (0..state::N_STATES).filter(|&o| weight[o] > 0.0) {
            for (a, &p) in mus[o].iter().enumerate() {
                let i = o * A + a;
                sd[i] = (second[i] / weight[o] - q[i] * q[i]).max(0.0).sqrt();
                tries[i] = weight[o] * p;
            }
        }
        Spread { sd, tries }
    }

    /// Iterate Q → ε-greedy behaviour → visitation → Q from the behaviour
    /// `start` (greedy action sets per code), for at most `max_rounds`
    /// rounds: a fixed point when the greedy action sets that made a round's
    /// behaviour come back from its Q; chattering when an earlier round's come back.
    pub fn td_fixed_point(&self, start: &[u32], epsilon: f64, max_rounds: usize) -> TdRun {
        self.td_fixed_point_with(Learner::Q, start, epsilon, max_rounds)
    }

    /// [`Model::td_fixed_point`] for `learner`.
    pub fn td_fixed_point_with(
        &self,
        learner: Learner,
        start: &[u32],
        epsilon: f64,
        max_rounds: usize,
    ) -> TdRun {
        let mut behaviours: Vec<Greedy> = vec![start.to_vec()];
        let mut results: Vec<TdQ> = Vec::new();
        let mut end = TdEnd::Unsettled;
        let mut from = 0;
        for k in 0..max_rounds.max(1) {
            let warm = results.last().map(|r| r.q.as_slice());
            let r = self.td_under_with(learner, &behaviours[k], epsilon, warm);
            let next = r.ties.clone();
            if k == 0 {
                // The actions of codes no behaviour reaches change nothing:
                // compare behaviours on the codes that occur.
                for (o, b) in behaviours[0].iter_mut().enumerate() {
                    if r.weight[o] == 0.0 {
                        *b = ALL;
                    }
                }
            }
            results.push(r);
            if let Some(j) = behaviours.iter().position(|b| *b == next) {
                end = if j == k {
                    TdEnd::Converged
                } else {
                    TdEnd::Chatters(k + 1 - j)
                };
                from = j;
                break;
            }
            behaviours.push(next);
            from = k;
        }
        let rounds = results.len();
        TdRun {
            learner,
            epsilon,
            end,
            rounds,
            cycle: results.split_off(from.min(rounds - 1)),
        }
    }

    /// Where a chattering of period 2 comes to rest: when the cycle's two
    /// behaviours differ in one state code only, greedy about action a₁ there
    /// in one and a₂ in the other, the behaviour that gives the greedy mass
    /// 1 − ε to a₁ with probability λ and to a₂ with 1 − λ makes a fixed
    /// point at the λ where Q(o, a₁) = Q(o, a₂) (found by bisection, to
    /// 10⁻⁹; the two ends pull opposite ways, so there is one). `None` when
    /// the run did not chatter with period 2 in one code, or when the other
    /// codes' greedy actions do not hold at that λ.
    pub fn td_mixed(&self, run: &TdRun) -> Option<TdMixed> {
        let [m1, m2] = run.cycle.as_slice() else {
            return None;
        };
        // m1's greedy actions are the behaviour that made m2, and back.
        let (b1, b2) = (&m2.ties, &m1.ties);
        let differ: Vec<usize> = (0..state::N_STATES).filter(|&o| b1[o] != b2[o]).collect();
        let &[code] = differ.as_slice() else {
            return None;
        };
        if b1[code].count_ones() != 1 || b2[code].count_ones() != 1 {
            return None;
        }
        let (a1, a2) = (
            b1[code].trailing_zeros() as usize,
            b2[code].trailing_zeros() as usize,
        );
        let eps = run.epsilon;
        let at = |lambda: f64, warm: Option<&[f64]>| {
            let mut mus: Vec<[f64; A]> = b1.iter().map(|&g| Model::mu(g, eps)).collect();
            let mut mu = [eps / A as f64; A];
            mu[a1] += (1.0 - eps) * lambda;
            mu[a2] += (1.0 - eps) * (1.0 - lambda);
            mus[code] = mu;
            self.td_under_mu(run.learner, &mus, warm)
        };
        let gap = |q: &TdQ| q.get(code, a1) - q.get(code, a2);
        // λ = 1 is b1's behaviour, under which a₂ is greedy (gap < 0); λ = 0 is b2's.
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        let mut q = at(0.5, Some(&m1.q));
        while hi - lo > 1e-9 {
            let mid = 0.5 * (lo + hi);
            q = at(mid, Some(&q.q));
            if gap(&q) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let lambda = 0.5 * (lo + hi);
        let q = at(lambda, Some(&q.q));
        // Elsewhere the behaviour must still be greedy about its own Q.
        let holds = (0..state::N_STATES)
            .filter(|&o| o != code && q.weight[o] > 0.0)
            .all(|o| q.ties[o] == b1[o]);
        holds.then_some(TdMixed {
            code,
            a1,
            a2,
            lambda,
            q,
        })
    }

    /// The behaviour greedy about one action per code (a policy).
    pub fn greedy_of(policy: &[u8]) -> Greedy {
        policy.iter().map(|&a| 1u32 << a).collect()
    }

    /// The uniform behaviour (every action greedy).
    pub fn uniform() -> Greedy {
        vec![ALL; state::N_STATES]
    }
}
