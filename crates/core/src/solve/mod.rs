//! Ground truth (SPEC §9): the true model of a map solved exactly, by
//! dynamic programming on the chain the simulator runs, with no sampling.
//!
//! [`Model`] is the chain (pose × light phases × the sign digit perceived,
//! see [`model`]). On it:
//!
//! - [`Model::full_information`]: the best any agent could do that knew the
//!   pose, every light and the digit it perceives, and chose every step
//!   knowing the time left (backward induction over the episode's steps): an
//!   upper bound on every policy, memoryless or not. Under the traffic critic
//!   it never attends (it knows the lights), so it is the optimum on
//!   pose × phases with no attention cost.
//! - [`Model::evaluate`]: the exact value of a memoryless policy over the
//!   seven-digit state (state code → augmented action), run forward on the
//!   chain from the start distribution of [`glance_world::World::reset`].
//! - [`Model::improve`]: local search over memoryless policies, the agent's
//!   real, partially observable problem (finding its optimum is NP-hard in
//!   general): proposals from the policy's exact discounted occupancy and
//!   action values (a policy-iteration step per state code), each accepted
//!   only when the exact evaluation says it improves. Its result is a lower
//!   bound on the best memoryless value.
//! - [`solve`]: all three as `glance solve` reports them, with Table 2's
//!   attention and the best motors found for it.
//!
//! Every value is of an episode as SPEC §6 runs it: `episode_steps` steps
//! from a random start (a start cell, then a heading, uniformly; every phase
//! uniformly; the first percept's sign digit 9), the discounted return
//! Σ_{t<T} γᵗ rₜ and the reward per step (1/T) Σ_{t<T} rₜ, both expected.

pub mod model;
pub mod td;

use glance_world::{Action, Attention, Motor};
use serde::Serialize;

use glance_learn::QTable;

use crate::config::AttentionChoice;
use crate::critic::table2;
use crate::readout::paper_shaped;
use crate::setup::{Preset, Setup, SetupError};
use crate::state;

pub use model::{MAX_CHAIN_STATES, Model};

/// Why a map cannot be solved.
#[derive(Debug, thiserror::Error)]
pub enum SolveError {
    #[error(
        "map {map}: {poses} poses × 2^{signals} light phases × 3 sign digits is more than the {max} chain states the exact solver builds (it refuses maps beyond that, or with more than 20 signalised intersections); solve a map with fewer lights",
        max = MAX_CHAIN_STATES
    )]
    TooLarge {
        map: String,
        poses: usize,
        signals: usize,
    },
    #[error(
        "map {0} has road users (cars or pedestrians): the exact solver models only the paper's world of lights; solve a map without them"
    )]
    RoadUsers(String),
    #[error("{0}")]
    Model(String),
    #[error(
        "{0}: the exact solver solves the paper's problem (symbolic perception, one attended cell, attention chosen by the agent)"
    )]
    NotPaper(String),
    #[error(transparent)]
    Setup(#[from] SetupError),
}

/// What a policy earns in one evaluation episode, in expectation (exact).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Value {
    /// E[Σ_{t<T} γᵗ rₜ] from the start distribution.
    pub discounted: f64,
    /// E[(1/T) Σ_{t<T} rₜ]: the evaluation's average reward per step.
    pub reward_per_step: f64,
    /// Expected red lights run per episode.
    pub red_lights: f64,
    /// Expected off-road moves per episode.
    pub off_road: f64,
}

/// A memoryless policy: the action index of each of the 192 state codes.
pub type Policy = Vec<u8>;

/// A memoryless policy with its exact value.
#[derive(Clone, Debug, PartialEq)]
pub struct Found {
    pub policy: Policy,
    pub value: Value,
    /// Per state code: the expected number of steps of an episode spent in it
    /// (> 0: the code occurs; the actions of the others never matter).
    pub visits: Vec<f64>,
    /// The search checked every change of one code's action exactly and none
    /// improved; false when only the proposals were checked (large maps).
    pub exhaustive: bool,
}

impl Found {
    /// The state codes the policy meets, with their actions, by code.
    pub fn rules(&self) -> Vec<(String, Action)> {
        let mut out: Vec<(String, Action)> = (0..state::N_STATES)
            .filter(|&s| self.visits[s] > 0.0)
            .filter_map(|s| {
                Action::from_index(self.policy[s] as usize).map(|a| (state::format(s), a))
            })
            .collect();
        out.sort();
        out
    }
}

