//! The scan-point CSV of this crate: one row per measured point of every ring, after repair.
//!
//! Header `stop,head,angular_stop,angle_deg,distance_in,roll_deg,pitch_deg,source,radius_in,status,defect`:
//! `head` is `F` or `R`; `source` is `laser` or `tactile`; `radius_in` is the radius from the
//! head's point of measurement (P or Q) after repair (empty when it could not be repaired);
//! `status` is `measured`, `repaired_ring`, `repaired_adjacent` or `unrepaired`; `defect` is
//! empty, `missing`, `zero` or `outlier`.

use std::path::Path;

use laserprof_stats::text_table::{InputError, TableFormat, TextTable};
use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::repair::{Defect, PointStatus};
use crate::ring::{Head, Source};

/// Serialises a [`Head`] as its seed letter in CSV files.
mod head_letter {
    use serde::{Deserialize, Deserializer, Serializer};

    use crate::ring::Head;

    pub fn serialize<S: Serializer>(head: &Head, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_char(head.letter())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Head, D::Error> {
        let text = String::deserialize(d)?;
        let mut chars = text.trim().chars();
        match (chars.next(), chars.next()) {
            (Some(c), None) => Head::from_letter(c),
            _ => None,
        }
        .ok_or_else(|| {
            serde::de::Error::custom(format!("head '{text}': expected F (front) or R (rear)"))
        })
    }
}

/// One row of the scan-point CSV.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScanPoint {
    /// Robot stop number.
    pub stop: u32,
    /// Front or rear head (`F` or `R` in the file).
    #[serde(with = "head_letter")]
    pub head: Head,
    /// Stepper angular stop.
    pub angular_stop: u32,
    /// Head angle, degrees counter-clockwise from the robot's right (+z') toward its top.
    pub angle_deg: f64,
    /// Cumulative axial distance of the stop, inches.
    pub distance_in: f64,
    /// Accelerometer roll at the stop, degrees.
    pub roll_deg: f64,
    /// Accelerometer pitch at the stop, degrees.
    pub pitch_deg: f64,
    /// Laser or tactile.
    pub source: Source,
    /// Radius from the head's point of measurement after repair, inches; `None` when it could
    /// not be repaired.
    pub radius_in: Option<f64>,
    /// Measured or how it was repaired.
    pub status: PointStatus,
    /// What was wrong with the reading, if anything.
    pub defect: Option<Defect>,
}

/// Writes scan points as the scan-point CSV.
///
/// # Errors
/// [`Error::Output`] if the CSV writer fails (it writes to memory, so only on a serde error).
pub fn write_scan_points(points: &[ScanPoint]) -> Result<String, Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for p in points {
        w.serialize(p).map_err(|e| Error::Output {
            what: "scan-point CSV".into(),
            message: e.to_string(),
        })?;
    }
    let bytes = w.into_inner().map_err(|e| Error::Output {
        what: "scan-point CSV".into(),
        message: e.to_string(),
    })?;
    String::from_utf8(bytes).map_err(|e| Error::Output {
        what: "scan-point CSV".into(),
        message: e.to_string(),
    })
}

/// The scan-point CSV's columns, in the order it is written.
pub const SCAN_POINT_COLUMNS: [&str; 11] = [
    "stop",
    "head",
    "angular_stop",
    "angle_deg",
    "distance_in",
    "roll_deg",
    "pitch_deg",
    "source",
    "radius_in",
    "status",
    "defect",
];

