//! The compiled world: a map turned into lookup tables for the step loop, and
//! the dynamic state that one episode changes (pose, light phases, and the other
//! road users of [`crate::roads`]).
//!
//! [`World`] never changes while an agent drives; [`WorldState`] holds all that
//! does, so a state can be cloned, snapshotted and restored.

use std::collections::HashMap;

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use crate::geom::{Heading, Location, Motor};
use crate::map::{Map, Pos, Tile, step};
use crate::roads::{Car, Content, RoadUsers, Roads, Traffic, TrafficError, users};
use crate::tables::{Move, NO_LIGHT, NONE, geometric_wait};
pub use crate::tables::{PoseId, SignValue, StepOutcome};

/// A traffic light: the signalised intersection it belongs to and the axis
/// (0 = N–S, 1 = E–W) of the approach it governs and faces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Light {
    signal: u32,
    axis: u8,
}

/// A map compiled into tables for fast stepping.
#[derive(Clone, Debug)]
pub struct World {
    map: Map,
    light_flip_p: f64,
    /// ln(1 − p), for geometric waiting times between flips.
    ln_keep: f64,
    valid: Vec<bool>,
    occupancy: Vec<u8>,
    signs: Vec<[u16; 6]>,
    moves: Vec<[Move; 3]>,
    lights: Vec<Light>,
    light_cells: Vec<Pos>,
    /// Light cell → index into `lights`.
    light_index: HashMap<Pos, u32>,
    signals: Vec<Pos>,
    starts: Vec<PoseId>,
    start_cells: Vec<Vec<PoseId>>,
    /// The tables of the other road users; `None` when the world has none, so
    /// that a step on the paper's maps costs one branch more than before.
    roads: Option<Box<Roads>>,
    /// [`World::with_hidden_radius`]: per pose id, the signalised
    /// intersections [`World::hidden_key`] reads; `None`: every one.
    hidden_near: Option<Vec<Vec<u32>>>,
}

/// The most light phases [`World::hidden_key`] packs beside a 24-bit pose.
pub const HIDDEN_KEY_LIGHTS: usize = 40;

/// All that changes while an agent drives: its pose, the light phases and the
/// step at which each phase next flips, and the other road users (none on a
/// world without any).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct WorldState {
    /// The agent's pose.
    pub pose: PoseId,
    /// Per signalised intersection: 0 when N–S is green, 1 when E–W is green.
    pub phase: Vec<u8>,
    /// Per signalised intersection: the step after which it next flips.
    pub next_flip: Vec<u64>,
    /// Steps taken so far in this episode.
    pub t: u64,
    /// The other road users (cars, pedestrians) on a world that has them,
    /// boxed so that the state of a paper map stays small to move and clone;
    /// absent from checkpoints written before they existed.
    #[serde(default)]
    pub road_users: Option<Box<RoadUsers>>,
}

impl WorldState {
    /// The memory one copy of this state takes, in bytes (itself and what it
    /// holds): what a recorded episode keeps per step.
    pub fn bytes(&self) -> usize {
        let users = self.road_users.as_ref().map_or(0, |u| {
            std::mem::size_of::<RoadUsers>()
                + u.cars.len() * std::mem::size_of::<Car>()
                + u.pedestrians.len() * 8
                + u.leaving.len() * 4
                + u.slots.len()
        });
        std::mem::size_of::<WorldState>() + self.phase.len() + self.next_flip.len() * 8 + users
    }
}

impl World {
    /// Compile a checked map. `light_flip_p` is the probability that each phase
    /// flips after each motor action. The road users are the map's own (its
    /// `cars`, `car_red_run_p` and `pedestrian_p`), which its checks accepted.
    pub fn new(map: Map, light_flip_p: f64) -> World {
        let traffic = Traffic::of(&map);
        World::compile(map, light_flip_p, traffic)
    }

