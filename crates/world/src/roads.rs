//! Other road users (issue #15; SPEC §9 "Richer worlds"): cars that drive, turn,
//! obey lights except at a set rate, queue and re-spawn, and pedestrians on
//! crossing cells. They compete with the traffic light for the one attended
//! cell: what is on a cell is known only through attention ([`World::content`](crate::World::content)).
//!
//! Every rule, and why, is written down in `docs/road-users.md`. In short:
//! - A road cell off a junction has two **lanes**, one per direction of travel;
//!   a junction cell holds one road user at all. Both are **slots**: slot
//!   `2i + lane` of the `i`-th road cell in reading order (a junction uses lane 0).
//!   A road user's lane follows from its cell and heading: the lane of the
//!   neighbour it drives toward.
//! - A **car** makes the agent's own moves (`F`, `TR`, `TL`, with the same
//!   legality), one per step, after the agent's motor action and before the
//!   lights flip, in the fixed order of [`RoadUsers::cars`].
//! - A **pedestrian** holds both lanes of a crossing cell for [`PEDESTRIAN_STAY`] steps.
//!
//! A world without road users has no road-user tables at all: its step is the paper's,
//! after one branch, and draws the same random numbers as before road users existed.

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use crate::geom::{Heading, Location, Motor};
use crate::map::{Map, Pos, step};
use crate::tables::{Move, NO_LIGHT, NONE, PoseId, SignValue, geometric_wait};

/// A slot nobody holds.
pub const FREE: u8 = 0;
/// A slot a car holds.
pub const CAR: u8 = 1;
/// A slot a pedestrian holds (both lanes of its crossing).
pub const PEDESTRIAN: u8 = 2;

/// A car that has not moved for more than this many steps, for whatever
/// reason (a red light, a queue, the agent, a pedestrian), is removed and
/// re-spawned on a free lane, so that the network can never lock up. Thirty
/// steps is three times the mean red wait at the default `light_flip_p` = 0.1.
pub const CAR_PATIENCE: u16 = 30;

/// Steps a pedestrian stays on its crossing: it appears during one step and
/// leaves during the third step after it, so it is on the crossing in three
/// percepts and blocks three moves.
pub const PEDESTRIAN_STAY: u64 = 3;

/// Entries of a geometric sampler's table: waits beyond it (probability below
/// 2⁻⁴⁰, or beyond this many steps) are drawn again past its end.
const GEOMETRIC_TABLE: usize = 4096;

/// A car's decision at the red light ahead of it (see [`Car::red`]).
const UNDECIDED: u8 = 0;
const WAITS: u8 = 1;
const RUNS: u8 = 2;

/// How many tries a uniform draw of a free lane gets before a scan takes over.
const SPAWN_TRIES: usize = 64;

/// The road users of a world: how many cars, how often they run a red light,
/// and how often pedestrians step onto a free crossing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Traffic {
    /// Number of cars.
    pub cars: u32,
    /// Probability that a car whose next move enters against a red light runs it
    /// (drawn once per such move).
    pub car_red_run_p: f64,
    /// Probability per step that a pedestrian steps onto each free crossing cell.
    pub pedestrian_p: f64,
}

impl Traffic {
    /// The road users a map file asks for.
    pub fn of(map: &Map) -> Traffic {
        Traffic {
            cars: map.cars,
            car_red_run_p: map.car_red_run_p,
            pedestrian_p: map.pedestrian_p,
        }
    }

    /// Whether `map` can hold these road users.
    pub fn check(&self, map: &Map) -> Result<(), TrafficError> {
        for (key, value) in [
            ("car_red_run_p", self.car_red_run_p),
            ("pedestrian_p", self.pedestrian_p),
        ] {
            if !(0.0..=1.0).contains(&value) {
                return Err(TrafficError::Probability { key, value });
            }
        }
        let free = map.lane_count().saturating_sub(1);
        if self.cars as usize > free {
            return Err(TrafficError::TooManyCars {
                cars: self.cars,
                free,
                map: map.name.clone(),
            });
        }
        Ok(())
    }

    /// Whether these settings put any road user on `map`.
    pub fn any_on(&self, map: &Map) -> bool {
        self.cars > 0 || (self.pedestrian_p > 0.0 && !map.crossings().is_empty())
    }
}

/// Road users that a map cannot hold.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TrafficError {
    /// More cars than free lanes.
    #[error(
        "cars = {cars} is more than the {free} free lane(s) of map {map}; give fewer cars (each road cell off a junction has two lanes, one of them the agent's)"
    )]
    TooManyCars {
        /// Cars asked for.
        cars: u32,
        /// Lanes a car may start on, less the agent's.
        free: usize,
        /// The map's name.
        map: String,
    },
    /// A probability outside [0, 1].
    #[error("{key} = {value} is outside [0, 1]; give a probability between 0 and 1")]
    Probability {
        /// The setting.
        key: &'static str,
        /// Its value.
        value: f64,
    },
}

