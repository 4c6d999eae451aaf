//! Numeric columns from a CSV file with a header row, with errors that name the file, the line
//! and the column of a bad cell (the tools' input format).
//!
//! The file is read by [`TextTable`]: within its limits, strictly (distinct, non-empty column
//! names; every row as wide as the header), blank rows skipped, cells trimmed, at least one
//! data row. A number must be finite. Line numbers are the file's, 1-based, the header being
//! line 1.
//!
//! ```
//! use laserprof_stats::CsvTable;
//! let table = CsvTable::from_reader("pixel, distance_in\n310.2, 4.5\n\n512.7, 5.0\n".as_bytes(), "jig.csv")
//!     .unwrap();
//! assert_eq!(table.column("distance_in").unwrap(), [4.5, 5.0]);
//! let err = table.column("radius").unwrap_err();
//! assert_eq!(err.to_string(), "jig.csv:1: no column 'radius' (columns: pixel, distance_in)");
//! ```

use std::path::Path;

use crate::StatsError;
use crate::text_table::{InputLimits, TableFormat, TextTable, read_text};

/// A CSV file with a header row, held as text cells.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvTable {
    table: TextTable,
}

impl CsvTable {
    /// Reads the file at `path`.
    ///
    /// # Errors
    /// [`StatsError::Input`] when the file cannot be opened or read, passes a limit of
    /// [`InputLimits`], is not text, is malformed (an empty or duplicated column name, a row
    /// wider or narrower than the header), has no header row or no data rows.
    pub fn read(path: &Path) -> Result<Self, StatsError> {
        Self::new(TextTable::read(path, &TableFormat::default())?)
    }

    /// Reads CSV text from `reader`; `source` names it in error messages.
    ///
    /// # Errors
    /// As [`CsvTable::read`].
    pub fn from_reader<R: std::io::Read>(reader: R, source: &str) -> Result<Self, StatsError> {
        let text = read_text(reader, source, &InputLimits::default())?;
        Self::new(TextTable::parse(&text, source, &TableFormat::default())?)
    }

    fn new(table: TextTable) -> Result<Self, StatsError> {
        table.require_rows()?;
        Ok(Self { table })
    }

    /// The column names, in file order.
    #[must_use]
    pub fn headers(&self) -> &[String] {
        self.table.headers()
    }

    /// The numbers of column `name`, one per data row.
    ///
    /// # Errors
    /// [`StatsError::Input`] for an unknown column (listing the columns), or naming the line
    /// and column of an empty, non-numeric or non-finite cell.
    pub fn column(&self, name: &str) -> Result<Vec<f64>, StatsError> {
        let index = self.table.require_column(name)?;
        let numbers = self
            .table
            .rows()
            .iter()
            .map(|row| self.table.number(row, index))
            .collect::<Result<_, _>>()?;
        Ok(numbers)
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
            message("x,y\n1,\n", "y"),
            "t.csv:2: column 2 'y': empty cell; expected a number"
        );
        assert_eq!(
            message("x,y\n1,inf\n", "y"),
            "t.csv:2: column 2 'y': 'inf' is not a finite number"
        );
        assert_eq!(
            message("x,y\n1,2\n", "z"),
            "t.csv:1: no column 'z' (columns: x, y)"
        );
    }

    #[test]
    fn a_row_with_a_missing_cell_is_refused_when_read() {
        assert_eq!(
            table("x,y\n1,2\n3\n").unwrap_err().to_string(),
            "t.csv:3: column 2 'y': missing cell: the row has 1 cells, the table 2 columns"
        );
    }

    #[test]
    fn a_duplicated_column_is_refused_not_read_first() {
        assert_eq!(
            table("x,y,x\n1,2,3\n").unwrap_err().to_string(),
            "t.csv:1: column 3 'x': duplicated column name (also column 1)"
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
                .starts_with("no/such/file.csv: cannot open: "),
            "{missing}"
        );
    }

    #[cfg(unix)]
    #[test]
    fn a_device_of_zeros_is_not_text() {
        let err = CsvTable::read(Path::new("/dev/zero")).unwrap_err();
        assert_eq!(
            err.to_string(),
            "/dev/zero: not a text/CSV file (it holds NUL bytes)"
        );
    }
}
