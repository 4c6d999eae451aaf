//! The bump-scan table: one row per processed bump scan (dissertation 7.1.4, Fig. 7.4-7.5), columns
//! `bump_in,measured_pct,uncertainty_pct,run`: the bump height the robot stood on (inches),
//! the mean uncorrected max-based ovality of the run's rings and the RMS of their
//! Kline-McClintock uncertainties (percent), and the run's output directory. Reading it needs
//! only the first three columns.

use std::path::Path;

use laserprof_pipe::Source;
use laserprof_pipe::output::plot::BumpPoint;
use laserprof_pipe::output::table::{bump_point, read_ring_table};
use laserprof_stats::text_table::{
    InputError, InputLimits, TableFormat, TextTable, read_text_file,
};
use serde::Serialize;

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
/// [`ScanError::TableWrite`] if the CSV writer fails (it writes to memory).
pub fn bump_table_csv(runs: &[BumpRun]) -> Result<Vec<u8>, ScanError> {
    crate::table_csv("bump", runs)
}

/// The bump-scan table's header.
pub const BUMP_TABLE_HEADER: [&str; 4] = ["bump_in", "measured_pct", "uncertainty_pct", "run"];

/// Reads the measured points of a bump-scan table (read strictly by [`TextTable`] within the
/// default input limits): its header must be [`BUMP_TABLE_HEADER`] (or its first three
/// columns), and it must have a row.
///
/// # Errors
/// [`ScanError::Input`] when the file cannot be read, is past a limit or not text, is empty,
/// has another header (naming the expected one), a row of the wrong width, no rows, or a
/// value that is not a finite number (naming line and column).
pub fn read_bump_table(path: &Path) -> Result<Vec<BumpPoint>, ScanError> {
    let expected = BUMP_TABLE_HEADER.join(",");
    let source_name = path.display().to_string();
    let text = read_text_file(path, &InputLimits::default())?;
    if text.trim().is_empty() {
        return Err(InputError::file(
            &source_name,
            format!("empty file; expected the header `{expected}` and one row per bump scan"),
        )
        .into());
    }
    let table = TextTable::parse(&text, &source_name, &TableFormat::default())?;
    // The `run` column only says where a row came from: a table of the first three is read too.
    let measured = &BUMP_TABLE_HEADER[..3];
    if table.headers().len() == measured.len() {
        table.require_header(measured)?;
    } else {
        table.require_header(&BUMP_TABLE_HEADER)?;
    }
    table.require_rows()?;
    let points: Vec<BumpPoint> = table
        .rows()
        .iter()
        .map(|row| -> Result<BumpPoint, InputError> {
            Ok(BumpPoint {
                bump_in: table.number(row, 0)?,
                measured_pct: table.number(row, 1)?,
                uncertainty_pct: table.number(row, 2)?,
            })
        })
        .collect::<Result<_, _>>()?;
    Ok(points)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bump_error(text: &[u8]) -> String {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bumps.csv");
        std::fs::write(&path, text).unwrap();
        let message = read_bump_table(&path).unwrap_err().to_string();
        message.replace(&path.display().to_string(), "bumps.csv")
    }

    #[test]
    fn an_empty_bump_table_names_the_expected_header() {
        assert_eq!(
            bump_error(b"\n"),
            "bumps.csv: empty file; expected the header `bump_in,measured_pct,uncertainty_pct,run` and one row per bump scan"
        );
    }

    #[test]
    fn a_wrong_bump_table_header_names_the_expected_one() {
        assert_eq!(
            bump_error(b"stop,ovality\n1,2\n"),
            "bumps.csv:1: header 'stop,ovality': expected `bump_in,measured_pct,uncertainty_pct,run`"
        );
    }

    #[test]
    fn a_header_only_bump_table_is_refused() {
        assert_eq!(
            bump_error(b"bump_in,measured_pct,uncertainty_pct,run\n"),
            "bumps.csv: no data rows after the header"
        );
    }

    #[test]
    fn a_non_finite_bump_value_names_line_and_column() {
        assert_eq!(
            bump_error(b"bump_in,measured_pct,uncertainty_pct,run\n0,1,0.1,a\n0.5,NaN,0.1,b\n"),
            "bumps.csv:3: column 2 'measured_pct': 'NaN' is not a finite number"
        );
    }

    #[test]
    fn a_bump_row_with_an_extra_cell_is_refused() {
        assert_eq!(
            bump_error(b"bump_in,measured_pct,uncertainty_pct,run\n0,1,0.1,a,b\n"),
            "bumps.csv:2: column 5: extra cell: the row has 5 cells, the table 4 columns"
        );
    }

    #[test]
    fn a_binary_bump_table_is_not_text() {
        assert_eq!(
            bump_error(b"\x00\x01\x02"),
            "bumps.csv: not a text/CSV file (it holds NUL bytes)"
        );
    }

    #[test]
    fn the_bump_table_round_trips() {
        let runs = vec![
            BumpRun {
                bump_in: 0.0,
                measured_pct: 0.31,
                uncertainty_pct: 0.05,
                run: "flat".into(),
            },
            BumpRun {
                bump_in: 0.75,
                measured_pct: 1.0 / 3.0,
                uncertainty_pct: 0.051,
                run: "bump, 3/4 in".into(),
            },
        ];
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bumps.csv");
        std::fs::write(&path, bump_table_csv(&runs).unwrap()).unwrap();
        let points = read_bump_table(&path).unwrap();
        let back: Vec<(f64, f64, f64)> = points
            .iter()
            .map(|p| (p.bump_in, p.measured_pct, p.uncertainty_pct))
            .collect();
        let want: Vec<(f64, f64, f64)> = runs
            .iter()
            .map(|r| (r.bump_in, r.measured_pct, r.uncertainty_pct))
            .collect();
        assert_eq!(back, want);
    }
}