/// An evaluation with what the search needs besides the value.
struct Forward {
    value: Value,
    /// Σ_t γᵗ P(xₜ = x), per chain state.
    occupancy: Vec<f64>,
    /// Σ_t P(codeₜ = s), per state code.
    visits: Vec<f64>,
}

/// The attentions a search may give each state code.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Attentions<'a> {
    /// Any of the seven.
    Free,
    /// This one per state code (the motor alone is searched).
    Fixed(&'a [u8]),
}

impl Attentions<'_> {
    fn allows(&self, code: usize, a: usize) -> bool {
        match self {
            Attentions::Free => true,
            Attentions::Fixed(att) => att[code] as usize == a % Attention::COUNT,
        }
    }
}

/// The most exact evaluations × chain states × steps spent on the final
/// check of every single-code change (about ten seconds of one core).
const EXHAUSTIVE_BUDGET: f64 = 1.5e10;

impl Model {
    /// The chain of a run's setup: its map, critic, γ and episode length.
    pub fn of_setup(setup: &Setup) -> Result<Model, SolveError> {
        let c = &setup.config;
        if setup.world.has_road_users() {
            return Err(SolveError::RoadUsers(c.map.clone()));
        }
        if setup.preset() != Preset::Paper {
            return Err(SolveError::NotPaper(format!(
                "perception = \"{}\", attention_cells = {}",
                c.perception.name(),
                c.attention_cells
            )));
        }
        if c.attention != AttentionChoice::Learned {
            return Err(SolveError::NotPaper(format!(
                "attention = \"{}\" gives the agent its attention",
                c.attention
            )));
        }
        Model::new(
            &c.map,
            &setup.world,
            &setup.critic,
            c.gamma,
            c.episode_steps,
        )
    }

    /// The exact value of memoryless `policy` (192 action indices).
    pub fn evaluate(&self, policy: &[u8]) -> Value {
        self.forward(policy).value
    }

    /// Per state code, the expected steps of an episode `policy` spends in it.
    pub fn evaluate_visits(&self, policy: &[u8]) -> Vec<f64> {
        self.forward(policy).visits
    }

    /// Run `policy` forward over an episode.
    fn forward(&self, policy: &[u8]) -> Forward {
        let n = self.n_states();
        let mut d = self.start();
        let mut next = vec![0.0; n];
        let mut m = self.buffers();
        // The attentions whose buffers hold mass this step: the others need no flips.
        let mut hit = [false; Attention::COUNT];
        let mut occupancy = vec![0.0; n];
        let mut visits = vec![0.0; state::N_STATES];
        let mut v = Value::default();
        let mut g = 1.0;
        for t in 0..self.steps {
            for (b, mb) in m.iter_mut().enumerate() {
                if hit[b] {
                    mb.iter_mut().for_each(|x| *x = 0.0);
                }
            }
            hit = [false; Attention::COUNT];
            let (mut er, mut red, mut off) = (0.0, 0.0, 0.0);
            for x in 0..n {
                let w = d[x];
                if w == 0.0 {
                    continue;
                }
                occupancy[x] += g * w;
                let code = self.code(x);
                visits[code] += w;
                let (r, to, b, k) = self.outcome(x, policy[code] as usize);
                er += w * r;
                match k {
                    1 => red += w,
                    2 => off += w,
                    _ => {}
                }
                m[b][to] += w;
                hit[b] = true;
            }
            v.discounted += g * er;
            v.reward_per_step += er;
            v.red_lights += red;
            v.off_road += off;
            g *= self.gamma;
            if t + 1 < self.steps {
                self.arrive(&mut m, &hit, &mut next);
                std::mem::swap(&mut d, &mut next);
            }
        }
        v.reward_per_step /= self.steps as f64;
        Forward {
            value: v,
            occupancy,
            visits,
        }
    }

