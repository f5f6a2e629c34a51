//! The primitives that the world's tables ([`crate::World`]) and the road
//! users' tables ([`crate::roads`]) share: pose indices, the padding values of
//! their tables, a sign's value, one precomputed move, what a step did, and the
//! geometric waiting times of the lights. The lowest layer of the crate's
//! modules beside `geom` and `map`: it knows neither the world nor the road users.

use rand::Rng;

/// No slot at this place (and, in wide tables, no light).
pub(crate) const NONE: u32 = u32::MAX;
/// No light at this place, in the per-pose tables: light indices are 16 bits
/// there, so that the tables of a paper map stay in the first-level cache
/// beside the Q-table (32-bit indices cost 7% of the training loop's speed on
/// map `c`); a map may hold at most [`crate::MAX_LIGHTS`] lights.
pub(crate) const NO_LIGHT: u16 = u16::MAX;
/// Index of a pose: `cell × 4 + heading`.
pub type PoseId = u32;

/// A value a sign can show. The traffic light is the first sign kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SignValue {
    Red,
    Green,
}

/// One precomputed move from a pose.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Move {
    /// Landing pose, or `u32::MAX` when the move is off-road.
    pub(crate) to: PoseId,
    /// Lights governing the entries of this move (at most two), `NO_LIGHT`-padded.
    pub(crate) lights: [u16; 2],
}

/// What one motor action did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StepOutcome {
    /// The move was illegal: the agent stayed where it was.
    pub off_road: bool,
    /// The move entered an intersection against a red light.
    pub red_light: bool,
    /// The move entered a signalised intersection through an approach with a light.
    pub signal_entry: bool,
    /// The agent collided with a road user: its move would have entered a lane
    /// or junction cell holding a car or a pedestrian (it stayed where it was,
    /// entering nothing), or a car running a red light drove into the junction
    /// cell it stands in. Always false on maps without road users.
    pub collision: bool,
}

/// Steps until the next event of a Bernoulli(p) process: geometric on {1, 2, …},
/// `u64::MAX` for p = 0. `ln_keep` is ln(1 − p). One random number per event,
/// none per step without one.
pub(crate) fn geometric_wait<R: Rng>(p: f64, ln_keep: f64, rng: &mut R) -> u64 {
    if p <= 0.0 {
        return u64::MAX;
    }
    if p >= 1.0 {
        return 1;
    }
    // u in (0, 1]: 53 random bits, never zero.
    let u = ((rng.next_u64() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64);
    let k = libm::floor(libm::log(u) / ln_keep);
    if k >= 1e18 { u64::MAX } else { k as u64 + 1 }
}