/// One car: its pose and what it is waiting for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Car {
    /// Its pose (cell and heading), like the agent's.
    pub pose: PoseId,
    /// The first step of its current wait: the step after it last moved, or
    /// the first step after it was placed. At step `t` it has waited
    /// `t + 1 − since` steps once that step is over without a move.
    pub since: u64,
    /// The step before which nothing can change for it: a car waiting at a
    /// red light sleeps until its light may flip or its patience runs out
    /// (the same outcome as looking at it every step, for less work).
    pub wake: u64,
    /// The move it has chosen and not made yet: 0 for none, else 1 + the motor
    /// index (`F`, `TR`, `TL`). A choice holds until the move is made.
    pub plan: u8,
    /// At a red light for its planned move: 0 undecided, 1 waits for green,
    /// 2 runs it. Drawn once per planned move that meets red.
    pub red: u8,
}

impl Car {
    /// A car that has just arrived in `pose` during step `t` (or was placed
    /// before step `t + 1`): no plan, no wait.
    #[inline(always)]
    fn fresh(pose: PoseId, t: u64) -> Car {
        Car {
            pose,
            since: t + 1,
            wake: 0,
            plan: 0,
            red: UNDECIDED,
        }
    }
}

/// The road users of one episode: part of [`WorldState`](crate::WorldState).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RoadUsers {
    /// The cars, in the order they move.
    #[serde(default)]
    pub cars: Vec<Car>,
    /// Per crossing ([`World::crossing_cells`](crate::World::crossing_cells)): the step during which its
    /// pedestrian leaves, or 0 when no pedestrian is on it.
    #[serde(default)]
    pub pedestrians: Vec<u64>,
    /// The crossings that have a pedestrian, in the order they leave (every
    /// pedestrian stays as long, so that is the order they came).
    #[serde(default)]
    pub leaving: std::collections::VecDeque<u32>,
    /// The step at which pedestrians next try to step onto crossings.
    #[serde(default)]
    pub next_pedestrian: u64,
    /// Per slot (a lane, or a junction cell): who holds it, [`FREE`], [`CAR`]
    /// or [`PEDESTRIAN`]. The agent is not marked here: its slot follows from
    /// its pose.
    #[serde(default)]
    pub slots: Vec<u8>,
}

/// The road users of a state (its `road_users` field), created empty if it
/// has none. It takes the one field, so that the rest of the state stays
/// readable beside it.
#[inline(always)]
pub(crate) fn users(road_users: &mut Option<Box<RoadUsers>>) -> &mut RoadUsers {
    road_users.get_or_insert_with(Default::default)
}

/// What is on a field-of-view cell, as the agent would see it when attending it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Content {
    /// Nothing the agent can read: a road with no road user, a building, a
    /// light facing away, or outside the grid.
    Nothing,
    /// A sign facing the agent, with its value (lights sit on buildings, so a
    /// sign and a road user are never on one cell).
    Sign(SignValue),
    /// A car, in either lane of the cell (the agent cannot tell which).
    Car,
    /// A pedestrian on a crossing.
    Pedestrian,
}

/// Waiting times of a Bernoulli(p) process, geometric on {1, 2, …}, drawn by
/// inverting a table of the distribution with one 64-bit random number: no
/// logarithm per draw, exact up to the table's 2⁻⁶⁴ steps, and the same on every
/// machine (the table is built with multiplications only).
#[derive(Clone, Debug)]
struct Geometric {
    p: f64,
    /// ln(1 − p), for the rare draw past the table.
    ln_keep: f64,
    /// `below[k − 1]` = 2⁶⁴ · P(W ≤ k).
    below: Vec<u64>,
    /// `guide[b]`: the first `k` with `below[k] > b · 2⁵⁶`, where a search for
    /// a number whose top byte is `b` starts (a guide table: one or two
    /// comparisons per draw on average).
    guide: Vec<u32>,
}

impl Geometric {
    fn new(p: f64) -> Geometric {
        let p = p.clamp(0.0, 1.0);
        let mut below = Vec::new();
        if p > 0.0 && p < 1.0 {
            let mut survive = 1.0;
            while below.len() < GEOMETRIC_TABLE && survive > 1e-12 {
                survive *= 1.0 - p;
                below.push(to_u64_fraction(1.0 - survive));
            }
        }
        Geometric {
            p,
            ln_keep: libm::log(1.0 - p),
            guide: guide(&below),
            below,
        }
    }

    /// One waiting time; `u64::MAX` when p = 0.
    #[inline(always)]
    fn sample<R: Rng>(&self, rng: &mut R) -> u64 {
        if self.p <= 0.0 {
            return u64::MAX;
        }
        if self.p >= 1.0 {
            return 1;
        }
        let k = invert(&self.below, &self.guide, rng.next_u64());
        if k < self.below.len() {
            k as u64 + 1
        } else {
            // Memoryless: past the table, a fresh wait from its end.
            (k as u64).saturating_add(geometric_wait(self.p, self.ln_keep, rng))
        }
    }
}

/// The guide table of a sorted table of thresholds (see [`Geometric::guide`]).
fn guide(below: &[u64]) -> Vec<u32> {
    (0..256u64)
        .map(|b| below.partition_point(|&x| x <= b << 56) as u32)
        .collect()
}

