//! An environment's whole state as bytes, for `pickle`, `copy.deepcopy` and
//! `cloudpickle`: serde and JSON as the checkpoints use, the configuration
//! (rebuilt into the same world and critic), and per environment the world's
//! random generator, its dynamic state and the look that filtered the last
//! percept, so that the copy perceives again what the original perceived and
//! continues identically.

use glance_core::action::Look;
use glance_core::config::Config;
use glance_core::perception::PerceptionState;
use glance_core::setup::Rng;
use glance_core::world::{World, WorldState};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use serde::{Deserialize, Serialize};

/// The format of the bytes; a copy made by another version is refused.
pub const VERSION: u32 = 1;

/// One environment mid-episode.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Lane {
    /// The world's random generator (starts, lights, road users).
    pub rng: Rng,
    /// The world's dynamic state.
    pub world: WorldState,
    /// The look that filtered the last percept (bits of `FL … R`).
    pub look: u8,
    /// The state perceived then (checked when restored).
    pub state: usize,
    /// Steps taken in the current episode.
    pub steps: u64,
    /// The next step resets (next-step autoreset).
    pub pending_reset: bool,
}

impl Lane {
    pub fn look(&self) -> Look {
        Look(self.look)
    }
}

/// The symbolic environments of a `Drive`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Drive {
    pub version: u32,
    pub kind: String,
    pub config: Config,
    /// The map as drawn when saved: a map file changed since is refused.
    pub map_text: String,
    pub autoreset: bool,
    /// The name in messages (`glance/Drive-v0`).
    pub what: String,
    pub lanes: Vec<Lane>,
}

/// A `DriveVisual`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Visual {
    pub version: u32,
    pub kind: String,
    pub config: Config,
    pub map_text: String,
    pub bottom_up: bool,
    pub train_images: usize,
    pub classifier_seed: u64,
    pub lane: Lane,
    /// What the perception carried before the last percept.
    pub before: PerceptionState,
}

/// The map as the check compares it.
pub fn map_text(world: &World) -> String {
    glance_core::mapview::render_text(world.map(), false)
}

/// `value` as bytes.
pub fn encode<T: Serialize>(value: &T) -> PyResult<Vec<u8>> {
    serde_json::to_vec(value).map_err(|e| {
        pyo3::exceptions::PyRuntimeError::new_err(format!(
            "internal error: the environment cannot be saved: {e}"
        ))
    })
}

/// Bytes as a saved `kind`, with its version checked.
pub fn decode<T: for<'de> Deserialize<'de>>(bytes: &[u8], kind: &str) -> PyResult<T> {
    #[derive(Deserialize)]
    struct Head {
        version: u32,
        kind: String,
    }
    let bad = |e: serde_json::Error| {
        PyValueError::new_err(format!("not a saved glance_rl {kind} environment: {e}"))
    };
    let head: Head = serde_json::from_slice(bytes).map_err(bad)?;
    if head.kind != kind {
        return Err(PyValueError::new_err(format!(
            "a saved {} environment, not a {kind} one",
            head.kind
        )));
    }
    if head.version != VERSION {
        return Err(PyValueError::new_err(format!(
            "a {kind} environment saved in format {} by another glance_rl; this one reads format {VERSION}",
            head.version
        )));
    }
    serde_json::from_slice(bytes).map_err(bad)
}

/// Whether a saved world state fits `world` (the map it was saved on), and
/// the map is still the one it was saved with.
pub fn check(world: &World, saved_map: &str, ws: &WorldState) -> PyResult<()> {
    if map_text(world) != saved_map {
        return Err(PyValueError::new_err(format!(
            "map {:?} is not the map the environment was saved on (has its file changed?)",
            world.map().name
        )));
    }
    let fresh = world.initial_state();
    let (pos, heading) = world.pose(ws.pose);
    let fits = world.pose_id(pos, heading) == Some(ws.pose)
        && ws.phase.len() == fresh.phase.len()
        && ws.next_flip.len() == fresh.next_flip.len()
        && ws.road_users.is_some() == fresh.road_users.is_some();
    if fits {
        Ok(())
    } else {
        Err(PyValueError::new_err(
            "the saved environment's world state does not fit its map",
        ))
    }
}
