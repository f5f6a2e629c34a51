//! Perception: sense → attend → recognise → state (Fig. 1, eqs. 2–3).
//!
//! A [`Perception`] turns the world as it is after a motor action, and the
//! attention chosen one step earlier, into the state the learner sees. The
//! episode loop and the learner know only the state index it returns, so a
//! pipeline that reads pixels plugs in here without touching either.

use glance_world::{Attention, World, WorldState};

use crate::state::{self, SignDigit};

/// A perception pipeline: the world's current percept, filtered by attention, as a state.
pub trait Perception {
    /// The number of distinct states this pipeline can return.
    fn n_states(&self) -> usize;
    /// The state the agent perceives now, having chosen `attention` at the previous step.
    fn perceive(&mut self, world: &World, ws: &WorldState, attention: Attention) -> usize;
    /// The state as a person reads it.
    fn format(&self, state: usize) -> String;
}

/// The paper's symbolic shortcut: the image is the six cells with their signs,
/// the attended area is the attended cell, the state its seven digits.
#[derive(Clone, Copy, Debug, Default)]
pub struct Symbolic;

impl Perception for Symbolic {
    fn n_states(&self) -> usize {
        state::N_STATES
    }

    #[inline]
    fn perceive(&mut self, world: &World, ws: &WorldState, attention: Attention) -> usize {
        let sign = match attention.0 {
            Some(loc) => SignDigit::of(world.sign(ws, loc)),
            None => SignDigit::None,
        };
        state::encode(world.occupancy(ws.pose), sign)
    }

    fn format(&self, s: usize) -> String {
        state::format(s)
    }
}