/// The number of thresholds of `below` at or under `r`: the inverse of the
/// distribution they tabulate, at `r`.
#[inline(always)]
fn invert(below: &[u64], guide: &[u32], r: u64) -> usize {
    let mut k = guide.get((r >> 56) as usize).copied().unwrap_or(0) as usize;
    while k < below.len() && below[k] <= r {
        k += 1;
    }
    k
}

/// A number drawn uniformly from `0..n` (`n > 0`), exactly (Lemire's
/// multiply-and-reject), from whole 64-bit draws.
#[inline(always)]
fn uniform<R: Rng>(n: u64, rng: &mut R) -> u64 {
    let mut m = rng.next_u64() as u128 * n as u128;
    if (m as u64) < n {
        let floor = n.wrapping_neg() % n;
        while (m as u64) < floor {
            m = rng.next_u64() as u128 * n as u128;
        }
    }
    (m >> 64) as u64
}

/// `x` in [0, 1] as a fraction of 2⁶⁴, saturating at the top.
fn to_u64_fraction(x: f64) -> u64 {
    let scaled = x * 18_446_744_073_709_551_616.0;
    if scaled >= 18_446_744_073_709_551_615.0 {
        u64::MAX
    } else {
        scaled as u64
    }
}

/// How pedestrians arrive: each crossing, independently, with probability p
/// each step. Drawn as one process: the steps at which any crossing has an
/// arrival are a Bernoulli process with q = 1 − (1 − p)ⁿ, and at such a step the
/// number K of crossings with one follows Binomial(n, p) given K ≥ 1, on a
/// uniform set of K crossings. That is the same distribution, at one draw per
/// arrival step instead of one per crossing.
#[derive(Clone, Debug)]
struct Arrivals {
    p: f64,
    n: usize,
    /// Steps between arrival steps.
    gaps: Geometric,
    /// `batch[k − 1]` = 2⁶⁴ · P(K ≤ k | K ≥ 1), for k < n.
    batch: Vec<u64>,
    /// Its guide table.
    batch_guide: Vec<u32>,
}

impl Arrivals {
    fn new(p: f64, n: usize) -> Arrivals {
        let p = if n == 0 { 0.0 } else { p.clamp(0.0, 1.0) };
        let mut batch = Vec::new();
        let mut q = 1.0;
        if p > 0.0 && p < 1.0 {
            let keep = 1.0 - p;
            let mut none = 1.0;
            for _ in 0..n {
                none *= keep;
            }
            q = 1.0 - none;
            // P(K = k) = C(n, k) pᵏ (1 − p)ⁿ⁻ᵏ, by the ratio of neighbours.
            let (mut pk, mut cum) = (none, 0.0);
            for k in 1..n {
                pk *= (n - k + 1) as f64 / k as f64 * (p / keep);
                cum += pk;
                batch.push(to_u64_fraction((cum / q).min(1.0)));
            }
        }
        Arrivals {
            p,
            n,
            gaps: Geometric::new(if p > 0.0 { q } else { 0.0 }),
            batch_guide: guide(&batch),
            batch,
        }
    }

    /// How many crossings have an arrival at an arrival step.
    #[inline]
    fn count<R: Rng>(&self, rng: &mut R) -> usize {
        if self.p >= 1.0 {
            return self.n;
        }
        1 + invert(&self.batch, &self.batch_guide, rng.next_u64())
    }
}

/// One move a road user can make from a pose, with everything a step asks of it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Hop {
    /// Landing pose, `u32::MAX` when the move is off the road.
    to: PoseId,
    /// The slot passed on the way (a turn's cell ahead), `NONE` for `F`.
    pass: u32,
    /// The slot landed on.
    land: u32,
    /// The signalised intersections (indices of [`WorldState::phase`](crate::WorldState::phase)) whose
    /// lights govern the entries of this move, `NONE`-padded...
    signals: [u32; 2],
    /// ...and the phase that is green for each.
    green: [u8; 2],
}

/// All that a road user in one pose needs, in one record (76 bytes), so that a
/// car's move reads one record and the records of a whole map stay in the
/// first-level cache: map `e` has a few hundred poses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Rec {
    /// The slot a road user in this pose holds.
    here: u32,
    /// When a car here has one way on, one cell, and no light to judge (the
    /// common case of driving along a road): the slot it lands on, else `NONE`.
    straight_land: u32,
    /// ...and the pose it lands in.
    straight_to: PoseId,
    /// The number of legal moves, then their motor indices.
    choices: [u8; 4],
    /// Per motor (`F`, `TR`, `TL`).
    hops: [Hop; 3],
}

/// The tables of the road users, precomputed when a world is compiled, so that
/// a step only looks things up.
#[derive(Clone, Debug)]
pub(crate) struct Roads {
    traffic: Traffic,
    /// Waiting times between the flips of a phase. A world with road users
    /// draws them from a table, a world without from `libm::log` as the paper
    /// maps always have (same distribution; the paper maps' results stay
    /// bit-identical, and a step on map `e` saves a logarithm per flip).
    light_gaps: Geometric,
    /// How pedestrians arrive at the crossings.
    arrivals: Arrivals,
    /// Per pose: the index of its record in `recs`, `NONE` for no pose.
    dense: Vec<u32>,
    /// Per valid pose, in pose order: its record.
    recs: Vec<Rec>,
    /// Per valid pose and field-of-view location: the first slot of the cell
    /// there (its lanes are that slot and the next), `NONE` off the road.
    view: Vec<[u32; 6]>,
    /// Per cell: the first slot of a road cell, `NONE` elsewhere.
    cell_slot: Vec<u32>,
    /// Per slot: the slot is a junction cell.
    junction: Vec<bool>,
    /// Every pose on a lane off a junction: where cars start.
    spawn: Vec<PoseId>,
    /// Per crossing: its first slot.
    crossings: Vec<u32>,
    crossing_cells: Vec<Pos>,
    n_slots: usize,
    height: i32,
    width: i32,
}