    /// Compile a checked map with road users other than the map's own (a
    /// configuration or the command line may set them), refused when the map
    /// cannot hold them.
    pub fn with_traffic(
        map: Map,
        light_flip_p: f64,
        traffic: Traffic,
    ) -> Result<World, TrafficError> {
        traffic.check(&map)?;
        Ok(World::compile(map, light_flip_p, traffic))
    }

    /// Build every table. Linear in the map's size: lights are found through
    /// hash maps, never by scanning the list of lights.
    fn compile(map: Map, light_flip_p: f64, traffic: Traffic) -> World {
        let (h, w) = (map.height() as i32, map.width() as i32);
        let n_poses = (h * w * 4) as usize;
        let pose_id = |(r, c): Pos, hd: Heading| ((r * w + c) * 4 + hd as i32) as PoseId;
        let pose_of = |id: PoseId| -> (Pos, Heading) {
            let cell = id as i32 / 4;
            ((cell / w, cell % w), Heading::from_index(id as usize % 4))
        };

        // Signalised intersections and their lights.
        let mut signals: Vec<Pos> = Vec::new();
        let mut signal_index: HashMap<Pos, u32> = HashMap::new();
        let mut lights = Vec::new();
        let mut light_cells = Vec::new();
        let mut light_index: HashMap<Pos, u32> = HashMap::new();
        let mut governs: HashMap<(Pos, Heading), u32> = HashMap::new();
        for cell in map.lights() {
            if let Some(&(x, hd)) = map.governed_by(cell).first() {
                let signal = *signal_index.entry(x).or_insert_with(|| {
                    signals.push(x);
                    signals.len() as u32 - 1
                });
                let li = lights.len() as u32;
                governs.insert((x, hd), li);
                light_index.insert(cell, li);
                lights.push(Light {
                    signal,
                    axis: hd.axis(),
                });
                light_cells.push(cell);
            }
        }

        let mut valid = vec![false; n_poses];
        let mut occupancy = vec![0u8; n_poses];
        let mut signs = vec![[NO_LIGHT; 6]; n_poses];
        let off = Move {
            to: u32::MAX,
            lights: [NO_LIGHT; 2],
        };
        let mut moves = vec![[off; 3]; n_poses];
        for id in 0..n_poses as PoseId {
            let (pos, hd) = pose_of(id);
            if !map.is_road(pos) || !map.is_road(step(pos, hd.forward(), 1)) {
                continue;
            }
            valid[id as usize] = true;
            let (f, r) = (hd.forward(), hd.right());
            for loc in Location::ALL {
                let (a, b) = loc.offset();
                let cell = step(step(pos, f, a), r, b);
                if !map.is_road(cell) {
                    occupancy[id as usize] |= 1 << (5 - loc as u8);
                }
                if map.tile(cell) == Tile::Light
                    && let Some(&li) = light_index.get(&cell)
                    && lights[li as usize].axis == hd.axis()
                    && governs.get(&(step(cell, (-f.0 - r.0, -f.1 - r.1), 1), hd)) == Some(&li)
                {
                    signs[id as usize][loc as usize] = narrow(li);
                }
            }
            for (k, m) in [Motor::F, Motor::TR, Motor::TL].into_iter().enumerate() {
                if let Some(landing) = map.landing(pos, hd, m) {
                    let mut ls = [NO_LIGHT; 2];
                    for (j, entry) in landing.entered.iter().enumerate() {
                        if let Some(&li) = governs.get(entry) {
                            ls[j] = narrow(li);
                        }
                    }
                    moves[id as usize][k] = Move {
                        to: pose_id(landing.pose.0, landing.pose.1),
                        lights: ls,
                    };
                }
            }
        }
        let cells: Vec<Pos> = if map.starts().is_empty() {
            map.roads()
        } else {
            map.starts().to_vec()
        };
        let start_cells: Vec<Vec<PoseId>> = cells
            .iter()
            .map(|&p| {
                Heading::ALL
                    .iter()
                    .map(|&hd| pose_id(p, hd))
                    .filter(|id| valid[*id as usize])
                    .collect::<Vec<_>>()
            })
            .filter(|v| !v.is_empty())
            .collect();
        let starts = start_cells.iter().flatten().copied().collect();
        let p = light_flip_p.clamp(0.0, 1.0);
        let signal_of: Vec<(u32, u8)> = lights.iter().map(|l| (l.signal, l.axis)).collect();
        let roads = Roads::build(&map, traffic, p, &signal_of, &valid, &moves).map(Box::new);
        World {
            map,
            light_flip_p: p,
            ln_keep: libm::log(1.0 - p),
            valid,
            occupancy,
            signs,
            moves,
            lights,
            light_cells,
            light_index,
            signals,
            starts,
            start_cells,
            roads,
            hidden_near: None,
        }
    }

