//! Numeric columns from a CSV file with a header row, with errors that name the file, the line
//! and the column of a bad cell (the tools' input format).
//!
//! Cells are trimmed; rows whose cells are all empty are skipped; rows may have fewer or more
//! cells than the header (a missing cell is an error only when its column is asked for). A
//! number must be finite. Line numbers are the file's, 1-based, the header being line 1.
//!
//! ```
//! use laserprof_stats::CsvTable;
//! let table = CsvTable::from_reader("pixel, distance_in\n310.2, 4.5\n\n512.7, 5.0\n".as_bytes(), "jig.csv")
//!     .unwrap();
//! assert_eq!(table.column("distance_in").unwrap(), [4.5, 5.0]);
//! let err = table.column("radius").unwrap_err();
//! assert_eq!(err.to_string(), "jig.csv: no column 'radius' (columns: pixel, distance_in)");
//! ```

use std::path::Path;

use crate::StatsError;

/// A CSV file with a header row, held as text cells.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvTable {
    /// The file's name as the error messages give it.
    source: String,
    headers: Vec<String>,
    /// (line number, cells) per data row.
    rows: Vec<(u64, Vec<String>)>,
}

fn reader_builder() -> csv::ReaderBuilder {
    let mut builder = csv::ReaderBuilder::new();
    builder
        .has_headers(true)
        .flexible(true)
        .trim(csv::Trim::All);
    builder
}

fn data_error(message: String) -> StatsError {
    StatsError::Data(message)
}

impl CsvTable {
    /// Reads the file at `path`.
    ///
    /// # Errors
    /// [`StatsError::Data`] when the file cannot be opened or read, is malformed, has no
    /// header row or no data rows.
    pub fn read(path: &Path) -> Result<Self, StatsError> {
        let source = path.display().to_string();
        let reader = reader_builder()
            .from_path(path)
            .map_err(|e| data_error(format!("cannot open {source}: {e}")))?;
        Self::from_csv(reader, source)
    }

    /// Reads CSV text from `reader`; `source` names it in error messages.
    ///
    /// # Errors
    /// As [`CsvTable::read`].
    pub fn from_reader<R: std::io::Read>(reader: R, source: &str) -> Result<Self, StatsError> {
        Self::from_csv(reader_builder().from_reader(reader), source.to_string())
    }

    fn from_csv<R: std::io::Read>(
        mut reader: csv::Reader<R>,
        source: String,
    ) -> Result<Self, StatsError> {
        let headers: Vec<String> = reader
            .headers()
            .map_err(|e| data_error(format!("{source}: cannot read the header row: {e}")))?
            .iter()
            .map(str::to_string)
            .collect();
        if headers.iter().all(String::is_empty) {
            return Err(data_error(format!(
                "{source}: empty file; expected a header row naming the columns"
            )));
        }
        let mut rows = Vec::new();
        for record in reader.records() {
            let record = record.map_err(|e| data_error(format!("{source}: malformed CSV: {e}")))?;
            let line = record.position().map_or(0, |p| p.line());
            if record.iter().all(str::is_empty) {
                continue;
            }
            rows.push((line, record.iter().map(str::to_string).collect()));
        }
        if rows.is_empty() {
            return Err(data_error(format!(
                "{source}: no data rows after the header"
            )));
        }
        Ok(Self {
            source,
            headers,
            rows,
        })
    }

    /// The column names, in file order.
    #[must_use]
    pub fn headers(&self) -> &[String] {
        &self.headers
    }

    /// The numbers of column `name`, one per data row.
    ///
    /// # Errors
    /// [`StatsError::Data`] for an unknown column (listing the columns), or naming the line and
    /// column of a missing, empty or non-finite cell.
    pub fn column(&self, name: &str) -> Result<Vec<f64>, StatsError> {
        let source = &self.source;
        let Some(index) = self.headers.iter().position(|h| h == name) else {
            return Err(data_error(format!(
                "{source}: no column '{name}' (columns: {})",
                self.headers.join(", ")
            )));
        };
        self.rows
            .iter()
            .map(|(line, cells)| {
                let Some(cell) = cells.get(index) else {
                    return Err(data_error(format!(
                        "{source} line {line}, column '{name}': missing cell (the row has {} of {} cells)",
                        cells.len(),
                        self.headers.len()
                    )));
                };
                if cell.is_empty() {
                    return Err(data_error(format!(
                        "{source} line {line}, column '{name}': empty cell; expected a number"
                    )));
                }
                match cell.parse::<f64>() {
                    Ok(v) if v.is_finite() => Ok(v),
                    _ => Err(data_error(format!(
                        "{source} line {line}, column '{name}': '{cell}' is not a finite number"
                    ))),
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> Result<CsvTable, StatsError> {
        CsvTable::from_reader(text.as_bytes(), "t.csv")
    }

    #[test]
    fn columns_are_read_with_blank_rows_skipped() {
        let t = table("x,y\n1,2\n,\n 3 , 4.5 \n").unwrap();
        assert_eq!(t.headers(), ["x", "y"]);
        assert_eq!(t.column("x").unwrap(), [1.0, 3.0]);
        assert_eq!(t.column("y").unwrap(), [2.0, 4.5]);
    }

    #[test]
    fn bad_cells_name_their_line_and_column() {
        let message =
            |text: &str, col: &str| table(text).unwrap().column(col).unwrap_err().to_string();
        assert_eq!(
            message("x,y\n1,2\n3\n", "y"),
            "t.csv line 3, column 'y': missing cell (the row has 1 of 2 cells)"
        );
        assert_eq!(
            message("x,y\n1,\n", "y"),
            "t.csv line 2, column 'y': empty cell; expected a number"
        );
        assert_eq!(
            message("x,y\n1,inf\n", "y"),
            "t.csv line 2, column 'y': 'inf' is not a finite number"
        );
        assert_eq!(
            message("x,y\n1,2\n", "z"),
            "t.csv: no column 'z' (columns: x, y)"
        );
    }

    #[test]
    fn empty_files_and_missing_files_are_errors() {
        assert_eq!(
            table("").unwrap_err().to_string(),
            "t.csv: empty file; expected a header row naming the columns"
        );
        assert_eq!(
            table("x,y\n\n").unwrap_err().to_string(),
            "t.csv: no data rows after the header"
        );
        let missing = CsvTable::read(Path::new("no/such/file.csv")).unwrap_err();
        assert!(
            missing
                .to_string()
                .starts_with("cannot open no/such/file.csv: "),
            "{missing}"
        );
    }
}