/// The parts of a state that cars read and write during a step, borrowed apart
/// from the list of cars they walk through.
struct Road<'a> {
    slots: &'a mut [u8],
    phase: &'a [u8],
    next_flip: &'a [u64],
    t: u64,
    agent: u32,
}

impl Road<'_> {
    /// Whether one of a move's lights shows red.
    #[inline(always)]
    fn red(&self, hop: &Hop) -> bool {
        (0..2).any(|j| {
            self.phase
                .get(hop.signals[j] as usize)
                .is_some_and(|&ph| ph != hop.green[j])
        })
    }

    /// The first step at which a move's lights may have changed.
    #[inline(always)]
    fn next_change(&self, hop: &Hop) -> u64 {
        (0..2)
            .filter_map(|j| self.next_flip.get(hop.signals[j] as usize))
            .map(|n| n.saturating_add(1))
            .min()
            .unwrap_or(u64::MAX)
    }

    #[inline(always)]
    fn free(&mut self, slot: u32) {
        if let Some(held) = self.slots.get_mut(slot as usize) {
            *held = FREE;
        }
    }
}

impl Roads {
    /// The tables for `traffic` on `map`, or `None` when it puts no road user there.
    pub(crate) fn build(
        map: &Map,
        traffic: Traffic,
        light_flip_p: f64,
        lights: &[(u32, u8)],
        valid: &[bool],
        moves: &[[Move; 3]],
    ) -> Option<Roads> {
        if !traffic.any_on(map) {
            return None;
        }
        let (h, w) = (map.height() as i32, map.width() as i32);
        let cell_of = |(r, c): Pos| (r * w + c) as usize;
        let mut cell_slot = vec![NONE; (h * w) as usize];
        let mut n_slots = 0usize;
        let mut junction = Vec::new();
        for p in map.roads() {
            cell_slot[cell_of(p)] = n_slots as u32;
            let j = map.is_intersection(p);
            junction.extend([j, j]);
            n_slots += 2;
        }
        // The slot of a road user on `cell` with heading `hd`: the junction's
        // one slot, or the lane of the neighbour it drives toward.
        let lane_slot = |cell: Pos, hd: Heading| -> u32 {
            let first = cell_slot[cell_of(cell)];
            if map.is_intersection(cell) {
                return first;
            }
            let ahead = step(cell, hd.forward(), 1);
            let back = hd.turned_right().turned_right();
            let exits: Vec<Heading> = Heading::ALL
                .into_iter()
                .filter(|d| map.is_road(step(cell, d.forward(), 1)))
                .collect();
            let exit = if map.is_road(ahead) {
                Some(hd)
            } else {
                exits.iter().copied().find(|d| *d != back)
            };
            match (exit, exits.get(1)) {
                (Some(e), Some(second)) if e == *second => first + 1,
                _ => first,
            }
        };
        let off = Hop {
            to: u32::MAX,
            pass: NONE,
            land: NONE,
            signals: [NONE; 2],
            green: [0; 2],
        };
        let mut dense = vec![NONE; valid.len()];
        let mut recs = Vec::new();
        let mut view = Vec::new();
        let mut spawn = Vec::new();
        for id in 0..valid.len() {
            if !valid[id] {
                continue;
            }
            let cell = (id as i32 / 4 / w, id as i32 / 4 % w);
            let hd = Heading::from_index(id % 4);
            let mut rec = Rec {
                here: lane_slot(cell, hd),
                straight_land: NONE,
                straight_to: u32::MAX,
                choices: [0; 4],
                hops: [off; 3],
            };
            if !map.is_intersection(cell) {
                spawn.push(id as PoseId);
            }
            for (k, m) in [Motor::F, Motor::TR, Motor::TL].into_iter().enumerate() {
                let mv = moves[id][k];
                let Some(landing) = map.landing(cell, hd, m) else {
                    continue;
                };
                if mv.to == u32::MAX {
                    continue;
                }
                let n = rec.choices[0] as usize;
                rec.choices[1 + n] = k as u8;
                rec.choices[0] += 1;
                let slots: Vec<u32> = landing
                    .entered
                    .iter()
                    .map(|&(p, d)| lane_slot(p, d))
                    .collect();
                let mut hop = Hop {
                    to: mv.to,
                    pass: if slots.len() > 1 { slots[0] } else { NONE },
                    land: slots[slots.len() - 1],
                    signals: [NONE; 2],
                    green: [0; 2],
                };
                for (j, &li) in mv.lights.iter().enumerate() {
                    if li == NO_LIGHT {
                        continue;
                    }
                    if let Some(&(signal, axis)) = lights.get(li as usize) {
                        hop.signals[j] = signal;
                        hop.green[j] = axis;
                    }
                }
                rec.hops[k] = hop;
            }
            let only = rec.hops[rec.choices[1] as usize];
            if rec.choices[0] == 1 && only.pass == NONE && only.signals == [NONE; 2] {
                rec.straight_land = only.land;
                rec.straight_to = only.to;
            }
            let (f, r) = (hd.forward(), hd.right());
            let mut seen = [NONE; 6];
            for loc in Location::ALL {
                let (a, b) = loc.offset();
                let p = step(step(cell, f, a), r, b);
                if map.is_road(p) {
                    seen[loc as usize] = cell_slot[cell_of(p)];
                }
            }
            dense[id] = recs.len() as u32;
            recs.push(rec);
            view.push(seen);
        }
        let crossing_cells = map.crossings().to_vec();
        let crossings: Vec<u32> = crossing_cells
            .iter()
            .map(|&p| cell_slot[cell_of(p)])
            .collect();
        let p = traffic.pedestrian_p.clamp(0.0, 1.0);
        Some(Roads {
            traffic: Traffic {
                cars: traffic.cars.min(spawn.len().saturating_sub(1) as u32),
                car_red_run_p: traffic.car_red_run_p.clamp(0.0, 1.0),
                pedestrian_p: p,
            },
            light_gaps: Geometric::new(light_flip_p),
            arrivals: Arrivals::new(p, crossings.len()),
            dense,
            recs,
            view,
            cell_slot,
            junction,
            spawn,
            crossings,
            crossing_cells,
            n_slots,
            height: h,
            width: w,
        })
    }