    /// This world with [`World::hidden_key`] reading only the signalised
    /// intersections within `radius` cells (Manhattan distance, centre to
    /// centre) of the agent's cell; `None`: every one (the default, exact).
    /// A light's phase forgets itself at a rate of 1 − 2p per step, so those
    /// far away say little about what the agent will meet.
    pub fn with_hidden_radius(mut self, radius: Option<u32>) -> World {
        self.hidden_near = radius.map(|r| {
            let cells = self.map.height() * self.map.width() * 4;
            (0..cells)
                .map(|id| {
                    let ((row, col), _) = self.pose(id as PoseId);
                    (0..self.signals.len() as u32)
                        .filter(|&i| {
                            let (sr, sc) = self.signals[i as usize];
                            (sr - row).unsigned_abs() + (sc - col).unsigned_abs() <= r
                        })
                        .collect()
                })
                .collect()
        });
        self
    }

    /// The map this world was compiled from.
    pub fn map(&self) -> &Map {
        &self.map
    }

    /// Probability that a phase flips after a motor action.
    pub fn light_flip_p(&self) -> f64 {
        self.light_flip_p
    }

    /// The signalised intersections, in the order of [`WorldState::phase`].
    pub fn signals(&self) -> &[Pos] {
        &self.signals
    }

    /// Every traffic light's cell.
    pub fn light_cells(&self) -> &[Pos] {
        &self.light_cells
    }

    /// Every pose an episode may start in.
    pub fn start_poses(&self) -> &[PoseId] {
        &self.starts
    }

    /// The pose id of (`pos`, `heading`), if that is a pose (road with road ahead).
    pub fn pose_id(&self, pos: Pos, heading: Heading) -> Option<PoseId> {
        let w = self.map.width() as i32;
        if !self.map.is_road(pos) {
            return None;
        }
        let id = ((pos.0 * w + pos.1) * 4 + heading as i32) as usize;
        self.valid[id].then_some(id as PoseId)
    }

    /// The cell and heading of a pose id.
    pub fn pose(&self, id: PoseId) -> (Pos, Heading) {
        let w = self.map.width() as i32;
        let cell = id as i32 / 4;
        ((cell / w, cell % w), Heading::from_index(id as usize % 4))
    }

    /// The occupancy of the six field-of-view cells of a pose, as six bits with
    /// `FL` the most significant (1 = occupied): the first six state digits.
    #[inline]
    pub fn occupancy(&self, pose: PoseId) -> u8 {
        self.occupancy[pose as usize]
    }

    /// The value of the sign at `loc` seen from the pose in `state`, if a light
    /// there faces the agent.
    #[inline]
    pub fn sign(&self, state: &WorldState, loc: Location) -> Option<SignValue> {
        let li = self.signs[state.pose as usize][loc as usize];
        (li != NO_LIGHT).then(|| self.light_value(state, li as u32))
    }

    #[inline]
    fn light_value(&self, state: &WorldState, li: u32) -> SignValue {
        let light = self.lights[li as usize];
        if state.phase[light.signal as usize] == light.axis {
            SignValue::Green
        } else {
            SignValue::Red
        }
    }

    /// The cell at field-of-view location `loc` of a pose.
    pub fn cell_at(&self, pose: PoseId, loc: Location) -> Pos {
        let (pos, hd) = self.pose(pose);
        let (a, b) = loc.offset();
        step(step(pos, hd.forward(), a), hd.right(), b)
    }

