//! The dissertation's raw data file (Table 6.1).
//!
//! Three header lines, a column-name line, then one record per angular stop and head:
//!
//! ```text
//! C:\Data Collection\36in scan set2 raw.csv
//! 10/26/2006,08:28:,PM
//! Image file type:,PNG
//! Stop #,Front/Rear,Angular Stop,Distance Traveled,Roll Angle,Pitch Angle,Tactile Probe Measurement
//! 1,F,0,5.74E-01,-1.13E+00,-2.54E-01,9.94E-01
//! 1,R,0,5.74E-01,-1.13E+00,-2.54E-01,9.00E-01
//! ```
//!
//! `Distance Traveled` is the increment logged by the axial encoder since the previous stop,
//! inches; `Roll Angle` and `Pitch Angle` are the accelerometer's, degrees; the tactile probe
//! measurement is the rack travel, inches (a logged zero, or an empty cell, is a missed reading).

use std::path::Path;

use laserprof_stats::text_table::{
    InputLimits, Record, TableFormat, parse_records, read_text_file,
};

use crate::error::Error;
use crate::image_name::ImageType;
use crate::ring::Head;

/// The three header lines of a raw data file.
#[derive(Debug, Clone, PartialEq)]
pub struct RawHeader {
    /// The file name and path the robot wrote (first line).
    pub path: String,
    /// The date and time as written (second line, its cells joined by spaces).
    pub date_time: String,
    /// The image file type (third line).
    pub image_type: ImageType,
}

/// One record of a raw data file: one head at one angular stop of one robot stop.
#[derive(Debug, Clone, PartialEq)]
pub struct RawRecord {
    /// 1-based line number in the file it was read from (0 when made in memory).
    pub line: usize,
    /// Robot stop number.
    pub stop: u32,
    /// Front or rear head.
    pub head: Head,
    /// Stepper angular stop (0-based).
    pub angular_stop: u32,
    /// Distance travelled since the previous stop, inches.
    pub distance_traveled_in: f64,
    /// Robot roll from the accelerometer, degrees.
    pub roll_deg: f64,
    /// Robot pitch from the accelerometer, degrees.
    pub pitch_deg: f64,
    /// Tactile probe rack travel, inches; `None` when the cell is empty.
    pub tactile_in: Option<f64>,
}

/// A whole raw data file.
#[derive(Debug, Clone, PartialEq)]
pub struct RawScan {
    /// The header lines.
    pub header: RawHeader,
    /// The records in file order.
    pub records: Vec<RawRecord>,
}

/// The column names of the dissertation's record table, in order.
pub const RAW_COLUMNS: [&str; 7] = [
    "Stop #",
    "Front/Rear",
    "Angular Stop",
    "Distance Traveled",
    "Roll Angle",
    "Pitch Angle",
    "Tactile Probe Measurement",
];

fn squash(s: &str) -> String {
    s.chars()
        .filter(|c| !c.is_whitespace())
        .flat_map(char::to_lowercase)
        .collect()
}

