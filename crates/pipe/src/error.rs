//! The one error type of laserprof-pipe.

use std::path::PathBuf;

/// Everything that can go wrong in laserprof-pipe. Each variant names what it was given (`what`:
/// a ring, a file and line, a parameter) and what was expected.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Fewer valid points than the computation needs.
    #[error("{what}: {found} valid point(s), at least {needed} needed")]
    TooFewPoints {
        /// What was being computed, e.g. "rear ring of stop 12".
        what: String,
        /// Valid points found.
        found: usize,
        /// Valid points needed.
        needed: usize,
    },
    /// Geometry that has no answer: a ring of zero area, a zero robot length, a fit that does
    /// not give an ellipse.
    #[error("{what}: degenerate geometry: {message}")]
    Degenerate {
        /// What was being computed.
        what: String,
        /// Why it is degenerate.
        message: String,
    },
    /// A value outside its valid range (NaN, negative length, a bump higher than the robot).
    #[error("{what}: {message}")]
    InvalidValue {
        /// The parameter or field.
        what: String,
        /// What was wrong and what was expected.
        message: String,
    },
    /// A configuration (encoder, gear train, stepper) that is not usable.
    #[error("{what}: {message}")]
    Config {
        /// The configuration item.
        what: String,
        /// What was wrong and what was expected.
        message: String,
    },
    /// A line of a scan file (raw data file, scan-point CSV) could not be read.
    #[error("{file}:{line}: {message}", file = file.display())]
    ScanFile {
        /// The file.
        file: PathBuf,
        /// 1-based line number (0 when the file ended early).
        line: usize,
        /// What was wrong and what was expected.
        message: String,
    },
    /// An image file name does not follow the dissertation's naming (6.2.4).
    #[error("image name '{name}': {message}")]
    ImageName {
        /// The name.
        name: String,
        /// What was wrong and what was expected.
        message: String,
    },
    /// An input table (ring file, scan-point CSV, raw data file, readings file) that is past a
    /// limit, not text or not a strict table, or a cell that is not what its column needs (the
    /// message names the file, line and column).
    #[error(transparent)]
    Input(#[from] laserprof_stats::InputError),
    /// Accelerometer readings or files rejected by laserprof-accel (the message names the file
    /// and line).
    #[error(transparent)]
    Accel(#[from] laserprof_accel::AccelError),
    /// Producing an output (PLY, CSV, EXR, PNG, SVG, HTML) failed.
    #[error("writing {what}: {message}")]
    Output {
        /// The output.
        what: String,
        /// What failed.
        message: String,
    },
}

impl Error {
    /// An [`Error::InvalidValue`] for `what`.
    pub(crate) fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        Self::InvalidValue {
            what: what.into(),
            message: message.into(),
        }
    }

    /// An [`Error::Degenerate`] for `what`.
    pub(crate) fn degenerate(what: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Degenerate {
            what: what.into(),
            message: message.into(),
        }
    }
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn require_positive(what: &str, value: f64) -> Result<f64, Error> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(Error::invalid(
            what,
            format!("{value}: expected a finite length greater than zero"),
        ))
    }
}

/// Checks that `value` is finite.
pub(crate) fn require_finite(what: &str, value: f64) -> Result<f64, Error> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Error::invalid(
            what,
            format!("{value}: expected a finite number"),
        ))
    }
}