    /// A fresh episode: a start cell drawn uniformly, a heading drawn uniformly
    /// among those with road ahead, and every phase drawn at random.
    pub fn reset<R: Rng>(&self, rng: &mut R) -> WorldState {
        let mut state = WorldState {
            pose: 0,
            phase: Vec::with_capacity(self.signals.len()),
            next_flip: Vec::with_capacity(self.signals.len()),
            t: 0,
            road_users: None,
        };
        self.reset_into(&mut state, rng);
        state
    }

    /// [`World::reset`] into an existing state, reusing its buffers: the same
    /// random draws and the same state, without allocating every episode.
    pub fn reset_into<R: Rng>(&self, state: &mut WorldState, rng: &mut R) {
        let cell = &self.start_cells[rng.random_range(0..self.start_cells.len())];
        state.pose = cell[rng.random_range(0..cell.len())];
        state.phase.clear();
        state.next_flip.clear();
        state.t = 0;
        for _ in 0..self.signals.len() {
            state.phase.push(rng.random_range(0..2u8));
            let wait = self.flip_wait(rng);
            state.next_flip.push(wait - 1);
        }
        // Road users are drawn after everything the paper's maps draw, so that
        // a map without them consumes the same numbers as before they existed.
        match &self.roads {
            Some(roads) => roads.reset(users(&mut state.road_users), state.pose, rng),
            None => state.road_users = None,
        }
    }

    /// A state with the agent on the first start pose and every N–S light green,
    /// drawing no randomness (a placeholder until [`World::reset`]).
    /// A state with the agent on the first start pose and every N–S light green,
    /// and no road user, drawing no randomness (a placeholder until
    /// [`World::reset`]).
    pub fn initial_state(&self) -> WorldState {
        let mut state = WorldState {
            pose: self.starts[0],
            phase: vec![0; self.signals.len()],
            next_flip: vec![u64::MAX; self.signals.len()],
            t: 0,
            road_users: None,
        };
        if let Some(roads) = &self.roads {
            roads.empty(users(&mut state.road_users));
        }
        state
    }

    /// Place the agent at a pose (for tests and replays); the phases and the
    /// road users are kept (a road user on that lane stays: place the agent
    /// where there is none, or move road users with [`World::clear_road_users`]
    /// and [`World::add_car`]).
    pub fn place(&self, state: &mut WorldState, pose: PoseId) {
        state.pose = pose;
    }

    /// Apply one motor action, judging red lights against the current phases,
    /// then flip the phases (SPEC §3 timing). Returns what the move did.
    ///
    /// With road users (see [`crate::roads`] and `docs/road-users.md`), a move
    /// into a lane or junction cell that holds one is a collision instead; then
    /// the cars move in their fixed order and the pedestrians come and go, both
    /// judged against the same phases, before the phases flip.
    #[inline(always)]
    pub fn step<R: Rng>(&self, state: &mut WorldState, motor: Motor, rng: &mut R) -> StepOutcome {
        if let Some(roads) = &self.roads {
            return self.step_with_road_users(roads, state, motor, rng);
        }
        self.step_without_road_users(state, motor, rng)
    }

    /// [`World::step`] on a world without road users: the paper's step.
    #[inline(always)]
    fn step_without_road_users<R: Rng>(
        &self,
        state: &mut WorldState,
        motor: Motor,
        rng: &mut R,
    ) -> StepOutcome {
        let mut out = StepOutcome::default();
        if motor != Motor::N {
            let mv = self.moves[state.pose as usize][motor as usize];
            if mv.to == u32::MAX {
                out.off_road = true;
            } else {
                out.signal_entry = mv.lights[0] != NO_LIGHT || mv.lights[1] != NO_LIGHT;
                out.red_light = out.signal_entry
                    && mv.lights.iter().any(|&li| {
                        li != NO_LIGHT && self.light_value(state, li as u32) == SignValue::Red
                    });
                state.pose = mv.to;
            }
        }
        self.flip_lights(state, rng);
        out
    }

