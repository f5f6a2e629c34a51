//! # glance-report: what people look at
//!
//! Everything that draws: plots ([`plot`]), replays as frames and GIFs
//! ([`replay`]), pictures as files ([`images`]), the self-contained HTML page
//! of any folder ([`html`]), a run's `rules.md` and curve ([`run`]), and each
//! experiment's report ([`experiments`]), all behind one rendering interface
//! ([`render`]: a [`render::Document`] rendered as Markdown, terminal text or
//! HTML). It reads what the lab wrote (its result types, or the files of a
//! folder); nothing here trains. A replay re-simulates a greedy episode from a
//! Q-table through the core's one loop ([`glance_core::replay`]).
//!
//! ```
//! use glance_report::render::{Document, Markdown, Renderer, Table};
//!
//! let mut t = Table::new(["k", "reward"]);
//! t.row(["1", "0.54"]);
//! let mut doc = Document::new();
//! doc.heading(1, "The bottleneck").table(t);
//! assert!(Markdown.render(&doc).contains("| 1 | 0.54 |"));
//! ```

// Nothing that comes from a file, a flag or an image may panic the library.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

mod error;

pub mod experiments;
pub mod html;
pub mod images;
pub mod plot;
pub mod render;
pub mod replay;
pub mod run;

pub(crate) use error::bail;
pub use error::{Context, ReportError, Result};