/// Parses a raw data file (dissertation Table 6.1). `file` names it in error messages.
///
/// # Errors
/// [`Error::Input`] for text past a limit of [`InputLimits`] or not CSV; [`Error::ScanFile`]
/// naming the line (and column) of the first problem: a missing header line, an unknown image
/// type, wrong or extra column names, a record with more cells than the columns (or fewer
/// than six: only the tactile cell may be left off), a cell that is not a number, an unknown
/// head letter, a non-finite value, or no records at all.
pub fn parse_raw_scan(text: &str, file: &Path) -> Result<RawScan, Error> {
    let err = |line: usize, message: String| Error::ScanFile {
        file: file.to_path_buf(),
        line,
        message,
    };
    let records = parse_records(text, &file.display().to_string(), &TableFormat::default())?;
    let mut rows = records.into_iter();
    let mut next_row = |what: &str| -> Result<(usize, Record), Error> {
        let row = rows
            .next()
            .ok_or_else(|| err(0, format!("file ends before the {what}")))?;
        Ok((row.line as usize, row))
    };
    let (_, path_row) = next_row("path line (line 1)")?;
    let path = path_row.cells.join(",");
    let (_, date_row) = next_row("date/time line (line 2)")?;
    let date_time = date_row
        .cells
        .iter()
        .map(String::as_str)
        .filter(|c| !c.is_empty())
        .collect::<Vec<_>>()
        .join(" ");
    let (line, type_row) = next_row("image type line (line 3)")?;
    let label = type_row.cell(0);
    if !squash(label).starts_with("imagefiletype") {
        return Err(err(
            line,
            format!("expected 'Image file type:', found '{label}'"),
        ));
    }
    let type_cell = type_row.cell(1);
    let image_type = ImageType::from_name(type_cell).ok_or_else(|| {
        err(
            line,
            format!("image file type '{type_cell}' is not BMP, JPG or PNG"),
        )
    })?;
    let (line, names) = next_row("column-name line (line 4)")?;
    for (i, expected) in RAW_COLUMNS.iter().enumerate() {
        let found = names.cell(i);
        if squash(found) != squash(expected) {
            return Err(err(
                line,
                format!("column {} is '{found}': expected '{expected}'", i + 1),
            ));
        }
    }
    if names.cells.len() > RAW_COLUMNS.len() {
        return Err(err(
            line,
            format!(
                "{} column names: expected 7 ({})",
                names.cells.len(),
                RAW_COLUMNS.join(", ")
            ),
        ));
    }
    let mut records = Vec::new();
    for row in rows {
        let line = row.line as usize;
        // The tactile cell may be left off; any other width is a malformed record.
        if !(6..=RAW_COLUMNS.len()).contains(&row.cells.len()) {
            return Err(err(
                line,
                format!(
                    "{} cells: expected 7 ({})",
                    row.cells.len(),
                    RAW_COLUMNS.join(", ")
                ),
            ));
        }
        let cell = |i: usize| row.cell(i);
        let col_err = |i: usize, what: &str| {
            err(
                line,
                format!(
                    "column {} ({}) is '{}': expected {what}",
                    i + 1,
                    RAW_COLUMNS[i],
                    cell(i)
                ),
            )
        };
        let number = |i: usize| -> Result<f64, Error> {
            let v: f64 = cell(i).parse().map_err(|_| col_err(i, "a number"))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(col_err(i, "a finite number"))
            }
        };
        let stop: u32 = cell(0)
            .parse()
            .map_err(|_| col_err(0, "a whole stop number"))?;
        let head_cell = cell(1);
        let mut chars = head_cell.chars();
        let head = match (chars.next(), chars.next()) {
            (Some(c), None) => Head::from_letter(c),
            _ => None,
        }
        .ok_or_else(|| col_err(1, "F (front) or R (rear)"))?;
        let angular_stop: u32 = cell(2)
            .parse()
            .map_err(|_| col_err(2, "a whole angular stop number"))?;
        let tactile_in = if cell(6).is_empty() {
            None
        } else {
            Some(number(6)?)
        };
        records.push(RawRecord {
            line,
            stop,
            head,
            angular_stop,
            distance_traveled_in: number(3)?,
            roll_deg: number(4)?,
            pitch_deg: number(5)?,
            tactile_in,
        });
    }
    if records.is_empty() {
        return Err(err(line, "no records after the column-name line".into()));
    }
    Ok(RawScan {
        header: RawHeader {
            path,
            date_time,
            image_type,
        },
        records,
    })
}

/// Reads and parses the raw data file at `path` (see [`parse_raw_scan`]) within the default
/// [`InputLimits`].
///
/// # Errors
/// [`Error::Input`] when the file cannot be read, passes a limit or is not text, else as
/// [`parse_raw_scan`].
pub fn read_raw_scan(path: &Path) -> Result<RawScan, Error> {
    let text = read_text_file(path, &InputLimits::default())?;
    parse_raw_scan(&text, path)
}

/// Writes a raw data file in the dissertation's layout (numbers in the dissertation's `5.74E-01`
/// style with full precision so that parsing gives the same values back).
pub fn write_raw_scan(scan: &RawScan) -> String {
    let mut out = String::new();
    let h = &scan.header;
    out.push_str(&csv_cell(&h.path));
    out.push('\n');
    out.push_str(&csv_cell(&h.date_time));
    out.push('\n');
    out.push_str("Image file type:,");
    out.push_str(&h.image_type.extension().to_ascii_uppercase());
    out.push('\n');
    out.push_str(&RAW_COLUMNS.join(","));
    out.push('\n');
    for r in &scan.records {
        let tactile = r.tactile_in.map_or(String::new(), sci);
        out.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            r.stop,
            r.head.letter(),
            r.angular_stop,
            sci(r.distance_traveled_in),
            sci(r.roll_deg),
            sci(r.pitch_deg),
            tactile
        ));
    }
    out
}

fn sci(v: f64) -> String {
    format!("{v:E}")
}

