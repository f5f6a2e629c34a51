//! # glance-core: the paper's loop
//!
//! "Interactive Learning of Top-down Attention Control and Motor Actions": an
//! agent that may process one of the six cells it sees learns, by Q-learning, an
//! augmented action (motor action, attention). This crate is the loop of Fig. 1,
//! between the leaves (the world, the learner, the visual units) and the lab
//! that runs experiments with it:
//!
//! ```text
//! World ──► perception (sense → attend → recognise → state) ──► learner ──► (m, b)
//!   ▲                  ▲                                                  │   │
//!   └────── motor m ───┼──────────────────────────────────────────────────┘   │
//!                      └────── attention b (applies to the next percept) ─────┘
//!                                critic ──► reward r ──► learner
//! ```
//!
//! Where each box of Fig. 1 lives:
//! - World: [`glance_world`] (maps, lights, motor actions, field of view);
//! - visual sensor, early and higher vision: [`glance_vision`], plugged in as
//!   [`perception::visual::Visual`];
//! - state extractor: [`perception`] ([`perception::Symbolic`], the paper's
//!   seven digits; [`perception::Signs`], the bottleneck's k digits) and [`state`];
//! - RL: [`glance_learn`]; the augmented actions: [`action`];
//! - critic: [`critic`] (the rule critic of Table 2, the traffic critic);
//! - the loop itself: [`env::Env`] and [`env::run_episode`], driven by the one
//!   [`trainer::Trainer`] (progress, divergence check, checkpoints, evaluation)
//!   for every preset ([`setup::Preset`]) a [`config::Config`] can name.
//!
//! Around it: [`checkpoint`], [`readout`] (rule tables, Table 2),
//! [`qtable_file`] (`qtable.json`), [`replay`] (greedy episodes re-simulated),
//! [`mapview`] (the top-down map), [`solve`] (the exact solver: the true
//! model of a map, full information and memoryless policies), [`lit_rules`]
//! (rules for every lit junction of a map, derived from its geometry). It depends on the three leaves only; the
//! leaves know nothing of it.
//!
//! ```
//! use glance_core::config::Config;
//! use glance_core::setup::Setup;
//! use glance_core::trainer::train;
//!
//! let config = Config { episodes: 20, eval_episodes: 2, ..Config::default() };
//! let setup = Setup::new(config).unwrap();
//! let result = train(&setup, &|| {}).unwrap();
//! assert_eq!(result.episodes.len(), 20);
//! ```

// Nothing that comes from a file, a flag or an image may panic the library.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod action;
pub mod checkpoint;
pub mod config;
pub mod critic;
pub mod env;
pub mod io;
pub mod layout;
pub mod limits;
pub mod lit_rules;
pub mod mapview;
pub mod metrics;
pub mod perception;
pub mod qtable_file;
pub mod readout;
pub mod replay;
pub mod setup;
pub mod solve;
pub mod state;
pub mod trainer;

/// The world leaf, for users of the core that need its types (actions,
/// locations, the world's state) without depending on the leaf themselves:
/// the Python extension builds from the core and the visual leaf only.
pub use glance_world as world;