    /// Flip each phase whose waiting time is up: flips are independent per
    /// intersection with probability `p` per step, drawn as geometric waiting
    /// times so that a step with no flip costs no random draw.
    #[inline(always)]
    fn flip_lights<R: Rng>(&self, state: &mut WorldState, rng: &mut R) {
        let t = state.t;
        for i in 0..state.next_flip.len() {
            if state.next_flip[i] == t {
                state.phase[i] ^= 1;
                state.next_flip[i] = t.saturating_add(self.flip_wait(rng));
            }
        }
        state.t = t + 1;
    }

    /// Steps until the next flip: geometric on {1, 2, …} with parameter p.
    fn flip_wait<R: Rng>(&self, rng: &mut R) -> u64 {
        geometric_wait(self.light_flip_p, self.ln_keep, rng)
    }

    /// The value the light at `light` shows to the approach it governs, if there is a light there.
    pub fn light_value_at(&self, state: &WorldState, light: Pos) -> Option<SignValue> {
        let li = *self.light_index.get(&light)?;
        Some(self.light_value(state, li))
    }

    /// Set the phase of the intersection governing `light` so that it shows `value`
    /// to the approach it faces (for tests and demonstrations).
    pub fn set_light(&self, state: &mut WorldState, light: Pos, value: SignValue) -> bool {
        let Some(&li) = self.light_index.get(&light) else {
            return false;
        };
        let l = self.lights[li as usize];
        state.phase[l.signal as usize] = match value {
            SignValue::Green => l.axis,
            SignValue::Red => l.axis ^ 1,
        };
        // Cars asleep at a red light wake to look again.
        if let Some(users) = state.road_users.as_deref_mut() {
            users.cars.iter_mut().for_each(|c| c.wake = 0);
        }
        true
    }

    /// Whether [`World::hidden_key`] names every dynamic state of this world
    /// by a distinct number: no road users, at most [`HIDDEN_KEY_LIGHTS`]
    /// lights and every pose id below 2²⁴.
    pub fn hidden_key_fits(&self) -> bool {
        !self.has_road_users()
            && self.hidden_lights() <= HIDDEN_KEY_LIGHTS
            && self.map.height() * self.map.width() * 4 < 1 << 24
    }

    /// The most light phases [`World::hidden_key`] reads in any one pose.
    pub fn hidden_lights(&self) -> usize {
        match &self.hidden_near {
            None => self.signals.len(),
            Some(near) => near.iter().map(Vec::len).max().unwrap_or(0),
        }
    }

    /// The bit of [`World::hidden_key`] that holds the phase of signalised
    /// intersection `signal` (an index into [`World::signals`]) when the
    /// agent is in pose `pose`, if the key reads it there.
    #[inline]
    pub fn hidden_bit(&self, pose: PoseId, signal: usize) -> Option<u32> {
        let i = match &self.hidden_near {
            None => (signal < self.signals.len()).then_some(signal)?,
            Some(near) => near
                .get(pose as usize)?
                .iter()
                .position(|&j| j as usize == signal)?,
        };
        (i < HIDDEN_KEY_LIGHTS).then_some(24 + i as u32)
    }

    /// The world's dynamic state as one number, for learners given the state
    /// the agent does not perceive (an asymmetric critic): the pose in the low
    /// 24 bits, then the phase of each light read as one bit (every light, or
    /// those near the agent: [`World::with_hidden_radius`]). The flip times
    /// are left out: a light's wait is geometric, so what is left of it does
    /// not depend on how long it has waited. Distinct states (of the lights
    /// read) have distinct keys when [`World::hidden_key_fits`].
    #[inline]
    pub fn hidden_key(&self, state: &WorldState) -> u64 {
        let bit = |k: u64, (i, p): (usize, u8)| k | (u64::from(p & 1) << i);
        let lights = match &self.hidden_near {
            None => state
                .phase
                .iter()
                .copied()
                .take(HIDDEN_KEY_LIGHTS)
                .enumerate()
                .fold(0, bit),
            Some(near) => near
                .get(state.pose as usize)
                .map_or(&[][..], Vec::as_slice)
                .iter()
                .take(HIDDEN_KEY_LIGHTS)
                .map(|&j| state.phase.get(j as usize).copied().unwrap_or(0))
                .enumerate()
                .fold(0, bit),
        };
        u64::from(state.pose & 0xff_ffff) | lights << 24
    }

