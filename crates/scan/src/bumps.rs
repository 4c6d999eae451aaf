//! The bump-scan table: one row per processed bump scan (dissertation 7.1.4, Fig. 7.4-7.5), columns
//! `bump_in,measured_pct,uncertainty_pct,run`: the bump height the robot stood on (inches),
//! the mean uncorrected max-based ovality of the run's rings and the RMS of their
//! Kline-McClintock uncertainties (percent), and the run's output directory. Reading it needs
//! only the first three columns.

use std::path::Path;

use laserprof_pipe::Source;
use laserprof_pipe::output::plot::BumpPoint;
use laserprof_pipe::output::table::{bump_point, read_ring_table};
use serde::{Deserialize, Serialize};

use crate::ScanError;

/// One row of the bump-scan table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BumpRun {
    /// Bump height, inches.
    pub bump_in: f64,
    /// Mean uncorrected max-based ovality of the run's rings, percent.
    pub measured_pct: f64,
    /// RMS of the rings' Kline-McClintock uncertainties, percent.
    pub uncertainty_pct: f64,
    /// The run (its output directory).
    pub run: String,
}

impl BumpRun {
    /// The row of one run from its ring table `text` (read from `table`, which names it in
    /// errors): the `source` rings' point of the bump plot at height `bump_in`.
    ///
    /// # Errors
    /// [`ScanError::Pipe`] for a ring table that does not parse, a bad height or no `source`
    /// ring with an ovality and its uncertainty.
    pub fn from_ring_table(
        text: &str,
        table: &Path,
        source: Source,
        bump_in: f64,
        run: String,
    ) -> Result<Self, ScanError> {
        let rows = read_ring_table(text, table)?;
        let point = bump_point(&rows, source, bump_in, table)?;
        Ok(Self {
            bump_in: point.bump_in,
            measured_pct: point.measured_pct,
            uncertainty_pct: point.uncertainty_pct,
            run,
        })
    }
}

/// The bump-scan table as CSV.
///
/// # Errors
/// [`ScanError::BumpTableWrite`] if the CSV writer fails (it writes to memory).
pub fn bump_table_csv(runs: &[BumpRun]) -> Result<Vec<u8>, ScanError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for run in runs {
        w.serialize(run).map_err(ScanError::BumpTableWrite)?;
    }
    w.into_inner()
        .map_err(|e| ScanError::BumpTableWrite(e.into_error().into()))
}

/// Reads the measured points of a bump-scan table.
///
/// # Errors
/// [`ScanError::BumpTableOpen`] when the file cannot be opened, [`ScanError::BumpTableRow`]
/// for a row that does not parse and [`ScanError::BumpTableValue`] for a value that is not
/// finite, each naming the line.
pub fn read_bump_table(path: &Path) -> Result<Vec<BumpPoint>, ScanError> {
    #[derive(Deserialize)]
    struct Row {
        bump_in: f64,
        measured_pct: f64,
        uncertainty_pct: f64,
    }
    let mut reader = csv::Reader::from_path(path).map_err(|source| ScanError::BumpTableOpen {
        path: path.to_path_buf(),
        source,
    })?;
    let mut out = Vec::new();
    for (i, row) in reader.deserialize::<Row>().enumerate() {
        let line = i + 2;
        let row = row.map_err(|source| ScanError::BumpTableRow {
            path: path.to_path_buf(),
            line,
            source,
        })?;
        if ![row.bump_in, row.measured_pct, row.uncertainty_pct]
            .iter()
            .all(|v| v.is_finite())
        {
            return Err(ScanError::BumpTableValue {
                path: path.to_path_buf(),
                line,
            });
        }
        out.push(BumpPoint {
            bump_in: row.bump_in,
            measured_pct: row.measured_pct,
            uncertainty_pct: row.uncertainty_pct,
        });
    }
    Ok(out)
}
