//! The one error type of laserprof-jig.

use std::path::PathBuf;

/// Everything that can go wrong in laserprof-jig. Each variant says what was expected.
#[derive(Debug, thiserror::Error)]
pub enum JigError {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A model file is not valid JSON or not a laserprof jig model.
    #[error("{}: not a laserprof jig model: {message}", path.display())]
    ModelFile {
        /// The file.
        path: PathBuf,
        /// What was wrong.
        message: String,
    },
    /// A distances table is malformed; `line` is 1-based (the header is line 1).
    #[error("{}:{line}: {message}", path.display())]
    DistanceTable {
        /// The table.
        path: PathBuf,
        /// The offending line (1-based), 0 when the problem is the table as a whole.
        line: usize,
        /// What was wrong and what was expected.
        message: String,
    },
    /// An input table (the distances table) past a limit, not text or not a strict table, or
    /// a cell that is not what its column needs (naming the file, line and column).
    #[error(transparent)]
    Input(#[from] laserprof_stats::InputError),
    /// Calibration data that no model can be fitted to (duplicate pixels with different
    /// distances only, a constant pixel, non-monotonic data, ...).
    #[error("calibration data: {0}")]
    Data(String),
    /// Fewer calibration points than the model needs.
    #[error("too few points: {model} needs at least {needed}, got {got}")]
    TooFewPoints {
        /// The model.
        model: String,
        /// The minimum.
        needed: usize,
        /// How many there were.
        got: usize,
    },
    /// A model specification that cannot be parsed (`poly:3`, `pinhole1d`, `auto`, ...).
    #[error(
        "unknown model '{0}': expected poly:N (N 1..=9), pinhole1d, pinhole1d:N (N 0..=3) or auto"
    )]
    ModelSpec(String),
    /// A fit did not converge or its result is unusable.
    #[error("fit of {model} failed: {message}")]
    Fit {
        /// The model.
        model: String,
        /// Why.
        message: String,
    },
    /// A pixel the model cannot map (not finite, or where the mapping has no inverse).
    #[error("pixel {pixel}: {message}")]
    Pixel {
        /// The pixel.
        pixel: f64,
        /// Why.
        message: String,
    },
    /// An argument outside its domain (a confidence outside (0, 1), a negative tolerance, ...).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// An error from the statistics library.
    #[error(transparent)]
    Stats(#[from] laserprof_stats::StatsError),
    /// A report could not be drawn.
    #[error("report: {0}")]
    Report(String),
    /// An error from the camera library: corners, intrinsics, laser plane, head frame, camera
    /// and image files.
    #[error(transparent)]
    Camera(#[from] laserprof_camera::CameraError),
    /// An error from peak detection (the worker threads could not start, ...).
    #[error(transparent)]
    Peak(#[from] laserprof_peak::PeakError),
}