fn csv_cell(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scan_layout::ScanLayout;
    use crate::test_support::{SEED_TABLE, seed_table_with_line as with_line};

    #[test]
    fn seed_table_6_1_parses_and_round_trips() {
        let scan = parse_raw_scan(SEED_TABLE, Path::new("t.csv")).unwrap();
        assert!(scan.header.path.ends_with("36in scan set2 raw.csv"));
        assert_eq!(scan.header.date_time, "10/26/2006 08:28: PM");
        assert_eq!(scan.header.image_type, ImageType::Png);
        assert_eq!(scan.records.len(), 10);
        let r = &scan.records[3];
        assert_eq!((r.stop, r.head, r.angular_stop), (1, Head::Rear, 1));
        assert_eq!(r.tactile_in, Some(0.902));
        assert_eq!(r.roll_deg, -1.13);
        assert_eq!(r.line, 8);
        let again = parse_raw_scan(&write_raw_scan(&scan), Path::new("t2.csv")).unwrap();
        // Line numbers are the same because the layout is the same.
        assert_eq!(again, scan);
        let layout = ScanLayout::new(&scan, Path::new("t.csv"), None).unwrap();
        assert_eq!(layout.stops.len(), 1);
        assert_eq!(layout.stops_per_rev, 5);
        assert_eq!(layout.missing_records(), 0);
        assert_eq!(layout.record(0, Head::Rear, 4), Some(9));
    }

    #[test]
    fn exact_values_round_trip() {
        let mut scan = parse_raw_scan(SEED_TABLE, Path::new("t.csv")).unwrap();
        scan.records[0].tactile_in = Some(std::f64::consts::PI / 3.0);
        scan.records[1].tactile_in = None;
        scan.records[0].distance_traveled_in = 0.1 + 0.2;
        let again = parse_raw_scan(&write_raw_scan(&scan), Path::new("t.csv")).unwrap();
        assert_eq!(
            again.records[0].tactile_in,
            Some(std::f64::consts::PI / 3.0)
        );
        assert_eq!(again.records[1].tactile_in, None);
        assert_eq!(again.records[0].distance_traveled_in, 0.1 + 0.2);
    }

    #[test]
    fn bad_records_name_their_line_and_column() {
        let e = parse_raw_scan(
            &with_line(7, "1,X,1,5.74E-01,-1.13E+00,-2.54E-01,1.01E+00"),
            Path::new("s.csv"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("s.csv:7"), "{e}");
        assert!(
            e.contains("column 2") && e.contains("F (front) or R (rear)"),
            "{e}"
        );
        let e = parse_raw_scan(
            &with_line(9, "1,F,2,5.74E-01,NaN,-2.54E-01,1.01E+00"),
            Path::new("s.csv"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("s.csv:9") && e.contains("Roll Angle"), "{e}");
        let e = parse_raw_scan(&with_line(4, "Stop,Head,Angle"), Path::new("s.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("s.csv:4") && e.contains("Stop #"), "{e}");
        let e = parse_raw_scan(&with_line(3, "Image file type:,TGA"), Path::new("s.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("TGA"), "{e}");
        let header_only: String = SEED_TABLE.lines().take(4).collect::<Vec<_>>().join("\n");
        assert!(
            parse_raw_scan(&header_only, Path::new("s.csv"))
                .unwrap_err()
                .to_string()
                .contains("no records")
        );
        assert!(parse_raw_scan("", Path::new("s.csv")).is_err());
    }

    #[test]
    fn a_record_with_an_extra_cell_is_refused() {
        let e = parse_raw_scan(
            &with_line(6, "1,R,0,5.74E-01,-1.13E+00,-2.54E-01,9.00E-01,7"),
            Path::new("s.csv"),
        )
        .unwrap_err()
        .to_string();
        assert_eq!(
            e,
            format!("s.csv:6: 8 cells: expected 7 ({})", RAW_COLUMNS.join(", "))
        );
    }

    #[test]
    fn a_record_with_missing_cells_is_refused() {
        let e = parse_raw_scan(
            &with_line(6, "1,R,0,5.74E-01,-1.13E+00"),
            Path::new("s.csv"),
        )
        .unwrap_err()
        .to_string();
        assert_eq!(
            e,
            format!("s.csv:6: 5 cells: expected 7 ({})", RAW_COLUMNS.join(", "))
        );
    }

    #[test]
    fn an_extra_column_name_is_refused() {
        let names = format!("{},Notes", RAW_COLUMNS.join(","));
        let e = parse_raw_scan(&with_line(4, &names), Path::new("s.csv"))
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            format!(
                "s.csv:4: 8 column names: expected 7 ({})",
                RAW_COLUMNS.join(", ")
            )
        );
    }

    #[test]
    fn an_infinite_tactile_reading_names_line_and_column() {
        let e = parse_raw_scan(
            &with_line(5, "1,F,0,5.74E-01,-1.13E+00,-2.54E-01,inf"),
            Path::new("s.csv"),
        )
        .unwrap_err()
        .to_string();
        assert_eq!(
            e,
            "s.csv:5: column 7 (Tactile Probe Measurement) is 'inf': expected a finite number"
        );
    }

    #[test]
    fn a_binary_raw_file_is_not_text() {
        let e = parse_raw_scan("C:\\scan.csv\n\0\0", Path::new("s.csv"))
            .unwrap_err()
            .to_string();
        assert_eq!(e, "s.csv: not a text/CSV file (it holds NUL bytes)");
    }
}