    /// The best value of an agent that perceives the whole chain state (pose,
    /// every phase, its digit) and knows the step: backward induction, ties
    /// toward the lowest action index. An upper bound on every policy.
    pub fn full_information(&self) -> Value {
        let n = self.n_states();
        let mut v = vec![0.0; n];
        let mut u = vec![0.0; n];
        let mut red = vec![0.0; n];
        let mut off = vec![0.0; n];
        let mut nv = v.clone();
        let mut nu = v.clone();
        let mut nred = v.clone();
        let mut noff = v.clone();
        let (mut gv, mut gu, mut gr, mut go) = (
            self.buffers(),
            self.buffers(),
            self.buffers(),
            self.buffers(),
        );
        for _ in 0..self.steps {
            self.backup(&v, &mut gv);
            self.backup(&u, &mut gu);
            self.backup(&red, &mut gr);
            self.backup(&off, &mut go);
            for x in 0..n {
                let mut best = (f64::NEG_INFINITY, 0usize, 0usize, 0usize, 0u8, 0.0);
                for a in 0..Action::COUNT {
                    let (r, to, b, k) = self.outcome(x, a);
                    let q = r + self.gamma * gv[b][to];
                    if q > best.0 {
                        best = (q, a, to, b, k, r);
                    }
                }
                let (q, _, to, b, k, r) = best;
                nv[x] = q;
                nu[x] = r + gu[b][to];
                nred[x] = f64::from(u8::from(k == 1)) + gr[b][to];
                noff[x] = f64::from(u8::from(k == 2)) + go[b][to];
            }
            std::mem::swap(&mut v, &mut nv);
            std::mem::swap(&mut u, &mut nu);
            std::mem::swap(&mut red, &mut nred);
            std::mem::swap(&mut off, &mut noff);
        }
        let d = self.start();
        let dot = |w: &[f64]| d.iter().zip(w).map(|(a, b)| a * b).sum::<f64>();
        Value {
            discounted: dot(&v),
            reward_per_step: dot(&u) / self.steps as f64,
            red_lights: dot(&red),
            off_road: dot(&off),
        }
    }

    /// Per state code and action: Σ_x occ(x) Q(x, a) over the chain states
    /// of that code, with Q the policy's action values (one step, then the
    /// policy, over the episode's horizon). The difference to the policy's own
    /// action is the first-order gain of switching the code.
    fn scores(&self, policy: &[u8], occupancy: &[f64]) -> Vec<f64> {
        let n = self.n_states();
        let mut v = vec![0.0; n];
        let mut nv = vec![0.0; n];
        let mut g = self.buffers();
        for _ in 0..self.steps {
            self.backup(&v, &mut g);
            for x in 0..n {
                let (r, to, b, _) = self.outcome(x, policy[self.code(x)] as usize);
                nv[x] = r + self.gamma * g[b][to];
            }
            std::mem::swap(&mut v, &mut nv);
        }
        // `g` backs up V with one step fewer to go: Q(x, a) = r + γ g[b][to].
        let mut scores = vec![0.0; state::N_STATES * Action::COUNT];
        for (x, &w) in occupancy.iter().enumerate() {
            if w == 0.0 {
                continue;
            }
            let code = self.code(x);
            for a in 0..Action::COUNT {
                let (r, to, b, _) = self.outcome(x, a);
                scores[code * Action::COUNT + a] += w * (r + self.gamma * g[b][to]);
            }
        }
        scores
    }

    /// Local search from `start`: repeatedly, the change the proposals rank
    /// first (all codes switched to their best-scored action at once, as in
    /// policy iteration, then each code's switch alone, best first) that
    /// exactly improves the discounted value is taken; on maps small enough,
    /// every remaining single-code change is also evaluated exactly before
    /// stopping. `attentions` restricts the actions.
    pub fn improve(&self, start: &[u8], attentions: Attentions<'_>) -> Found {
        let mut policy: Policy = start.to_vec();
        let mut cur = self.forward(&policy);
        let better = |new: &Value, old: &Value| {
            new.discounted > old.discounted + 1e-12 * old.discounted.abs().max(1.0)
        };
        let mut exhaustive;
        loop {
            let scores = self.scores(&policy, &cur.occupancy);
            let tol = 1e-12 * cur.value.discounted.abs().max(1.0);
            let mut cands: Vec<(f64, usize, usize)> = Vec::new();
            for code in (0..state::N_STATES).filter(|&c| cur.visits[c] > 0.0) {
                let own = scores[code * Action::COUNT + policy[code] as usize];
                for a in (0..Action::COUNT).filter(|&a| attentions.allows(code, a)) {
                    let gain = scores[code * Action::COUNT + a] - own;
                    if a != policy[code] as usize && gain > tol {
                        cands.push((gain, code, a));
                    }
                }
            }
            cands.sort_by(|x, y| y.0.total_cmp(&x.0).then((x.1, x.2).cmp(&(y.1, y.2))));
            let mut next: Option<(Policy, Forward)> = None;
            // All codes at once, each to its best-scored action.
            let mut seen = [false; state::N_STATES];
            let mut all = policy.clone();
            let mut switched = 0;
            for &(_, code, a) in &cands {
                if !seen[code] {
                    seen[code] = true;
                    all[code] = a as u8;
                    switched += 1;
                }
            }
            if switched > 1 {
                let f = self.forward(&all);
                if better(&f.value, &cur.value) {
                    next = Some((all, f));
                }
            }
            // One code at a time, best proposal first.
            if next.is_none() {
                for &(_, code, a) in &cands {
                    let mut p = policy.clone();
                    p[code] = a as u8;
                    let f = self.forward(&p);
                    if better(&f.value, &cur.value) {
                        next = Some((p, f));
                        break;
                    }
                }
            }
            // Every other single change, exactly, when affordable.
            let reached = cur.visits.iter().filter(|&&v| v > 0.0).count();
            exhaustive = (reached * Action::COUNT * self.n_states() * self.steps) as f64
                <= EXHAUSTIVE_BUDGET;
            if next.is_none() && exhaustive {
                'all: for code in (0..state::N_STATES).filter(|&c| cur.visits[c] > 0.0) {
                    for a in (0..Action::COUNT).filter(|&a| attentions.allows(code, a)) {
                        if a == policy[code] as usize
                            || cands.iter().any(|&(_, c, b)| (c, b) == (code, a))
                        {
                            continue;
                        }
                        let mut p = policy.clone();
                        p[code] = a as u8;
                        let f = self.forward(&p);
                        if better(&f.value, &cur.value) {
                            next = Some((p, f));
                            break 'all;
                        }
                    }
                }
            }
            match next {
                Some((p, f)) => {
                    policy = p;
                    cur = f;
                }
                None => break,
            }
        }
        Found {
            policy,
            value: cur.value,
            visits: cur.visits,
            exhaustive,
        }
    }
}

