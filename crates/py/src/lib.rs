//! # glance_rl._core: the Rust core of the `glance` Python package
//!
//! The package's Python side (`python/src/glance`) wraps these functions and
//! classes in Gymnasium environments and friendly results; this crate does the
//! work, with the GIL released:
//!
//! - [`drive::Drive`]: N symbolic environments (the paper's seven digits, or
//!   the road-user state on a world with cars and pedestrians) stepped in one
//!   call (the single Gymnasium environment is N = 1);
//! - [`visual::DriveVisual`]: one environment seen through the visual loop;
//! - [`core`]: training runs, the built-in maps, action and state codes;
//! - [`vision`]: saliency with fixations, and GIST, of any RGB image.
//!
//! Every error a user can cause becomes a Python exception of the fitting type
//! with the Rust message ([`errors`]); a panic becomes a `RuntimeError`.

use pyo3::prelude::*;

pub mod args;
pub mod config;
pub mod core;
pub mod drive;
pub mod errors;
pub mod saved;
pub mod vision;
pub mod visual;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<drive::Drive>()?;
    m.add_class::<visual::DriveVisual>()?;
    core::register(m)?;
    vision::register(m)?;
    m.add("ENV_KEYS", config::ENV_KEYS.to_vec())?;
    // The crate's version, which is the Python package's (pyproject.toml takes it from Cargo).
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
