//! # glance-world: the driving world
//!
//! The first box of the paper's loop (Fig. 1): the **World** the agent drives in.
//! It knows maps, traffic lights, poses, motor actions and the six-cell field of
//! view, and the other road users of [`roads`] (cars, pedestrians) on maps that
//! have them; it knows nothing of learning, states or images. Perception (in the
//! `glance` crate) reads it, what is on a cell through [`World::content`]; the
//! learner never sees it.
//!
//! ```
//! use glance_world::{builtin, Heading, Location, Motor, World};
//! use rand::SeedableRng;
//!
//! let map = builtin("c").unwrap().unwrap();
//! let world = World::new(map, 0.1);
//! let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
//! let mut state = world.reset(&mut rng);
//! // Six occupancy bits of the field of view, FL most significant.
//! assert!(world.occupancy(state.pose) < 64);
//! let outcome = world.step(&mut state, Motor::N, &mut rng);
//! assert!(!outcome.off_road);
//! # let _ = (Heading::N, Location::FR);
//!
//! // Map `e` has cars and pedestrians; what is on a cell is seen by attending it.
//! let city = World::new(builtin("e").unwrap().unwrap(), 0.1);
//! assert!(city.has_road_users() && !world.has_road_users());
//! let mut state = city.reset(&mut rng);
//! let outcome = city.step(&mut state, Motor::F, &mut rng);
//! let _seen: glance_world::Content = city.content(&state, Location::F);
//! # let _ = outcome.collision;
//! ```

// Nothing that comes from a file, a flag or an image may panic the library.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

mod builtin;
pub mod city;
mod geom;
mod map;
pub mod roads;
mod tables;
mod world;

pub use builtin::{BUILTIN, builtin, builtin_names};
pub use geom::{Action, Attention, Heading, Location, Motor};
pub use map::{
    Landing, MAX_CELLS, MAX_ERRORS, MAX_LIGHTS, Map, MapError, MapErrors, Pos, Tile, line_col, step,
};
pub use roads::{CAR_PATIENCE, Car, Content, PEDESTRIAN_STAY, RoadUsers, Traffic, TrafficError};
pub use world::{HIDDEN_KEY_LIGHTS, PoseId, SignValue, StepOutcome, World, WorldState};