/// The greedy policy of a Q-table over the paper's states (lowest action
/// index on ties, as the evaluation acts); `None` for a table of another shape.
pub fn greedy_policy(q: &QTable) -> Option<Policy> {
    paper_shaped(q).then(|| (0..state::N_STATES).map(|s| q.greedy(s) as u8).collect())
}

/// The attention of Table 2 in each state code (`N` where no row names it).
pub fn table2_attention() -> Vec<u8> {
    let mut att = vec![Attention::NULL.index() as u8; state::N_STATES];
    for rule in table2() {
        att[rule.state] = rule.action.attention.index() as u8;
    }
    att
}

/// A policy giving every code the motor `F` and the attention `att[code]`.
fn forward_with(att: &[u8]) -> Policy {
    att.iter()
        .map(|&b| (Motor::F as usize * Attention::COUNT + b as usize) as u8)
        .collect()
}

/// What `glance solve` reports.
#[derive(Clone, Debug)]
pub struct Solution {
    /// Chain states (poses × 2^S × 3).
    pub chain_states: usize,
    pub full_information: Value,
    /// The best memoryless policy found (a lower bound on the optimum).
    pub memoryless: Found,
    /// Table 2's attention with the best motors found for it.
    pub table2: Found,
    /// Each start of the memoryless search, by name, with the value it reached.
    pub starts: Vec<(String, Value)>,
}

/// Solve a model: the full-information optimum, Table 2's attention with the
/// best motors, and the best memoryless policy from several starts (Table
/// 2's, never attending, always attending `FR`, each with its best motors;
/// the first best wins).
pub fn solve(model: &Model) -> Solution {
    let full_information = model.full_information();
    let t2 = table2_attention();
    let templates: [(&str, Vec<u8>); 3] = [
        ("table2", t2.clone()),
        (
            "never-attend",
            vec![Attention::NULL.index() as u8; state::N_STATES],
        ),
        (
            "always-FR",
            vec![Attention::parse("FR").map_or(0, Attention::index) as u8; state::N_STATES],
        ),
    ];
    let mut table2_found = None;
    let mut best: Option<Found> = None;
    let mut starts = Vec::new();
    for (name, att) in &templates {
        let motors = model.improve(&forward_with(att), Attentions::Fixed(att));
        let found = model.improve(&motors.policy, Attentions::Free);
        starts.push((name.to_string(), found.value));
        if best
            .as_ref()
            .is_none_or(|b| found.value.discounted > b.value.discounted)
        {
            best = Some(found);
        }
        if *name == "table2" {
            table2_found = Some(motors);
        }
    }
    let table2 =
        table2_found.unwrap_or_else(|| model.improve(&forward_with(&t2), Attentions::Fixed(&t2)));
    let memoryless = best.unwrap_or_else(|| table2.clone());
    Solution {
        chain_states: model.n_states(),
        full_information,
        memoryless,
        table2,
        starts,
    }
}

#[cfg(test)]
mod tests;
