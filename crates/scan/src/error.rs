//! The one error type of laserprof-scan.

use std::path::PathBuf;

/// Everything that can stop a scan from being processed. Every variant that concerns a file
/// names it; the causes underneath (an I/O error, a parse error naming the line) stay reachable
/// through [`std::error::Error::source`].
#[derive(Debug, thiserror::Error)]
pub enum ScanError {
    /// A head model file could not be read or is not a head model.
    #[error("reading the {head} head model")]
    HeadModel {
        /// `front` or `rear`.
        head: &'static str,
        /// laserprof-jig's error, naming the file.
        source: laserprof_jig::JigError,
    },
    /// The accelerometer calibration file could not be read or is not one.
    #[error("reading the accelerometer calibration {path}", path = path.display())]
    AccelCalibration {
        /// The calibration file.
        path: PathBuf,
        /// laserprof-accel's error (boxed: it carries the reader's whole message).
        source: Box<laserprof_accel::AccelError>,
    },
    /// The accelerometer alignment file could not be read or is not one.
    #[error("reading the accelerometer alignment {path}", path = path.display())]
    AccelAlignment {
        /// The alignment file.
        path: PathBuf,
        /// laserprof-accel's error (boxed: it carries the reader's whole message).
        source: Box<laserprof_accel::AccelError>,
    },
    /// Some stops have no attitude from the accelerometer readings (no readings at the stop,
    /// or an undefined angle); `message` lists them.
    #[error("{path}: {message}", path = path.display())]
    StopAttitudes {
        /// The readings file.
        path: PathBuf,
        /// One reason per stop, `; `-separated.
        message: String,
    },
    /// The accelerometer gave a different number of stops than the raw data file has.
    #[error(
        "{given} stops with an accelerometer attitude for the {expected} stops of the raw data file"
    )]
    AttitudeCount {
        /// Stops of the raw data file.
        expected: usize,
        /// Stops given with an attitude.
        given: usize,
    },
    /// A 1-D head model (`poly:N`, `pinhole1d[:N]`) was asked for rows other than the one it
    /// was calibrated on; only a pinhole model maps other rows to radii.
    #[error(
        "the {head} model is 1-D ({kind}), valid on {valid_on} only; {asked} asks for others: \
         use a pinhole model for several rows"
    )]
    RowsOutsideModel {
        /// `front` or `rear`.
        head: &'static str,
        /// The model's kind, e.g. `poly:3`.
        kind: String,
        /// Where the model is valid: `row 384`, or `its calibration row` when the model file
        /// does not record it.
        valid_on: String,
        /// The rows asked for, as the peak flags say them (`--rows 300-400`).
        asked: String,
    },
    /// Neither laser images nor tactile readings: no series to process.
    #[error("{path}: nothing to process: no tactile readings (or they were left out) and no laser images", path = path.display())]
    NothingToProcess {
        /// The raw data file.
        path: PathBuf,
    },
    /// A table (the bump-scan table, the table over scans) could not be written (to memory).
    #[error("writing the {table} table")]
    TableWrite {
        /// Which table: `bump` or `scan`.
        table: &'static str,
        /// The CSV writer's error.
        source: csv::Error,
    },
    /// A scan list has no scan for this task or shard (an array larger than the list).
    #[error(
        "{list}: no scan for {task}: the list has {scans} scans (tasks 0 to {last})",
        list = list.display(),
        last = scans.saturating_sub(1)
    )]
    ScanIndex {
        /// The scan list.
        list: PathBuf,
        /// The task asked for, `task 7` or `shard 7/8`.
        task: String,
        /// Scans in the list.
        scans: usize,
    },
    /// Some scans of a list have no status record under the output root.
    #[error(
        "{list}: {count} scans without outputs (their tasks did not run or did not finish; run them again): {names}",
        list = list.display(),
        count = missing.len(),
        names = missing.join("; ")
    )]
    MissingScans {
        /// The scan list.
        list: PathBuf,
        /// One line per missing scan, naming its list line, task and folder.
        missing: Vec<String>,
    },
    /// An output file could not be written.
    #[error("writing {path}", path = path.display())]
    Write {
        /// The output file.
        path: PathBuf,
        /// The writer's error.
        source: std::io::Error,
    },
    /// An input table (the bump-scan table, the accelerometer readings) could not be read, is
    /// past a limit, is not text or not the table expected (naming the file, line and column).
    #[error(transparent)]
    Input(#[from] laserprof_stats::InputError),
    /// laserprof-pipe rejected a file, a configuration or an output.
    #[error(transparent)]
    Pipe(#[from] laserprof_pipe::Error),
    /// The peak-detection threads could not start.
    #[error(transparent)]
    Peak(#[from] laserprof_peak::PeakError),
    /// The summary could not be serialised.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}
