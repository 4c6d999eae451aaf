//! The crate's one error type.

/// Everything that can go wrong in laserprof-stats. Each variant says what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StatsError {
    /// Two inputs that must have the same length do not.
    #[error("{what}: expected {expected} values, got {got}")]
    LengthMismatch {
        /// What was being checked.
        what: String,
        /// The length required.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A value that must be finite is NaN or infinite.
    #[error("{what} at index {index} is not finite ({value})")]
    NonFinite {
        /// Which input.
        what: String,
        /// Zero-based position of the offending value.
        index: usize,
        /// The value.
        value: f64,
    },
    /// Fewer observations than a fit or statistic needs.
    #[error("too few points: {what} needs at least {needed}, got {got}")]
    TooFewPoints {
        /// What needs them.
        what: String,
        /// The minimum.
        needed: usize,
        /// How many were given.
        got: usize,
    },
    /// The design matrix does not have full column rank at the documented tolerance.
    #[error(
        "the design is rank deficient: column '{column}' is a linear combination of the others \
         (|R_kk|/|R_11| = {ratio:.3e} <= tolerance {tolerance:.3e}); a constant or duplicated \
         regressor does this"
    )]
    RankDeficient {
        /// Name of the first column found dependent.
        column: String,
        /// Its pivot ratio.
        ratio: f64,
        /// The tolerance it fell under.
        tolerance: f64,
    },
    /// A parameter is out of its domain (a confidence level outside (0, 1), a degree of 0 with
    /// no intercept, ...).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// A distribution could not be built or evaluated.
    #[error("distribution error: {0}")]
    Distribution(String),
    /// An expression could not be parsed.
    #[error("cannot parse '{expr}' at character {position}: {message}")]
    Parse {
        /// The expression text.
        expr: String,
        /// One-based character position of the problem.
        position: usize,
        /// What was expected.
        message: String,
    },
    /// An expression uses a name that is not an input.
    #[error("unknown name '{name}' in '{expr}'; known inputs: {known}")]
    UnknownName {
        /// The unknown name.
        name: String,
        /// The expression.
        expr: String,
        /// The inputs that are defined, comma separated.
        known: String,
    },
    /// An expression cannot be evaluated at the given input values.
    #[error("'{output}' cannot be evaluated at the input values: {message}")]
    Evaluation {
        /// The output being evaluated.
        output: String,
        /// What went wrong (division by zero, sqrt of a negative number, ...).
        message: String,
    },
    /// A covariance or correlation matrix is not valid.
    #[error("invalid correlation: {0}")]
    Correlation(String),
    /// A data file that cannot be read, or a cell that is not what its column needs; the
    /// message names the file, and the line and column where there is one.
    #[error(transparent)]
    Input(#[from] crate::text_table::InputError),
    /// A nonlinear least-squares fit failed (an SVD of the Jacobian did not converge).
    #[error("nonlinear least squares: {0}")]
    Nonlinear(String),
}