/// Reads the scan-point CSV, strictly (by [`TextTable`]): the header must be
/// [`SCAN_POINT_COLUMNS`] and there must be at least one point.
///
/// # Errors
/// [`Error::Input`] naming the file, line and column of a cell that does not parse (a bad
/// head letter, a number that is not one, a non-finite value), a wrong header, a row of the
/// wrong width, text past a limit, or a file without points.
pub fn read_scan_points(text: &str, file: &Path) -> Result<Vec<ScanPoint>, Error> {
    let table = TextTable::parse(text, &file.display().to_string(), &TableFormat::default())?;
    table.require_header(&SCAN_POINT_COLUMNS)?;
    table.require_rows()?;
    let header = csv::StringRecord::from(table.headers().to_vec());
    table
        .rows()
        .iter()
        .map(|row| -> Result<ScanPoint, Error> {
            let record = csv::StringRecord::from(row.cells.clone());
            // The csv crate names the field of a number that does not parse, not that of a
            // custom error (a bad head letter, whose message names its column itself).
            let point: ScanPoint =
                record
                    .deserialize(Some(&header))
                    .map_err(|e| match e.kind() {
                        csv::ErrorKind::Deserialize { err, .. } => match err.field() {
                            Some(field) => {
                                table.cell_error(row, field as usize, err.kind().to_string())
                            }
                            None => InputError::line(
                                table.source_name(),
                                row.line,
                                err.kind().to_string(),
                            ),
                        },
                        _ => InputError::line(table.source_name(), row.line, e.to_string()),
                    })?;
            let numbers = [
                (3, point.angle_deg),
                (4, point.distance_in),
                (5, point.roll_deg),
                (6, point.pitch_deg),
                (8, point.radius_in.unwrap_or(0.0)),
            ];
            if let Some((column, _)) = numbers.iter().find(|(_, v)| !v.is_finite()) {
                return Err(table
                    .cell_error(
                        row,
                        *column,
                        format!("'{}' is not a finite number", row.cell(*column)),
                    )
                    .into());
            }
            Ok(point)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scan_points_round_trip() {
        let points = vec![
            ScanPoint {
                stop: 1,
                head: Head::Front,
                angular_stop: 0,
                angle_deg: 0.0,
                distance_in: 0.574,
                roll_deg: -1.13,
                pitch_deg: -0.254,
                source: Source::Tactile,
                radius_in: Some(5.994),
                status: PointStatus::Measured,
                defect: None,
            },
            ScanPoint {
                stop: 1,
                head: Head::Rear,
                angular_stop: 1,
                angle_deg: 1.8,
                distance_in: 0.574,
                roll_deg: -1.13,
                pitch_deg: -0.254,
                source: Source::Laser,
                radius_in: None,
                status: PointStatus::Unrepaired,
                defect: Some(Defect::Missing),
            },
        ];
        let text = write_scan_points(&points).unwrap();
        assert!(text.starts_with(
            "stop,head,angular_stop,angle_deg,distance_in,roll_deg,pitch_deg,source,radius_in,status,defect\n"
        ));
        assert!(text.contains(",laser,,unrepaired,missing"), "{text}");
        assert_eq!(read_scan_points(&text, Path::new("p.csv")).unwrap(), points);
    }

    fn points_error(text: &str) -> String {
        read_scan_points(text, Path::new("p.csv"))
            .unwrap_err()
            .to_string()
    }

    const HEADER: &str = "stop,head,angular_stop,angle_deg,distance_in,roll_deg,pitch_deg,source,radius_in,status,defect";

    #[test]
    fn a_bad_head_letter_names_line_and_column() {
        let text = format!("{HEADER}\n1,Q,0,0,0.5,0,0,laser,6,measured,\n");
        assert_eq!(
            points_error(&text),
            "p.csv:2: head 'Q': expected F (front) or R (rear)"
        );
    }

    #[test]
    fn a_non_finite_scan_point_names_line_and_column() {
        let text = format!(
            "{HEADER}\n1,F,0,0,0.5,0,0,laser,6,measured,\n1,F,1,1.8,0.5,inf,0,laser,6,measured,\n"
        );
        assert_eq!(
            points_error(&text),
            "p.csv:3: column 6 'roll_deg': 'inf' is not a finite number"
        );
        let text = format!("{HEADER}\n1,F,0,0,0.5,0,0,laser,NaN,measured,\n");
        assert_eq!(
            points_error(&text),
            "p.csv:2: column 9 'radius_in': 'NaN' is not a finite number"
        );
    }

    #[test]
    fn a_wrong_scan_point_header_names_the_expected_one() {
        let text = "stop,head\n1,F\n";
        assert_eq!(
            points_error(text),
            format!("p.csv:1: header 'stop,head': expected `{HEADER}`")
        );
    }

    #[test]
    fn an_empty_or_header_only_scan_point_file_is_refused() {
        assert_eq!(
            points_error(""),
            "p.csv: empty file; expected a header row naming the columns"
        );
        assert_eq!(
            points_error(&format!("{HEADER}\n")),
            "p.csv: no data rows after the header"
        );
    }

    #[test]
    fn a_scan_point_row_with_an_extra_cell_is_refused() {
        let text = format!("{HEADER}\n1,F,0,0,0.5,0,0,laser,6,measured,,x\n");
        assert_eq!(
            points_error(&text),
            "p.csv:2: column 12: extra cell: the row has 12 cells, the table 11 columns"
        );
    }

    #[test]
    fn a_duplicated_scan_point_column_is_refused() {
        let text = format!("{HEADER},stop\n1,F,0,0,0.5,0,0,laser,6,measured,,1\n");
        assert_eq!(
            points_error(&text),
            "p.csv:1: column 12 'stop': duplicated column name (also column 1)"
        );
    }
}
