//! The lab's error: what went wrong, with the file, key or flag that fixes it.

use std::fmt::Display;

use glance_core::checkpoint::CheckpointError;
use glance_core::config::ConfigError;
use glance_core::qtable_file::QTableError;
use glance_core::readout::{NotPaperShaped, WrongShape};
use glance_core::setup::SetupError;
use glance_core::trainer::Diverged;
use glance_vision::VisionError;
use glance_world::MapErrors;

/// Anything that stops a lab command.
#[derive(Debug, thiserror::Error)]
pub enum LabError {
    #[error(transparent)]
    Setup(#[from] SetupError),
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error(transparent)]
    QTable(#[from] QTableError),
    #[error(transparent)]
    Diverged(#[from] Diverged),
    #[error(transparent)]
    Vision(#[from] VisionError),
    #[error(transparent)]
    Map(#[from] MapErrors),
    #[error(transparent)]
    NotPaperShaped(#[from] NotPaperShaped),
    #[error(transparent)]
    WrongShape(#[from] WrongShape),
    #[error(transparent)]
    Io(#[from] std::io::Error),
    #[error(transparent)]
    Limit(#[from] glance_core::limits::LimitError),
    /// A request that cannot be carried out; the message says what to do instead.
    #[error("{0}")]
    Refused(String),
    /// An error with what the lab was doing when it happened.
    #[error("{context}: {source}")]
    Context {
        context: String,
        source: Box<LabError>,
    },
}

/// The lab's result.
pub type Result<T, E = LabError> = std::result::Result<T, E>;

/// Return a [`LabError::Refused`] with a formatted message.
#[macro_export]
macro_rules! bail {
    ($($t:tt)*) => {
        return Err($crate::LabError::Refused(format!($($t)*)))
    };
}

/// Say what the lab was doing when an error happened.
pub trait Context<T> {
    /// Prefix the error with `context`.
    fn context(self, context: impl Display) -> Result<T>;
    /// Prefix the error with what `f` says (computed only on error).
    fn with_context<C: Display>(self, f: impl FnOnce() -> C) -> Result<T>;
}

impl<T, E: Into<LabError>> Context<T> for std::result::Result<T, E> {
    fn context(self, context: impl Display) -> Result<T> {
        self.map_err(|e| LabError::Context {
            context: context.to_string(),
            source: Box::new(e.into()),
        })
    }

    fn with_context<C: Display>(self, f: impl FnOnce() -> C) -> Result<T> {
        self.map_err(|e| LabError::Context {
            context: f().to_string(),
            source: Box::new(e.into()),
        })
    }
}

impl<T> Context<T> for Option<T> {
    fn context(self, context: impl Display) -> Result<T> {
        self.ok_or_else(|| LabError::Refused(context.to_string()))
    }

    fn with_context<C: Display>(self, f: impl FnOnce() -> C) -> Result<T> {
        self.ok_or_else(|| LabError::Refused(f().to_string()))
    }
}
