//! # glance: the paper's loop, tied together
//!
//! "Interactive Learning of Top-down Attention Control and Motor Actions": an
//! agent that may process one of the six cells it sees learns, by Q-learning, an
//! augmented action (motor action, attention). This crate is the loop of Fig. 1:
//!
//! ```text
//! World ──► perception (sense → attend → recognise → state) ──► learner ──► (m, b)
//!   ▲                  ▲                                                  │   │
//!   └────── motor m ───┼──────────────────────────────────────────────────┘   │
//!                      └────── attention b (applies to the next percept) ─────┘
//!                                critic ──► reward r ──► learner
//! ```
//!
//! - [`glance_world`]: the world (maps, lights, motor actions, field of view);
//! - [`perception`]: the percept to state ([`perception::Symbolic`] here; pixels later);
//! - [`glance_learn`]: Q-tables, learners and action selection;
//! - [`critic`]: the rule critic (Table 2) and the traffic critic;
//! - [`episode::run_episode`]: one episode of the loop, stage by stage;
//! - [`run`], [`reproduce`]: training runs and the paper's experiment;
//! - [`sight`], [`bottleneck`]: attending up to k cells (or every sign), and the experiment over k;
//! - [`output`], [`plot`], [`readout`], [`report`], [`html`], [`replay`]: files, curves,
//!   rule tables, reports, the HTML report page and replays.
//!
//! ```
//! use glance::{config::Config, run::{Setup, train}};
//!
//! let config = Config { episodes: 20, eval_episodes: 2, ..Config::default() };
//! let setup = Setup::new(config).unwrap();
//! let result = train(&setup, &|| {}).unwrap();
//! assert_eq!(result.episodes.len(), 20);
//! ```

// Nothing that comes from a file, a flag or an image may panic the library.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod aliasing;
pub mod bottleneck;
pub mod checkpoint;
pub mod config;
pub mod critic;
pub mod episode;
pub mod experiment;
pub mod harness;
pub mod html;
pub mod io;
pub mod mapview;
pub mod output;
pub mod perception;
pub mod plot;
pub mod readout;
pub mod replay;
pub mod report;
pub mod reproduce;
pub mod run;
pub mod session;
pub mod sight;
pub mod state;
pub mod sweep;
pub mod vision_cli;
pub mod visual;
pub mod visual_report;