    /// The record of a pose, if it is one.
    #[inline(always)]
    fn rec(&self, pose: PoseId) -> Option<&Rec> {
        let d = *self.dense.get(pose as usize)?;
        self.recs.get(d as usize)
    }

    /// The slot of a pose, `NONE` if it is none.
    #[inline(always)]
    pub(crate) fn slot(&self, pose: PoseId) -> u32 {
        self.rec(pose).map_or(NONE, |r| r.here)
    }

    /// The road users these tables were built for (the car count bounded by the
    /// lanes, the rates clamped to [0, 1]).
    pub(crate) fn traffic(&self) -> Traffic {
        self.traffic
    }

    /// The crossing cells, in the order of [`RoadUsers::pedestrians`].
    pub(crate) fn crossing_cells(&self) -> &[Pos] {
        &self.crossing_cells
    }

    /// The road users of a state (its `road_users`), sized for this world
    /// first if they are not ([`Roads::repair`]).
    #[inline(always)]
    pub(crate) fn sized<'a>(
        &self,
        road_users: &'a mut Option<Box<RoadUsers>>,
    ) -> &'a mut RoadUsers {
        if !self.fits(road_users.as_deref()) {
            self.repair(road_users);
        }
        users(road_users)
    }

    /// The road user on the field-of-view cell `loc` of `pose`: a pedestrian,
    /// a car in either lane, or nothing (signs are the world's to read).
    #[inline]
    pub(crate) fn seen(&self, u: Option<&RoadUsers>, pose: PoseId, loc: Location) -> Content {
        let Some(&d) = self.dense.get(pose as usize) else {
            return Content::Nothing;
        };
        let s = self.view.get(d as usize).map_or(NONE, |v| v[loc as usize]);
        if s == NONE {
            return Content::Nothing;
        }
        user_in(u, s)
    }

    /// [`Roads::seen`] packed as the road-user state packs it: 0 nothing, 1 a
    /// car, 2 a pedestrian (the slot marks themselves), without an enum to match.
    #[inline(always)]
    pub(crate) fn seen_value(&self, u: Option<&RoadUsers>, pose: PoseId, loc: Location) -> u8 {
        let (Some(u), Some(&d)) = (u, self.dense.get(pose as usize)) else {
            return 0;
        };
        let s = self.view.get(d as usize).map_or(NONE, |v| v[loc as usize]) as usize;
        let lanes = u.slots.get(s..s.saturating_add(2)).unwrap_or(&[FREE, FREE]);
        let held = lanes[0].max(lanes[1]);
        if held <= PEDESTRIAN { held } else { 0 }
    }

    /// The road user on a cell: a pedestrian, a car in either lane, or nothing.
    pub(crate) fn user_at(&self, u: Option<&RoadUsers>, cell: Pos) -> Content {
        let (h, w) = (self.height, self.width);
        if cell.0 < 0 || cell.1 < 0 || cell.0 >= h || cell.1 >= w {
            return Content::Nothing;
        }
        let s = self.cell_slot[(cell.0 * w + cell.1) as usize];
        if s == NONE {
            return Content::Nothing;
        }
        user_in(u, s)
    }

    /// Add a car in `pose` at step `t`, the agent being in `agent_pose`; it
    /// moves after the cars already there. False when `pose` is none or its
    /// slot is held (by a road user or the agent).
    pub(crate) fn add_car(
        &self,
        road_users: &mut Option<Box<RoadUsers>>,
        agent_pose: PoseId,
        t: u64,
        pose: PoseId,
    ) -> bool {
        let u = self.sized(road_users);
        let s = self.slot(pose);
        if s == NONE {
            return false;
        }
        let agent = self.slot(agent_pose);
        if u.slots[s as usize] != FREE || agent == s {
            return false;
        }
        u.slots[s as usize] = CAR;
        u.cars.push(Car {
            since: t,
            ..Car::fresh(pose, t)
        });
        true
    }

    /// Put a pedestrian on the crossing at `cell` as if it had stepped on
    /// during step `t − 1`, the agent being in `agent_pose`. False when there
    /// is no crossing there or somebody is on it.
    pub(crate) fn add_pedestrian(
        &self,
        road_users: &mut Option<Box<RoadUsers>>,
        agent_pose: PoseId,
        t: u64,
        cell: Pos,
    ) -> bool {
        let u = self.sized(road_users);
        let Some(i) = self.crossing_cells.iter().position(|c| *c == cell) else {
            return false;
        };
        let s = self.crossings[i];
        let agent = self.slot(agent_pose);
        if u.slots[s as usize] != FREE
            || u.slots[s as usize + 1] != FREE
            || agent == s
            || agent == s + 1
        {
            return false;
        }
        u.pedestrians[i] = (t + PEDESTRIAN_STAY).saturating_sub(1).max(1);
        u.leaving.push_back(i as u32);
        u.slots[s as usize] = PEDESTRIAN;
        u.slots[s as usize + 1] = PEDESTRIAN;
        true
    }

    /// Whether the agent's move `motor` (not `N`) from `pose` would enter a
    /// slot a road user holds: the cell it passes or the one it lands on.
    #[inline(always)]
    pub(crate) fn blocks(&self, u: Option<&RoadUsers>, pose: PoseId, motor: Motor) -> bool {
        self.rec(pose).is_some_and(|rec| {
            let hop = &rec.hops[motor as usize];
            let slots = u.map_or(&[][..], |u| &u.slots);
            let held = |s: u32| slots.get(s as usize).is_some_and(|&h| h != FREE);
            (hop.pass != NONE && held(hop.pass)) || held(hop.land)
        })
    }

    /// The rest of a step after the agent's move (to `agent_pose`): the cars
    /// in order, the pedestrians, then the lights (`phase`, `next_flip` and the
    /// step count `t` of the state). True when a car ran a red light into the agent.
    #[inline(always)]
    pub(crate) fn step<R: Rng>(
        &self,
        u: &mut RoadUsers,
        phase: &mut [u8],
        next_flip: &mut [u64],
        t: &mut u64,
        agent_pose: PoseId,
        rng: &mut R,
    ) -> bool {
        let hit = self.move_cars(u, phase, next_flip, *t, agent_pose, rng);
        self.move_pedestrians(u, self.slot(agent_pose), *t, rng);
        self.flip_lights(phase, next_flip, t, rng);
        hit
    }

    /// No road user at all, with every table of the state sized for this world.
    pub(crate) fn empty(&self, u: &mut RoadUsers) {
        u.cars.clear();
        u.slots.clear();
        u.slots.resize(self.n_slots, FREE);
        u.pedestrians.clear();
        u.pedestrians.resize(self.crossings.len(), 0);
        u.leaving.clear();
        u.next_pedestrian = u64::MAX;
    }

    /// A fresh episode's road users: every car on a free lane drawn uniformly
    /// (never the agent's), no pedestrian, and each crossing's first arrival.
    /// `agent_pose` is the agent's pose.
    pub(crate) fn reset<R: Rng>(&self, u: &mut RoadUsers, agent_pose: PoseId, rng: &mut R) {
        self.empty(u);
        let agent = self.slot(agent_pose);
        for _ in 0..self.traffic.cars {
            if let Some(pose) = self.free_lane(&u.slots, agent, NONE, rng) {
                u.slots[self.slot(pose) as usize] = CAR;
                u.cars.push(Car {
                    since: 0,
                    ..Car::fresh(pose, 0)
                });
            }
        }
        u.next_pedestrian = self.arrivals.gaps.sample(rng) - 1;
    }

    /// A pose on a free lane drawn uniformly, never the agent's slot nor
    /// `avoid`; after [`SPAWN_TRIES`] misses, the first free one from a random
    /// place on (so that a crowded network still finds one); `None` if none is free.
    fn free_lane<R: Rng>(
        &self,
        slots: &[u8],
        agent: u32,
        avoid: u32,
        rng: &mut R,
    ) -> Option<PoseId> {
        if self.spawn.is_empty() {
            return None;
        }
        let free = |pose: PoseId| {
            let s = self.slot(pose);
            s != agent && s != avoid && slots.get(s as usize) == Some(&FREE)
        };
        for _ in 0..SPAWN_TRIES {
            let pose = self.spawn[uniform(self.spawn.len() as u64, rng) as usize];
            if free(pose) {
                return Some(pose);
            }
        }
        let start = uniform(self.spawn.len() as u64, rng) as usize;
        self.spawn[start..]
            .iter()
            .chain(&self.spawn[..start])
            .copied()
            .find(|&p| free(p))
    }

    /// Whether the state's tables (its `road_users`) are sized for this world
    /// (a state made for another world, or read from an old checkpoint, is not).
    #[inline(always)]
    pub(crate) fn fits(&self, road_users: Option<&RoadUsers>) -> bool {
        road_users.is_some_and(|u| {
            u.slots.len() == self.n_slots && u.pedestrians.len() == self.crossings.len()
        })
    }

    /// Size the state's tables for this world and mark its road users again,
    /// dropping any that stand where no road user can.
    #[cold]
    pub(crate) fn repair(&self, road_users: &mut Option<Box<RoadUsers>>) {
        let old = road_users.take().map(|b| *b).unwrap_or_default();
        let (cars, pedestrians) = (old.cars, old.pedestrians);
        let u = users(road_users);
        self.empty(u);
        u.next_pedestrian = old.next_pedestrian;
        for car in cars {
            let s = self.slot(car.pose);
            if s != NONE && u.slots[s as usize] == FREE {
                u.slots[s as usize] = CAR;
                u.cars.push(car);
            }
        }
        let mut present: Vec<(u64, u32)> = Vec::new();
        for i in 0..self.crossings.len() {
            let leaves = pedestrians.get(i).copied().unwrap_or(0);
            let s = self.crossings[i] as usize;
            if leaves != 0 && u.slots[s] == FREE && u.slots[s + 1] == FREE {
                u.pedestrians[i] = leaves;
                u.slots[s] = PEDESTRIAN;
                u.slots[s + 1] = PEDESTRIAN;
                present.push((leaves, i as u32));
            }
        }
        present.sort_unstable();
        u.leaving.extend(present.into_iter().map(|(_, i)| i));
    }

    /// Whether a car meeting red runs it: one draw, none when the rate is 0 or 1.
    #[inline]
    fn runs_red<R: Rng>(&self, rng: &mut R) -> bool {
        let p = self.traffic.car_red_run_p;
        if p <= 0.0 {
            false
        } else if p >= 1.0 {
            true
        } else {
            rng.random::<f64>() < p
        }
    }

    /// Every car in order makes its planned move if it may: the light is green
    /// (or it runs the red), and nobody holds a slot on its way. A car running
    /// a red light does not see the agent in a junction cell: driving into it
    /// is a collision (`true` is returned), and the car stops short.
    #[inline(always)]
    fn move_cars<R: Rng>(
        &self,
        u: &mut RoadUsers,
        phase: &[u8],
        next_flip: &[u64],
        t: u64,
        agent_pose: PoseId,
        rng: &mut R,
    ) -> bool {
        let mut hit = false;
        let agent = self.slot(agent_pose);
        let RoadUsers { cars, slots, .. } = u;
        let mut road = Road {
            slots: slots.as_mut_slice(),
            phase,
            next_flip,
            t,
            agent,
        };
        for car in cars.iter_mut() {
            if car.wake > t {
                continue;
            }
            let Some(rec) = self.rec(car.pose) else {
                continue;
            };
            // Along a road: one way on, no light.
            let land = rec.straight_land as usize;
            if let Some(&held) = road.slots.get(land) {
                if held == FREE && land as u32 != agent {
                    road.slots[land] = CAR;
                    road.free(rec.here);
                    car.pose = rec.straight_to;
                    car.since = t + 1;
                } else {
                    self.wait(&mut road, car, rec.here, rng);
                }
                continue;
            }
            hit |= self.move_car(&mut road, car, rec, rng);
        }
        hit
    }

    /// The general rules for one car, with its pose's record `rec`: its
    /// planned move (drawn among the legal ones when it has none), the light,
    /// and the slots on its way. True when it runs a red into the agent.
    #[inline(always)]
    fn move_car<R: Rng>(&self, road: &mut Road<'_>, car: &mut Car, rec: &Rec, rng: &mut R) -> bool {
        let k = if car.plan != 0 {
            car.plan - 1
        } else {
            match rec.choices[0] {
                0 => {
                    // No legal move: it waits to be re-spawned.
                    self.wait(road, car, rec.here, rng);
                    return false;
                }
                1 => rec.choices[1],
                n => rec.choices[1 + uniform(n as u64, rng) as usize],
            }
        };
        car.plan = k + 1;
        // A plan is a motor index below 3; the remainder (a division by a
        // constant) is taken only for a plan that is not, as before.
        let k = k as usize;
        let hop = &rec.hops[if k < 3 { k } else { k % 3 }];
        let red = road.red(hop);
        if red {
            if car.red == UNDECIDED {
                car.red = if self.runs_red(rng) { RUNS } else { WAITS };
            }
            if car.red == WAITS {
                // Nothing changes for it before its light may flip.
                car.wake = road.next_change(hop);
                self.wait(road, car, rec.here, rng);
                return false;
            }
        }
        let (mut blocked, mut hits) = (false, false);
        for s in [hop.pass, hop.land] {
            let Some(&held) = road.slots.get(s as usize) else {
                continue;
            };
            if held != FREE {
                blocked = true;
            } else if s == road.agent {
                if red && self.junction.get(s as usize) == Some(&true) {
                    hits = true;
                } else {
                    blocked = true;
                }
            }
        }
        if blocked || hits {
            if hits && !blocked {
                car.red = WAITS;
            }
            self.wait(road, car, rec.here, rng);
            return hits && !blocked;
        }
        road.free(rec.here);
        if let Some(held) = road.slots.get_mut(hop.land as usize) {
            *held = CAR;
        }
        *car = Car::fresh(hop.to, road.t);
        false
    }

    /// A car (in slot `here`) did not move this step: once it has waited more
    /// than [`CAR_PATIENCE`] steps it is re-spawned; else it sleeps until
    /// `car.wake`, at most until the step it would be re-spawned.
    #[inline(always)]
    fn wait<R: Rng>(&self, road: &mut Road<'_>, car: &mut Car, here: u32, rng: &mut R) {
        let give_up = car.since.saturating_add(CAR_PATIENCE as u64);
        if road.t >= give_up {
            // Off the road, then onto a free lane other than its own.
            road.free(here);
            let pose = self
                .free_lane(road.slots, road.agent, here, rng)
                .unwrap_or(car.pose);
            if let Some(held) = road.slots.get_mut(self.slot(pose) as usize) {
                *held = CAR;
            }
            *car = Car::fresh(pose, road.t);
        } else {
            car.wake = car.wake.min(give_up);
        }
    }

    /// The world's flip of the lights (each phase whose waiting time is up
    /// flips; then the step count goes on), with waiting times from the table
    /// sampler.
    #[inline(always)]
    fn flip_lights<R: Rng>(
        &self,
        phase: &mut [u8],
        next_flip: &mut [u64],
        step: &mut u64,
        rng: &mut R,
    ) {
        let t = *step;
        // By index over slices cut to one length: no bounds checks, and fewer
        // instructions per phase than a zip of two iterators compiles to.
        let n = next_flip.len().min(phase.len());
        let (next_flip, phase) = (&mut next_flip[..n], &mut phase[..n]);
        for i in 0..n {
            if next_flip[i] == t {
                phase[i] ^= 1;
                next_flip[i] = t.saturating_add(self.light_gaps.sample(rng));
            }
        }
        *step = t + 1;
    }

    /// Pedestrians leave when their stay is up; then, at an arrival step,
    /// each crossing drawn for an arrival gets a pedestrian if nobody (agent,
    /// car, pedestrian) is on it. A step with neither costs two comparisons.
    #[inline(always)]
    fn move_pedestrians<R: Rng>(&self, u: &mut RoadUsers, agent: u32, t: u64, rng: &mut R) {
        while let Some(&i) = u.leaving.front() {
            let Some(&leaves) = u.pedestrians.get(i as usize) else {
                u.leaving.pop_front();
                continue;
            };
            if leaves > t {
                break;
            }
            u.leaving.pop_front();
            let s = self.crossings[i as usize] as usize;
            u.pedestrians[i as usize] = 0;
            u.slots[s] = FREE;
            u.slots[s + 1] = FREE;
        }
        if t < u.next_pedestrian {
            return;
        }
        let n = self.crossings.len();
        let k = self.arrivals.count(rng);
        if k >= n {
            for i in 0..n {
                self.arrive(u, i, t, agent);
            }
        } else if k <= 4 {
            // A uniform set of k crossings, by rejecting repeats.
            let mut chosen = [usize::MAX; 4];
            for j in 0..k {
                let i = loop {
                    let i = uniform(n as u64, rng) as usize;
                    if !chosen[..j].contains(&i) {
                        break i;
                    }
                };
                chosen[j] = i;
                self.arrive(u, i, t, agent);
            }
        } else {
            // Selection sampling (Knuth's algorithm S): each crossing in turn,
            // with probability (still needed) / (still left).
            let mut needed = k;
            for i in 0..n {
                if (uniform((n - i) as u64, rng) as usize) < needed {
                    needed -= 1;
                    self.arrive(u, i, t, agent);
                }
            }
        }
        u.next_pedestrian = t.saturating_add(self.arrivals.gaps.sample(rng));
    }

    /// A pedestrian steps onto crossing `i` at step `t` if nobody is on it.
    #[inline(always)]
    fn arrive(&self, u: &mut RoadUsers, i: usize, t: u64, agent: u32) {
        let s = self.crossings[i];
        if u.pedestrians[i] == 0
            && u.slots[s as usize] == FREE
            && u.slots[s as usize + 1] == FREE
            && agent != s
            && agent != s + 1
        {
            u.pedestrians[i] = t + PEDESTRIAN_STAY;
            u.leaving.push_back(i as u32);
            u.slots[s as usize] = PEDESTRIAN;
            u.slots[s as usize + 1] = PEDESTRIAN;
        }
    }
}

/// Who holds the cell whose first slot is `first` (either lane of it).
#[inline]
fn user_in(u: Option<&RoadUsers>, first: u32) -> Content {
    let Some(u) = u else {
        return Content::Nothing;
    };
    let lane = |s: u32| u.slots.get(s as usize).copied().unwrap_or(FREE);
    match lane(first).max(lane(first + 1)) {
        PEDESTRIAN => Content::Pedestrian,
        CAR => Content::Car,
        _ => Content::Nothing,
    }
}
