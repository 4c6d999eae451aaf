//! The one error type of laserprof-camera.

use std::path::PathBuf;

/// Everything that can go wrong in laserprof-camera. Each variant says what failed; each one
/// about a file names it.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// A file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// An image file that cannot be decoded. (The `:0` is the whole-file position the other
    /// file errors use, kept so messages read alike.)
    #[error("{}:0: cannot decode image: {message}", path.display())]
    ImageDecode {
        /// The image.
        path: PathBuf,
        /// The decoder's complaint.
        message: String,
    },
    /// An image of the laser line in which no pixel reaches the laser threshold.
    #[error("{}:0: no laser pixel at or above {threshold} of full scale", path.display())]
    NoLaserPixel {
        /// The image.
        path: PathBuf,
        /// The threshold, a fraction of full scale.
        threshold: f64,
    },
    /// A camera, head or exported camera file that cannot be parsed; `line` is 1-based, 0 when
    /// the problem is the file as a whole.
    #[error("{}:{line}: {message}", path.display())]
    CameraFile {
        /// The file.
        path: PathBuf,
        /// The offending line (1-based), 0 for the whole file.
        line: usize,
        /// What was wrong and what was expected.
        message: String,
    },
    /// A corners file (mrgingham lines, laserprof corners JSON or a JSON list) that cannot be
    /// parsed; `line` is 1-based, 0 when the problem is the file as a whole.
    #[error("{}:{line}: {message}", path.display())]
    CornersFile {
        /// The file.
        path: PathBuf,
        /// The offending line (1-based), 0 for the whole file.
        line: usize,
        /// What was wrong and what was expected.
        message: String,
    },
    /// No complete chessboard of the requested size in an image, and why.
    #[error("chessboard not found: {0}")]
    BoardNotFound(String),
    /// A camera calibration, pose or triangulation that cannot be computed (too few views,
    /// degenerate geometry, a ray that misses the laser plane, ...).
    #[error("camera calibration: {0}")]
    Calibration(String),
    /// A head that is read through a [`crate::PinholeRaster`] but was never tied to a jig.
    #[error("the pinhole head is not tied to a jig (no head frame)")]
    NoHeadFrame,
    /// An argument outside its domain (a board size, a parameter to fix, an export format, ...).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// An error from the statistics library (the least-squares solver).
    #[error(transparent)]
    Stats(#[from] laserprof_stats::StatsError),
}
