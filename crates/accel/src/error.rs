//! The one error type of laserprof-accel.

use std::path::PathBuf;

/// Everything that can go wrong while reading, calibrating, aligning or computing tilt.
#[derive(Debug, thiserror::Error)]
pub enum AccelError {
    /// A file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A readings file that is not a table of readings: past a limit, not text, an
    /// ambiguous header, a row of the wrong width, or a missing, non-numeric or non-finite
    /// value (naming the file, line and column).
    #[error(transparent)]
    Input(#[from] laserprof_stats::InputError),
    /// Readings that do not look like the unit they were declared in.
    #[error("{source_name}: line {line}: {message}")]
    WrongUnit {
        /// The file.
        source_name: String,
        /// The 1-based line of the first offending value.
        line: u64,
        /// What was found and what to do.
        message: String,
    },
    /// Not enough data for the requested operation.
    #[error("too few {what}: got {got}, need at least {need}")]
    TooFew {
        /// What was counted (poses, samples, references).
        what: String,
        /// How many there were.
        got: usize,
        /// How many are needed.
        need: usize,
    },
    /// Geometry that cannot determine the unknowns (poses near one direction or a plane,
    /// parallel reference readings, a zero reading).
    #[error("degenerate geometry: {0}")]
    Degenerate(String),
    /// A continuous log in which no static interval could be found.
    #[error("no static intervals: {0}")]
    NoStaticIntervals(String),
    /// A direction-cosine matrix that cannot be used (malformed, singular, not finite).
    #[error("invalid matrix: {0}")]
    Matrix(String),
    /// A parameter outside its valid range.
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
    /// The least-squares fit (laserprof-stats' Levenberg–Marquardt) failed: non-finite residuals
    /// at the starting point, an SVD that did not converge.
    #[error("the least-squares fit failed: {0}")]
    Fit(#[from] laserprof_stats::StatsError),
    /// A calibration or alignment file that is not what it should be.
    #[error("{}: {message}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
}

/// The crate's result type.
pub type Result<T> = std::result::Result<T, AccelError>;
