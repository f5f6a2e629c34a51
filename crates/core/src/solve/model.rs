//! The true model of a map: the Markov chain the simulator runs, built from
//! the compiled world itself (its moves, lights and signs, stepped through
//! [`World::step`] with the flips held back), so that it cannot disagree with
//! the episode loop.
//!
//! A chain state is (pose, light phases, sign digit): the digit the agent
//! perceives now, which the attention chosen one step earlier fixed (SPEC §3
//! timing). Pose and digit give the seven-digit state code; pose and phases
//! give the world. One step of action (m, b) from (pose, phases, digit):
//! the move lands on pose′ and may run a red light judged against `phases`;
//! then each intersection's phase flips independently with `light_flip_p`;
//! then the digit′ is the sign at b seen from pose′ under the new phases.
//! The flips are applied one intersection at a time (a product of 2 × 2
//! mixes), never as one joint outcome of 2^S, so a step costs
//! O(poses × 2^S × S), not O(poses × 4^S).

use glance_world::{Action, Attention, Motor, PoseId, World};

use crate::action::PaperActions;
use crate::critic::{Critic, Payoff};
use crate::setup::stream;
use crate::state::{self, SignDigit};

use super::SolveError;

/// The number of sign digits a percept can carry (9, red, green).
pub(crate) const DIGITS: usize = 3;
/// The most chain states the solver builds (poses × 2^S × 3).
pub const MAX_CHAIN_STATES: usize = 3_000_000;

/// The reward kinds of a step: a legal move or stop, one that ran a red light, an off-road move.
const KINDS: usize = 3;

/// The chain of one map under one critic, discount and episode length.
#[derive(Clone, Debug)]
pub struct Model {
    /// The pose ids of the world, densely numbered.
    pub(crate) poses: Vec<PoseId>,
    /// 2^S joint phases of the S signalised intersections.
    pub(crate) phases: usize,
    pub(crate) signals: usize,
    pub(crate) flip_p: f64,
    pub(crate) gamma: f64,
    pub(crate) steps: usize,
    /// Per dense pose: its occupancy bits.
    occupancy: Vec<u8>,
    /// Per dense pose and motor (F, TR, TL, N): the dense pose it lands on.
    land: Vec<[u32; 4]>,
    /// Per (dense pose × 4 + motor) × phases + phase: the reward kind (0 plain, 1 red, 2 off-road).
    kind: Vec<u8>,
    /// Per (dense pose × 7 + attention) × phases + phase: the digit perceived (0 = 9, 1 red, 2 green).
    digit: Vec<u8>,
    /// Per state code × 28 actions × kind: the critic's reward (through [`Payoff`], as the loop pays it).
    reward: Vec<f64>,
    /// The start distribution over dense pose × phase (digit 9).
    start: Vec<f64>,
}

