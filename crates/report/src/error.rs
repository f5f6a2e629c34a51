//! The report's error: what could not be read or drawn, naming the file.

use std::fmt::Display;

use glance_core::config::ConfigError;
use glance_core::qtable_file::QTableError;
use glance_core::readout::{NotPaperShaped, WrongShape};
use glance_core::setup::SetupError;
use glance_lab::LabError;
use glance_vision::VisionError;

/// Anything that stops a report.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(transparent)]
    Lab(#[from] LabError),
    #[error(transparent)]
    Setup(#[from] SetupError),
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    QTable(#[from] QTableError),
    #[error(transparent)]
    NotPaperShaped(#[from] NotPaperShaped),
    #[error(transparent)]
    WrongShape(#[from] WrongShape),
    #[error(transparent)]
    Vision(#[from] VisionError),
    #[error(transparent)]
    Io(#[from] std::io::Error),
    #[error(transparent)]
    Image(#[from] image::ImageError),
    #[error(transparent)]
    Gif(#[from] gif::EncodingError),
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// Something that cannot be read or drawn; the message says what and where.
    #[error("{0}")]
    Refused(String),
    /// An error with what the report was doing when it happened.
    #[error("{context}: {source}")]
    Context {
        context: String,
        source: Box<ReportError>,
    },
}

/// The report's result.
pub type Result<T, E = ReportError> = std::result::Result<T, E>;

/// Return a [`ReportError::Refused`] with a formatted message.
macro_rules! bail {
    ($($t:tt)*) => {
        return Err($crate::ReportError::Refused(format!($($t)*)))
    };
}
pub(crate) use bail;

/// Say what the report was doing when an error happened.
pub trait Context<T> {
    /// Prefix the error with what `f` says (computed only on error).
    fn with_context<C: Display>(self, f: impl FnOnce() -> C) -> Result<T>;
}

impl<T, E: Into<ReportError>> Context<T> for std::result::Result<T, E> {
    fn with_context<C: Display>(self, f: impl FnOnce() -> C) -> Result<T> {
        self.map_err(|e| ReportError::Context {
            context: f().to_string(),
            source: Box::new(e.into()),
        })
    }
}

impl<T> Context<T> for Option<T> {
    fn with_context<C: Display>(self, f: impl FnOnce() -> C) -> Result<T> {
        self.ok_or_else(|| ReportError::Refused(f().to_string()))
    }
}

/// A drawing error of plotters as a report error naming the file.
pub(crate) fn draw_error(what: impl Display, e: impl Display) -> ReportError {
    ReportError::Refused(format!("{what}: {e}"))
}
