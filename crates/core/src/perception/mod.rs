//! Perception: sense → attend → recognise → state (Fig. 1, eqs. 2–3).
//!
//! A [`Perception`] turns the world as it is after a motor action, and the
//! [`Look`] chosen one step earlier, into the state the learner sees. The
//! episode loop and the learner know only the state index it returns, so a
//! pipeline that reads pixels plugs in here without touching either.
//!
//! - [`Symbolic`]: the paper's shortcut, the seven-digit state;
//! - [`Signs`]: the bottleneck's k sign digits (and the oracle's six);
//! - [`road::RoadView`]: on maps with other road users, the attended cells and
//!   what is on each (car, pedestrian, light), for any sight;
//! - [`visual::Visual`]: rendered pixels through saliency, GIST and recognition.

pub mod road;
pub mod visual;

pub use road::RoadView;

use glance_world::{Location, World, WorldState};
use serde::{Deserialize, Serialize};

use crate::action::Look;
use crate::state::{self, SignDigit};

/// A perception pipeline: the world's current percept, filtered by attention, as a state.
pub trait Perception {
    /// The number of distinct states this pipeline can return.
    fn n_states(&self) -> usize;
    /// The state the agent perceives now, having chosen `look` at the previous step.
    fn perceive(&mut self, world: &World, ws: &WorldState, look: Look) -> usize;
    /// The state as a person reads it.
    fn format(&self, state: usize) -> String;
    /// Parse [`Perception::format`]; `None` for a code this pipeline cannot return.
    fn parse(&self, code: &str) -> Option<usize>;
    /// What the pipeline carries from one percept to the next (a checkpoint
    /// keeps it, so that a resumed run perceives what it would have).
    fn save(&self) -> PerceptionState {
        PerceptionState::Stateless
    }
    /// Continue from what [`Perception::save`] returned; the error says what does not fit.
    fn restore(&mut self, state: &PerceptionState) -> Result<(), String> {
        match state {
            PerceptionState::Stateless => Ok(()),
            other => Err(format!(
                "it holds the state of another perception ({other:?})"
            )),
        }
    }
}

/// The carried state of a perception pipeline, as a checkpoint stores it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PerceptionState {
    /// Symbolic pipelines carry nothing.
    #[default]
    Stateless,
    /// The visual pipeline: its frame generator and what attention did so far.
    Visual {
        frames: u64,
        stats: visual::AttentionStats,
    },
}

/// The paper's symbolic shortcut: the image is the six cells with their signs,
/// the attended area is the attended cell, the state its seven digits.
#[derive(Clone, Copy, Debug, Default)]
pub struct Symbolic;

impl Perception for Symbolic {
    fn n_states(&self) -> usize {
        state::N_STATES
    }

    #[inline(always)]
    fn perceive(&mut self, world: &World, ws: &WorldState, look: Look) -> usize {
        let sign = match look.first() {
            Some(loc) => SignDigit::of(world.sign(ws, loc)),
            None => SignDigit::None,
        };
        state::encode(world.occupancy(ws.pose), sign)
    }

    fn format(&self, s: usize) -> String {
        state::format(s)
    }

    fn parse(&self, code: &str) -> Option<usize> {
        state::parse(code)
    }
}

/// The bottleneck's symbolic state: the six occupancy digits, then the sign
/// digits of the attended cells in field-of-view order, padded with 9 to
/// `digits` digits (SPEC §9). With one digit it is the paper's [`Symbolic`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Signs {
    digits: usize,
}

impl Signs {
    /// States with `digits` sign digits (at most six).
    pub fn new(digits: usize) -> Signs {
        Signs {
            digits: digits.min(Location::ALL.len()),
        }
    }

    /// Sign digits per state.
    pub fn digits(&self) -> usize {
        self.digits
    }
}

impl Perception for Signs {
    /// 64 occupancy patterns × 3 ^ digits.
    fn n_states(&self) -> usize {
        64 * 3usize.pow(self.digits as u32)
    }

    /// The first attended cell's digit is the least significant, so that one
    /// digit gives the paper's index.
    #[inline]
    fn perceive(&mut self, world: &World, ws: &WorldState, look: Look) -> usize {
        let mut signs = 0usize;
        let mut place = 1usize;
        for loc in look.locations() {
            signs += place * SignDigit::of(world.sign(ws, loc)) as usize;
            place *= 3;
        }
        world.occupancy(ws.pose) as usize + 64 * signs
    }

    /// Six occupancy digits and `digits` sign digits, e.g. `101000` `29` for
    /// two digits (red at the first attended cell).
    fn format(&self, s: usize) -> String {
        let mut out = state::occupancy_digits((s % 64) as u8);
        let mut signs = s / 64;
        for _ in 0..self.digits {
            out.push(SignDigit::from_packed(signs % 3).digit());
            signs /= 3;
        }
        out
    }

    fn parse(&self, code: &str) -> Option<usize> {
        let b = code.as_bytes();
        if b.len() != 6 + self.digits {
            return None;
        }
        let occ = state::parse_occupancy(&b[..6])? as usize;
        let mut signs = 0usize;
        for &d in b[6..].iter().rev() {
            signs = signs * 3 + SignDigit::parse(d)? as usize;
        }
        Some(occ + 64 * signs)
    }
}
