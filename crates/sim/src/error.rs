//! The one error type of laserprof-sim.

use std::path::PathBuf;

/// Everything that can go wrong while simulating or writing ground-truth data.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A geometry that cannot be rendered (degenerate pose, a line that never crosses a row).
    #[error("degenerate geometry: {0}")]
    Geometry(String),
    /// A parameter outside its valid range.
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
    /// An image encoder failed.
    #[error("encoding failed: {0}")]
    Encode(String),
    /// A file could not be written or read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
}