    /// Stop every light from flipping in this episode (for tests).
    pub fn freeze_lights(&self, state: &mut WorldState) {
        state.next_flip.iter_mut().for_each(|n| *n = u64::MAX);
        if let Some(users) = state.road_users.as_deref_mut() {
            users.cars.iter_mut().for_each(|c| c.wake = 0);
        }
    }
}

/// The other road users ([`crate::roads`]): what the agent and the renderers
/// see of them, the changes tests and demonstrations make, and the step with them.
impl World {
    /// Whether this world has road users at all (cars, or pedestrians that can
    /// appear): when it has none, every step and percept is the paper's.
    #[inline]
    pub fn has_road_users(&self) -> bool {
        self.roads.is_some()
    }

    /// The road users of this world (all zero when it has none).
    pub fn traffic(&self) -> Traffic {
        self.roads
            .as_ref()
            .map_or(Traffic::default(), |r| r.traffic())
    }

    /// What is on the field-of-view cell `loc` of the agent's pose, as the agent
    /// would see it when attending it: a sign facing it (with its value), a
    /// pedestrian, a car in either lane, or nothing. At most one of these can be
    /// there: signs are on buildings, and a pedestrian steps only onto a cell
    /// with nobody on it, which no car then enters.
    #[inline]
    pub fn content(&self, state: &WorldState, loc: Location) -> Content {
        if let Some(value) = self.sign(state, loc) {
            return Content::Sign(value);
        }
        let Some(roads) = &self.roads else {
            return Content::Nothing;
        };
        roads.seen(state.road_users.as_deref(), state.pose, loc)
    }

    /// [`World::content`] as one number, the way the state of a map with road
    /// users packs it: 0 nothing, 1 a red light or a car, 2 a green light or a
    /// pedestrian (a light is on a building and a road user on a road, so the
    /// occupancy digits tell which). The same answer as matching on
    /// [`World::content`], at a few loads and no branch on the kind of content.
    #[inline(always)]
    pub fn content_value(&self, state: &WorldState, loc: Location) -> u8 {
        let li = self.signs[state.pose as usize][loc as usize];
        if li != NO_LIGHT {
            let light = self.lights[li as usize];
            return 1 + (state.phase[light.signal as usize] == light.axis) as u8;
        }
        match &self.roads {
            Some(roads) => roads.seen_value(state.road_users.as_deref(), state.pose, loc),
            None => 0,
        }
    }

    /// The road user on a cell (for renderers): a pedestrian, a car in either
    /// lane, or nothing. Lights are not road users; see [`World::content`].
    pub fn road_user_at(&self, state: &WorldState, cell: Pos) -> Content {
        let Some(roads) = &self.roads else {
            return Content::Nothing;
        };
        roads.user_at(state.road_users.as_deref(), cell)
    }

    /// The slot (lane or junction cell) a road user in pose `pose` holds, if
    /// this world has road users and `pose` is a pose. Two road users never
    /// hold one slot.
    pub fn slot_of(&self, pose: PoseId) -> Option<u32> {
        let s = self.roads.as_ref()?.slot(pose);
        (s != NONE).then_some(s)
    }

    /// The crossing cells, in the order of [`RoadUsers::pedestrians`] (empty
    /// when the world has no road users).
    pub fn crossing_cells(&self) -> &[Pos] {
        self.roads.as_ref().map_or(&[], |r| r.crossing_cells())
    }