impl Model {
    /// The chain of `world` under `critic`, with discount `gamma` and episodes
    /// of `steps` steps. `name` names the map in errors.
    pub fn new(
        name: &str,
        world: &World,
        critic: &Critic,
        gamma: f64,
        steps: usize,
    ) -> Result<Model, SolveError> {
        if world.has_road_users() {
            return Err(SolveError::RoadUsers(name.to_string()));
        }
        let map = world.map();
        let mut poses = Vec::new();
        for r in 0..map.height() as i32 {
            for c in 0..map.width() as i32 {
                for h in glance_world::Heading::ALL {
                    if let Some(id) = world.pose_id((r, c), h) {
                        poses.push(id);
                    }
                }
            }
        }
        let signals = world.signals().len();
        let too_large = || SolveError::TooLarge {
            map: name.to_string(),
            poses: poses.len(),
            signals,
        };
        if signals > 20 {
            return Err(too_large());
        }
        let phases = 1usize << signals;
        let chain = poses
            .len()
            .checked_mul(phases * DIGITS)
            .ok_or_else(too_large)?;
        if chain > MAX_CHAIN_STATES || poses.is_empty() {
            return Err(too_large());
        }
        let max_id = poses.iter().copied().max().unwrap_or(0) as usize;
        let mut dense = vec![u32::MAX; max_id + 1];
        for (i, &id) in poses.iter().enumerate() {
            dense[id as usize] = i as u32;
        }
        let n = poses.len();
        let mut ws = world.initial_state();
        let mut unused = stream(0, 0);
        let mut land = vec![[0u32; 4]; n];
        let mut kind = vec![0u8; n * 4 * phases];
        let mut digit = vec![0u8; n * Attention::COUNT * phases];
        let occupancy: Vec<u8> = poses.iter().map(|&id| world.occupancy(id)).collect();
        for (i, &id) in poses.iter().enumerate() {
            for ph in 0..phases {
                set_phases(&mut ws.phase, ph);
                for (m, motor) in Motor::ALL.into_iter().enumerate() {
                    ws.pose = id;
                    // Flips held back: the chain applies them itself.
                    ws.next_flip.iter_mut().for_each(|f| *f = u64::MAX);
                    ws.t = 0;
                    let out = world.step(&mut ws, motor, &mut unused);
                    let to = dense.get(ws.pose as usize).copied().unwrap_or(u32::MAX);
                    if to == u32::MAX {
                        return Err(SolveError::Model(format!(
                            "map {name}: a move from pose {id} lands on {}, which is no pose",
                            ws.pose
                        )));
                    }
                    land[i][m] = to;
                    kind[(i * 4 + m) * phases + ph] = if out.off_road {
                        2
                    } else {
                        u8::from(out.red_light)
                    };
                }
                ws.pose = id;
                for b in 0..Attention::COUNT {
                    let d = match Attention::from_index(b).and_then(|a| a.0) {
                        Some(loc) => SignDigit::of(world.sign(&ws, loc)),
                        None => SignDigit::None,
                    };
                    digit[(i * Attention::COUNT + b) * phases + ph] = d as u8;
                }
            }
        }
        let payoff = Payoff::new(critic, &PaperActions, state::N_STATES);
        let mut reward = vec![0.0; state::N_STATES * Action::COUNT * KINDS];
        for s in 0..state::N_STATES {
            for a in 0..Action::COUNT {
                for (k, out) in outcomes().into_iter().enumerate() {
                    reward[(s * Action::COUNT + a) * KINDS + k] = payoff.reward(s, a, out);
                }
            }
        }
        // The start: a cell uniformly, then a heading uniformly among its poses
        // (World::reset_into), every phase uniformly.
        let mut start = vec![0.0; n * phases];
        let starts = world.start_poses();
        let mut cells: Vec<Vec<PoseId>> = Vec::new();
        for &id in starts {
            match cells.last_mut() {
                Some(cell) if cell[0] / 4 == id / 4 => cell.push(id),
                _ => cells.push(vec![id]),
            }
        }
        for cell in &cells {
            let w = 1.0 / (cells.len() * cell.len() * phases) as f64;
            for &id in cell {
                let i = dense[id as usize] as usize;
                for ph in 0..phases {
                    start[i * phases + ph] += w;
                }
            }
        }
        Ok(Model {
            poses,
            phases,
            signals,
            flip_p: world.light_flip_p(),
            gamma,
            steps,
            occupancy,
            land,
            kind,
            digit,
            reward,
            start,
        })
    }

    /// The number of chain states (poses × 2^S × 3).
    pub fn n_states(&self) -> usize {
        self.poses.len() * self.phases * DIGITS
    }

    /// The state code of chain state `x`.
    #[inline]
    pub(crate) fn code(&self, x: usize) -> usize {
        let dig = x % DIGITS;
        let pose = x / DIGITS / self.phases;
        state::encode(self.occupancy[pose], SignDigit::from_packed(dig))
    }

    /// Apply the light flips to `v` over dense pose × phase: each
    /// intersection in turn mixes the two phases of its bit.
    pub(crate) fn flip(&self, v: &mut [f64]) {
        let (p, keep) = (self.flip_p, 1.0 - self.flip_p);
        if p == 0.0 {
            return;
        }
        for s in 0..self.signals {
            let bit = 1 << s;
            for row in v.chunks_exact_mut(self.phases) {
                for ph in (0..self.phases).filter(|ph| ph & bit == 0) {
                    let (a, b) = (row[ph], row[ph | bit]);
                    row[ph] = keep * a + p * b;
                    row[ph | bit] = p * a + keep * b;
                }
            }
        }
    }

