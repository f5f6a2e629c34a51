//! # glance-lab: experiments with the loop
//!
//! Everything that runs the loop of [`glance_core`] many times and keeps what
//! it did: run folders ([`folder`], [`files`], [`session`]: checkpoints,
//! resume, the data files), arms in parallel ([`pool`]), statistics over
//! seeds ([`stats`]), one module per experiment ([`reproduce`], [`learners`],
//! [`transfer`], [`bottleneck`], [`road_users`], [`emergence`], [`visual`], [`search`]) with its own
//! settings, sweeps ([`sweep`]) and perceptual aliasing ([`aliasing`]).
//!
//! It writes data (CSV, JSON, TOML) and never renders: the report crate
//! draws plots and pages from what it wrote. It depends on the core and the
//! leaves; nothing below it depends on it.
//!
//! ```
//! use std::sync::atomic::AtomicBool;
//! use glance_core::config::Config;
//! use glance_lab::pool::{Arm, Ended, run_arms};
//!
//! let dir = tempfile::tempdir().unwrap();
//! let arm = Arm { label: "quick".into(), config: Config { episodes: 5, eval_episodes: 1, ..Config::default() } };
//! let Ended::Done(runs) = run_arms(&[arm], 2, Some(1), dir.path(), false, &AtomicBool::new(false), &|_| {}).unwrap()
//! else { unreachable!() };
//! assert_eq!(runs[0].len(), 2);
//! assert!(dir.path().join("quick/seed-002/qtable.json").exists());
//! ```

// Nothing that comes from a file, a flag or an image may panic the library.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

mod error;

pub mod aliasing;
pub mod bottleneck;
pub mod emergence;
pub mod experiment;
pub mod files;
pub mod folder;
pub mod harness;
pub mod inputs;
pub mod learners;
pub mod pool;
pub mod reproduce;
pub mod road_users;
pub mod search;
pub mod session;
pub mod stats;
pub mod sweep;
pub mod transfer;
pub mod visual;

pub use error::{Context, LabError, Result};