    /// Every car's cell and heading, in the order they move.
    pub fn car_poses<'a>(
        &'a self,
        state: &'a WorldState,
    ) -> impl Iterator<Item = (Pos, Heading)> + 'a {
        state
            .road_users
            .iter()
            .flat_map(|u| u.cars.iter())
            .map(|c: &Car| self.pose(c.pose))
    }

    /// Every cell a pedestrian stands on.
    pub fn pedestrian_cells<'a>(&'a self, state: &'a WorldState) -> impl Iterator<Item = Pos> + 'a {
        self.crossing_cells()
            .iter()
            .zip(state.road_users.iter().flat_map(|u| u.pedestrians.iter()))
            .filter(|(_, leaves)| **leaves != 0)
            .map(|(p, _)| *p)
    }

    /// Remove every car and pedestrian and stop pedestrians from arriving (for
    /// tests and demonstrations); a world without road users is left as it is.
    pub fn clear_road_users(&self, state: &mut WorldState) {
        if let Some(roads) = &self.roads {
            roads.empty(users(&mut state.road_users));
        }
    }

    /// Add a car in `pose` (for tests and demonstrations); it moves after the
    /// cars already there. False when the world has no road users, `pose` is
    /// none, or its slot is held (by a road user or the agent).
    pub fn add_car(&self, state: &mut WorldState, pose: PoseId) -> bool {
        let Some(roads) = &self.roads else {
            return false;
        };
        roads.add_car(&mut state.road_users, state.pose, state.t, pose)
    }

    /// Put a pedestrian on the crossing at `cell` as if it had stepped on
    /// during the last step (for tests and demonstrations): it is in this
    /// percept and the next [`PEDESTRIAN_STAY`] − 1, and blocks the next
    /// [`PEDESTRIAN_STAY`] moves. False when there is no crossing there or
    /// somebody is on it.
    ///
    /// [`PEDESTRIAN_STAY`]: crate::PEDESTRIAN_STAY
    pub fn add_pedestrian(&self, state: &mut WorldState, cell: Pos) -> bool {
        let Some(roads) = &self.roads else {
            return false;
        };
        roads.add_pedestrian(&mut state.road_users, state.pose, state.t, cell)
    }

    /// [`World::step`] on a world with road users: the agent's move (a
    /// collision if it enters a held slot), the cars in order, the pedestrians,
    /// then the lights. Not inlined, so that the paper's step, which branches
    /// around it, stays small.
    #[inline(never)]
    fn step_with_road_users<R: Rng>(
        &self,
        roads: &Roads,
        state: &mut WorldState,
        motor: Motor,
        rng: &mut R,
    ) -> StepOutcome {
        if !roads.fits(state.road_users.as_deref()) {
            roads.repair(&mut state.road_users);
        }
        let mut out = StepOutcome::default();
        if motor != Motor::N {
            let mv = self.moves[state.pose as usize][motor as usize];
            if mv.to == u32::MAX {
                out.off_road = true;
            } else if roads.blocks(state.road_users.as_deref(), state.pose, motor) {
                // Like an off-road move: the agent stays and enters nothing.
                out.collision = true;
            } else {
                out.signal_entry = mv.lights[0] != NO_LIGHT || mv.lights[1] != NO_LIGHT;
                out.red_light = out.signal_entry
                    && mv.lights.iter().any(|&li| {
                        li != NO_LIGHT && self.light_value(state, li as u32) == SignValue::Red
                    });
                state.pose = mv.to;
            }
        }
        out.collision |= roads.step(
            users(&mut state.road_users),
            &mut state.phase,
            &mut state.next_flip,
            &mut state.t,
            state.pose,
            rng,
        );
        out
    }
}

/// A light index in a per-pose table. A checked map has at most
/// [`crate::MAX_LIGHTS`] lights, so every index fits; one that did not would read
/// as no light rather than as another light.
fn narrow(li: u32) -> u16 {
    u16::try_from(li)
        .ok()
        .filter(|&l| l != NO_LIGHT)
        .unwrap_or(NO_LIGHT)
}