    /// For each attention b: the expectation over the flips of `v` at the
    /// digit b would show, g[b][pose′ × phases + phase] =
    /// Σ_{phase′} P(phase′ | phase) v(pose′, phase′, digit(pose′, b, phase′)).
    pub(crate) fn backup(&self, v: &[f64], g: &mut [Vec<f64>]) {
        let (n, ph) = (self.poses.len(), self.phases);
        for (b, gb) in g.iter_mut().enumerate() {
            for i in 0..n {
                let dig = &self.digit[(i * Attention::COUNT + b) * ph..][..ph];
                for p in 0..ph {
                    gb[i * ph + p] = v[(i * ph + p) * DIGITS + dig[p] as usize];
                }
            }
            self.flip(gb);
        }
    }

    /// For chain state `x` and action `a`: the reward and where the
    /// (pre-flip) mass goes, as (reward, index into pose × phase, attention, kind).
    #[inline]
    pub(crate) fn outcome(&self, x: usize, a: usize) -> (f64, usize, usize, u8) {
        let ph = (x / DIGITS) % self.phases;
        let pose = x / DIGITS / self.phases;
        let (m, b) = (a / Attention::COUNT, a % Attention::COUNT);
        let k = self.kind[(pose * 4 + m) * self.phases + ph];
        let r = self.reward[(self.code(x) * Action::COUNT + a) * KINDS + k as usize];
        let to = self.land[pose][m] as usize * self.phases + ph;
        (r, to, b, k)
    }

    /// The start distribution over chain states.
    pub(crate) fn start(&self) -> Vec<f64> {
        let mut d = vec![0.0; self.n_states()];
        for (i, &w) in self.start.iter().enumerate() {
            d[i * DIGITS] = w;
        }
        d
    }

    /// Spread pre-flip mass `m[b]` over pose × phase into chain states after
    /// the flips, each at the digit its attention shows: `d` is overwritten.
    pub(crate) fn arrive(&self, m: &mut [Vec<f64>], used: &[bool], d: &mut [f64]) {
        d.iter_mut().for_each(|v| *v = 0.0);
        let (n, ph) = (self.poses.len(), self.phases);
        for (b, mb) in m.iter_mut().enumerate() {
            if !used[b] {
                continue;
            }
            self.flip(mb);
            for i in 0..n {
                let dig = &self.digit[(i * Attention::COUNT + b) * ph..][..ph];
                for p in 0..ph {
                    d[(i * ph + p) * DIGITS + dig[p] as usize] += mb[i * ph + p];
                }
            }
        }
    }

    /// Pose × phase buffers, one per attention.
    pub(crate) fn buffers(&self) -> Vec<Vec<f64>> {
        vec![vec![0.0; self.poses.len() * self.phases]; Attention::COUNT]
    }
}

/// Write joint phase `ph` (bit i for intersection i) into a phase vector.
fn set_phases(phase: &mut [u8], ph: usize) {
    for (i, p) in phase.iter_mut().enumerate() {
        *p = (ph >> i & 1) as u8;
    }
}

/// A step that moved or stopped, one that ran a red light, one off-road.
fn outcomes() -> [glance_world::StepOutcome; KINDS] {
    use glance_world::StepOutcome;
    [
        StepOutcome::default(),
        StepOutcome {
            red_light: true,
            signal_entry: true,
            ..StepOutcome::default()
        },
        StepOutcome {
            off_road: true,
            ..StepOutcome::default()
        },
    ]
}

#[cfg(test)]
impl Model {
    /// A chain given by its tables (for tests): no lights (every digit 9);
    /// per pose, the occupancy bits that make its state code and where each
    /// motor (F, TR, TL, N) lands; the reward of every (state code, action);
    /// the start distribution over poses.
    pub(crate) fn by_hand(
        occupancy: Vec<u8>,
        land: Vec<[u32; 4]>,
        reward: impl Fn(usize, usize) -> f64,
        start: Vec<f64>,
        gamma: f64,
        steps: usize,
    ) -> Model {
        let n = occupancy.len();
        assert_eq!(land.len(), n);
        assert_eq!(start.len(), n);
        let mut table = vec![0.0; state::N_STATES * Action::COUNT * KINDS];
        for s in 0..state::N_STATES {
            for a in 0..Action::COUNT {
                for k in 0..KINDS {
                    table[(s * Action::COUNT + a) * KINDS + k] = reward(s, a);
                }
            }
        }
        Model {
            poses: (0..n as PoseId).collect(),
            phases: 1,
            signals: 0,
            flip_p: 0.0,
            gamma,
            steps,
            occupancy,
            land,
            kind: vec![0; n * 4],
            digit: vec![0; n * Attention::COUNT],
            reward: table,
            start,
        }
    }
}
