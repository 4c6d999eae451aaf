//! The one way every laserprof reader takes in a text table: read within limits, refuse what
//! is not text, parse CSV strictly, and name the file, the line (1-based) and the column of
//! every problem.
//!
//! **Limits** ([`InputLimits`], defaults generous for real data): a file of at most
//! [`MAX_FILE_BYTES`] (256 MiB), lines of at most [`MAX_LINE_BYTES`] (1 MiB) and at most
//! [`MAX_RECORDS`] (10 million) records. Reading stops at the first limit passed, so a file that
//! never ends (a device, a FIFO fed forever) ends with an error, not with the memory used up.
//!
//! **Text**: a NUL byte anywhere, or bytes that are not UTF-8 within the first
//! [`TEXT_PROBE_BYTES`], make the file "not a text/CSV file"; invalid UTF-8 further on is an
//! error naming its line.
//!
//! **Tables** ([`TextTable::parse`]): cells are trimmed; blank rows are skipped (and, when
//! [`TableFormat::comments`] is set, lines starting with `#`); a header's column names must be
//! non-empty and distinct (ignoring ASCII case, since readers look some up that way); every row
//! has exactly as many cells as the header (or, without a header, as the first row).
//!
//! ```
//! use laserprof_stats::text_table::{TableFormat, TextTable};
//! let text = "pixel, distance_in\n310.2, 4.5\n\n512.7, inf\n";
//! let table = TextTable::parse(text, "jig.csv", &TableFormat::default()).unwrap();
//! let column = table.require_column("distance_in").unwrap();
//! assert_eq!(table.number(&table.rows()[0], column).unwrap(), 4.5);
//! let err = table.number(&table.rows()[1], column).unwrap_err();
//! assert_eq!(err.to_string(), "jig.csv:4: column 2 'distance_in': 'inf' is not a finite number");
//! let err = TextTable::parse("x,x\n1,2\n", "d.csv", &TableFormat::default()).unwrap_err();
//! assert_eq!(err.to_string(), "d.csv:1: column 2 'x': duplicated column name (also column 1)");
//! ```

use std::fmt;
use std::io::Read;
use std::path::Path;

/// Largest file read, in bytes (256 MiB).
pub const MAX_FILE_BYTES: u64 = 256 * 1024 * 1024;
/// Longest line read, in bytes (1 MiB).
pub const MAX_LINE_BYTES: usize = 1024 * 1024;
/// Most records (rows, the header included) read from one file.
pub const MAX_RECORDS: usize = 10_000_000;
/// How far into a file invalid UTF-8 makes it "not a text/CSV file" rather than a bad line.
pub const TEXT_PROBE_BYTES: usize = 8 * 1024;

/// Bounds on what one input file may hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InputLimits {
    /// Largest file, bytes.
    pub max_file_bytes: u64,
    /// Longest line, bytes (without its line end).
    pub max_line_bytes: usize,
    /// Most records, the header included.
    pub max_records: usize,
}

impl Default for InputLimits {
    /// [`MAX_FILE_BYTES`], [`MAX_LINE_BYTES`] and [`MAX_RECORDS`].
    fn default() -> Self {
        Self {
            max_file_bytes: MAX_FILE_BYTES,
            max_line_bytes: MAX_LINE_BYTES,
            max_records: MAX_RECORDS,
        }
    }
}

/// A problem with an input file, naming the file and, when known, the line and the column.
///
/// Displayed as `FILE: message`, `FILE:LINE: message` or `FILE:LINE: column N 'NAME': message`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputError {
    /// The file (or `stdin`) as the caller named it.
    pub source_name: String,
    /// 1-based line, when the problem has one.
    pub line: Option<u64>,
    /// 1-based column index and its name (empty without a header), when the problem has one.
    pub column: Option<(usize, String)>,
    /// What was wrong and what was expected.
    pub message: String,
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.source_name)?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        match &self.column {
            Some((index, name)) if name.is_empty() => write!(f, ": column {index}")?,
            Some((index, name)) => write!(f, ": column {index} '{name}'")?,
            None => {}
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for InputError {}

impl InputError {
    /// A problem with the whole file.
    pub fn file(source_name: &str, message: impl Into<String>) -> Self {
        Self {
            source_name: source_name.to_string(),
            line: None,
            column: None,
            message: message.into(),
        }
    }

    /// A problem on one line.
    pub fn line(source_name: &str, line: u64, message: impl Into<String>) -> Self {
        Self {
            line: Some(line),
            ..Self::file(source_name, message)
        }
    }

    /// A problem in one cell; `index` is 0-based, `name` the column's header (or empty).
    pub fn cell(
        source_name: &str,
        line: u64,
        index: usize,
        name: &str,
        message: impl Into<String>,
    ) -> Self {
        Self {
            column: Some((index + 1, name.to_string())),
            ..Self::line(source_name, line, message)
        }
    }
}

/// Checks text as it arrives: the limits, NUL bytes and line lengths.
struct TextCheck<'a> {
    source_name: &'a str,
    limits: InputLimits,
    bytes: u64,
    line: u64,
    line_bytes: usize,
}

impl<'a> TextCheck<'a> {
    fn new(source_name: &'a str, limits: InputLimits) -> Self {
        Self {
            source_name,
            limits,
            bytes: 0,
            line: 1,
            line_bytes: 0,
        }
    }

    fn feed(&mut self, chunk: &[u8]) -> Result<(), InputError> {
        self.bytes += chunk.len() as u64;
        if self.bytes > self.limits.max_file_bytes {
            return Err(InputError::file(
                self.source_name,
                format!(
                    "larger than {} bytes (the file size limit)",
                    self.limits.max_file_bytes
                ),
            ));
        }
        if chunk.contains(&0) {
            return Err(not_text(self.source_name, "it holds NUL bytes"));
        }
        for piece in chunk.split_inclusive(|&b| b == b'\n') {
            let ends_line = piece.last() == Some(&b'\n');
            self.line_bytes += piece.len() - usize::from(ends_line);
            if self.line_bytes > self.limits.max_line_bytes {
                return Err(InputError::line(
                    self.source_name,
                    self.line,
                    format!(
                        "longer than {} bytes (the line length limit)",
                        self.limits.max_line_bytes
                    ),
                ));
            }
            if ends_line {
                self.line += 1;
                self.line_bytes = 0;
            }
        }
        Ok(())
    }
}

fn not_text(source_name: &str, why: &str) -> InputError {
    InputError::file(source_name, format!("not a text/CSV file ({why})"))
}

/// `bytes` as text, or why they are not text.
fn into_text(bytes: Vec<u8>, source_name: &str) -> Result<String, InputError> {
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        if at < TEXT_PROBE_BYTES {
            return not_text(source_name, "it is not UTF-8");
        }
        let bytes = e.as_bytes();
        let line = 1 + bytes[..at].iter().filter(|&&b| b == b'\n').count() as u64;
        InputError::line(source_name, line, "invalid UTF-8: expected text")
    })
}

/// Reads all of `reader` as text within `limits`; `source_name` names it in errors. Works for
/// pipes and standard input: nothing but the bytes read is relied on.
///
/// # Errors
/// [`InputError`] when reading fails, a limit is passed (reading stops there), or the bytes
/// are not text.
pub fn read_text<R: Read>(
    mut reader: R,
    source_name: &str,
    limits: &InputLimits,
) -> Result<String, InputError> {
    let mut check = TextCheck::new(source_name, *limits);
    let mut bytes = Vec::new();
    let mut chunk = vec![0u8; 64 * 1024];
    loop {
        let n = match reader.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(InputError::file(source_name, format!("cannot read: {e}"))),
        };
        check.feed(&chunk[..n])?;
        bytes.extend_from_slice(&chunk[..n]);
    }
    into_text(bytes, source_name)
}

/// Reads the file at `path` as text within `limits` (see [`read_text`]); a regular file larger
/// than the limit is refused before it is read.
///
/// # Errors
/// [`InputError`] naming the file when it cannot be opened or read, passes a limit or is not
/// text.
pub fn read_text_file(path: &Path, limits: &InputLimits) -> Result<String, InputError> {
    let source_name = path.display().to_string();
    let file = std::fs::File::open(path)
        .map_err(|e| InputError::file(&source_name, format!("cannot open: {e}")))?;
    if let Ok(meta) = file.metadata()
        && meta.is_file()
        && meta.len() > limits.max_file_bytes
    {
        return Err(InputError::file(
            &source_name,
            format!(
                "{} bytes, larger than {} bytes (the file size limit)",
                meta.len(),
                limits.max_file_bytes
            ),
        ));
    }
    read_text(file, &source_name, limits)
}

/// Whether a table's first row names its columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeaderRow {
    /// The first row is the header.
    Required,
    /// The first row is the header unless every one of its cells is a number.
    UnlessNumeric,
    /// No header: every row is data.
    Absent,
}

/// How a table is laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TableFormat {
    /// Whether the first row names the columns.
    pub header: HeaderRow,
    /// Whether lines starting with `#` are comments.
    pub comments: bool,
    /// The bounds checked again on text handed over in memory.
    pub limits: InputLimits,
}

impl Default for TableFormat {
    /// A required header, no comments, the default limits.
    fn default() -> Self {
        Self {
            header: HeaderRow::Required,
            comments: false,
            limits: InputLimits::default(),
        }
    }
}

impl TableFormat {
    /// This format with `#` comment lines.
    #[must_use]
    pub fn with_comments(self) -> Self {
        Self {
            comments: true,
            ..self
        }
    }

    /// This format with `header`.
    #[must_use]
    pub fn with_header(self, header: HeaderRow) -> Self {
        Self { header, ..self }
    }
}

/// One CSV record: its line and its trimmed cells.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Record {
    /// 1-based line of the record's start.
    pub line: u64,
    /// The cells, trimmed.
    pub cells: Vec<String>,
}

impl Record {
    /// Cell `index` (0-based), empty when the record is shorter.
    pub fn cell(&self, index: usize) -> &str {
        self.cells.get(index).map_or("", String::as_str)
    }
}

/// The CSV records of `text`, any number of cells each, blank rows (and with
/// [`TableFormat::comments`], `#` lines) skipped. `format.header` is not looked at.
///
/// # Errors
/// [`InputError`] naming `source_name` (and the line) when the text passes a limit of
/// `format.limits`, holds a NUL byte, or is not CSV.
pub fn parse_records(
    text: &str,
    source_name: &str,
    format: &TableFormat,
) -> Result<Vec<Record>, InputError> {
    TextCheck::new(source_name, format.limits).feed(text.as_bytes())?;
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .comment(format.comments.then_some(b'#'))
        .from_reader(text.as_bytes());
    let mut records = Vec::new();
    let mut lines = LineCounter::new(text);
    for record in reader.records() {
        let record = record.map_err(|e| {
            let line = e.position().map_or(0, |p| lines.line_at(p.byte()));
            InputError::line(source_name, line, format!("not CSV: {e}"))
        })?;
        let line = record.position().map_or(0, |p| lines.line_at(p.byte()));
        if record.iter().all(str::is_empty) {
            continue;
        }
        if records.len() == format.limits.max_records {
            return Err(InputError::line(
                source_name,
                line,
                format!(
                    "more than {} records (the record limit)",
                    format.limits.max_records
                ),
            ));
        }
        records.push(Record {
            line,
            cells: record.iter().map(str::to_string).collect(),
        });
    }
    Ok(records)
}

/// The 1-based line of a record from its position, for positions that only grow. The csv
/// crate's own line numbers do not count the blank lines it skips, so lines are counted here.
struct LineCounter<'a> {
    text: &'a [u8],
    byte: usize,
    line: u64,
}

impl<'a> LineCounter<'a> {
    fn new(text: &'a str) -> Self {
        Self {
            text: text.as_bytes(),
            byte: 0,
            line: 1,
        }
    }

    fn line_at(&mut self, byte: u64) -> u64 {
        let mut byte = usize::try_from(byte).map_or(self.text.len(), |b| b.min(self.text.len()));
        // A record's position is where the reader started looking for it: before the blank
        // lines it skipped.
        while self
            .text
            .get(byte)
            .is_some_and(|b| matches!(b, b'\n' | b'\r'))
        {
            byte += 1;
        }
        if byte > self.byte {
            // Line ends as the csv reader ends records: `\n`, `\r\n` (one end) or a lone `\r`.
            // A counted stretch ends after a run of them, so no `\r\n` is split between two.
            let text = self.text;
            let ends = (self.byte..byte)
                .filter(|&i| match text[i] {
                    b'\n' => true,
                    b'\r' => text.get(i + 1) != Some(&b'\n'),
                    _ => false,
                })
                .count();
            self.line += ends as u64;
            self.byte = byte;
        }
        self.line
    }
}

/// A CSV table read strictly: named, distinct columns and rows of the header's width.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TextTable {
    source_name: String,
    /// The header's line; `None` without a header.
    header_line: Option<u64>,
    headers: Vec<String>,
    rows: Vec<Record>,
}

impl TextTable {
    /// Reads the file at `path` and parses it (see [`TextTable::parse`]).
    ///
    /// # Errors
    /// As [`read_text_file`] and [`TextTable::parse`].
    pub fn read(path: &Path, format: &TableFormat) -> Result<Self, InputError> {
        let text = read_text_file(path, &format.limits)?;
        Self::parse(&text, &path.display().to_string(), format)
    }

    /// Parses `text`; `source_name` names it in errors. Without a header the columns have
    /// empty names and the first row's width is the table's.
    ///
    /// # Errors
    /// As [`parse_records`], and naming line and column: an empty file where a header is
    /// required, an empty or duplicated column name, a row with more or fewer cells than the
    /// header.
    pub fn parse(text: &str, source_name: &str, format: &TableFormat) -> Result<Self, InputError> {
        let mut rows = parse_records(text, source_name, format)?;
        let has_header = match (format.header, rows.first()) {
            (HeaderRow::Required, None) => {
                return Err(InputError::file(
                    source_name,
                    "empty file; expected a header row naming the columns",
                ));
            }
            (HeaderRow::Required, Some(_)) => true,
            (HeaderRow::UnlessNumeric, Some(first)) => {
                !first.cells.iter().all(|c| c.parse::<f64>().is_ok())
            }
            (HeaderRow::UnlessNumeric | HeaderRow::Absent, _) => false,
        };
        let (header_line, headers) = if has_header {
            let header = rows.remove(0);
            check_names(&header, source_name)?;
            (Some(header.line), header.cells)
        } else {
            let width = rows.first().map_or(0, |r| r.cells.len());
            (None, vec![String::new(); width])
        };
        for row in &rows {
            check_width(row, &headers, source_name)?;
        }
        Ok(Self {
            source_name: source_name.to_string(),
            header_line,
            headers,
            rows,
        })
    }

    /// The name of the file as errors give it.
    pub fn source_name(&self) -> &str {
        &self.source_name
    }

    /// The header's 1-based line; `None` without a header.
    pub fn header_line(&self) -> Option<u64> {
        self.header_line
    }

    /// An error about the header (or, without one, the whole file).
    pub fn header_error(&self, message: impl Into<String>) -> InputError {
        match self.header_line {
            Some(line) => InputError::line(&self.source_name, line, message),
            None => InputError::file(&self.source_name, message),
        }
    }

    /// The column names, in file order (empty names without a header).
    pub fn headers(&self) -> &[String] {
        &self.headers
    }

    /// The data rows, in file order.
    pub fn rows(&self) -> &[Record] {
        &self.rows
    }

    /// The index of column `name` (exact match).
    pub fn column_index(&self, name: &str) -> Option<usize> {
        self.headers.iter().position(|h| h == name)
    }

    /// The index of column `name`.
    ///
    /// # Errors
    /// [`InputError`] naming the file and listing its columns when there is no such column.
    pub fn require_column(&self, name: &str) -> Result<usize, InputError> {
        self.column_index(name).ok_or_else(|| {
            self.header_error(format!(
                "no column '{name}' (columns: {})",
                self.headers.join(", ")
            ))
        })
    }

    /// Succeeds when the header is exactly `expected`, in order.
    ///
    /// # Errors
    /// [`InputError`] naming the file and the header's line, the header found and the one
    /// expected.
    pub fn require_header(&self, expected: &[&str]) -> Result<(), InputError> {
        if self.header_line.is_some() && self.headers == expected {
            return Ok(());
        }
        Err(self.header_error(format!(
            "header '{}': expected `{}`",
            self.headers.join(","),
            expected.join(",")
        )))
    }

    /// Succeeds when the table has a data row.
    ///
    /// # Errors
    /// [`InputError`] naming the file when it has none.
    pub fn require_rows(&self) -> Result<(), InputError> {
        if self.rows.is_empty() {
            return Err(InputError::file(
                &self.source_name,
                "no data rows after the header",
            ));
        }
        Ok(())
    }

    /// An error about cell `index` of `row`, naming file, line and column.
    pub fn cell_error(&self, row: &Record, index: usize, message: impl Into<String>) -> InputError {
        let name = self.headers.get(index).map_or("", String::as_str);
        InputError::cell(&self.source_name, row.line, index, name, message)
    }

    /// The finite number in cell `index` of `row`.
    ///
    /// # Errors
    /// [`InputError`] naming file, line and column for an empty cell, a cell that is not a
    /// number, or NaN or an infinity.
    pub fn number(&self, row: &Record, index: usize) -> Result<f64, InputError> {
        parse_finite(row.cell(index)).map_err(|message| self.cell_error(row, index, message))
    }

    /// As [`TextTable::number`], with an empty cell read as `None`.
    ///
    /// # Errors
    /// As [`TextTable::number`], except for an empty cell.
    pub fn optional_number(&self, row: &Record, index: usize) -> Result<Option<f64>, InputError> {
        if row.cell(index).is_empty() {
            return Ok(None);
        }
        self.number(row, index).map(Some)
    }
}

/// The finite number `cell` holds, or what is wrong with it.
///
/// # Errors
/// A message for an empty cell, a cell that is not a number, or NaN or an infinity.
pub fn parse_finite(cell: &str) -> Result<f64, String> {
    if cell.is_empty() {
        return Err("empty cell; expected a number".into());
    }
    match cell.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("'{cell}' is not a finite number")),
        Err(_) => Err(format!("'{cell}' is not a number")),
    }
}

fn check_names(header: &Record, source_name: &str) -> Result<(), InputError> {
    for (i, name) in header.cells.iter().enumerate() {
        if name.is_empty() {
            return Err(InputError::cell(
                source_name,
                header.line,
                i,
                "",
                "empty column name",
            ));
        }
        if let Some(first) = header.cells[..i]
            .iter()
            .position(|h| h.eq_ignore_ascii_case(name))
        {
            return Err(InputError::cell(
                source_name,
                header.line,
                i,
                name,
                format!("duplicated column name (also column {})", first + 1),
            ));
        }
    }
    Ok(())
}

fn check_width(row: &Record, headers: &[String], source_name: &str) -> Result<(), InputError> {
    let (got, want) = (row.cells.len(), headers.len());
    if got == want {
        return Ok(());
    }
    let index = got.min(want);
    let name = headers.get(index).map_or("", String::as_str);
    let message = if got > want {
        format!("extra cell: the row has {got} cells, the table {want} columns")
    } else {
        format!("missing cell: the row has {got} cells, the table {want} columns")
    };
    Err(InputError::cell(
        source_name,
        row.line,
        index,
        name,
        message,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<TextTable, InputError> {
        TextTable::parse(text, "t.csv", &TableFormat::default())
    }

    fn message(text: &str) -> String {
        parse(text).unwrap_err().to_string()
    }

    #[test]
    fn rows_are_trimmed_and_blank_rows_skipped() {
        let t = parse("x, y\n1,2\n,\n 3 , 4.5 \n").unwrap();
        assert_eq!(t.headers(), ["x", "y"]);
        assert_eq!(t.rows().len(), 2);
        assert_eq!((t.rows()[1].line, t.rows()[1].cell(1)), (4, "4.5"));
    }

    #[test]
    fn a_lone_carriage_return_ends_a_line_as_it_ends_a_record() {
        let t = parse("x,y\r1,2\r\n3,4\r\r5,6\n").unwrap();
        let lines: Vec<u64> = t.rows().iter().map(|r| r.line).collect();
        assert_eq!(lines, [2, 3, 5]);
    }

    #[test]
    fn line_numbers_count_empty_lines_and_quoted_newlines() {
        let t = parse("x,y\n\n\n1,2\r\n\r\n\"a\nb\",3\n5,6\n").unwrap();
        let lines: Vec<u64> = t.rows().iter().map(|r| r.line).collect();
        assert_eq!(lines, [4, 6, 8]);
        let extra = message("x,y\n\n1,2\n\n1,2,3\n");
        assert!(
            extra.starts_with("t.csv:5: ") && extra.contains("extra cell"),
            "{extra}"
        );
    }

    #[test]
    fn duplicated_column_names_are_refused_ignoring_case() {
        assert_eq!(
            message("x,y,X\n1,2,3\n"),
            "t.csv:1: column 3 'X': duplicated column name (also column 1)"
        );
    }

    #[test]
    fn empty_column_names_are_refused() {
        assert_eq!(
            message("x,,y\n1,2,3\n"),
            "t.csv:1: column 2: empty column name"
        );
        assert_eq!(
            message("x,y,\n1,2,3\n"),
            "t.csv:1: column 3: empty column name"
        );
    }

    #[test]
    fn rows_with_extra_cells_are_refused() {
        assert_eq!(
            message("x,y\n1,2\n3,4,5\n"),
            "t.csv:3: column 3: extra cell: the row has 3 cells, the table 2 columns"
        );
    }

    #[test]
    fn rows_with_missing_cells_are_refused() {
        assert_eq!(
            message("x,y\n1,2\n3\n"),
            "t.csv:3: column 2 'y': missing cell: the row has 1 cells, the table 2 columns"
        );
    }

    #[test]
    fn headerless_rows_take_the_first_rows_width() {
        let format = TableFormat::default().with_header(HeaderRow::Absent);
        let err = TextTable::parse("1,2\n3\n", "h.csv", &format).unwrap_err();
        assert_eq!(
            err.to_string(),
            "h.csv:2: column 2: missing cell: the row has 1 cells, the table 2 columns"
        );
    }

    #[test]
    fn a_numeric_first_row_is_data_when_the_header_is_optional() {
        let format = TableFormat::default().with_header(HeaderRow::UnlessNumeric);
        let t = TextTable::parse("1,2\n3,4\n", "h.csv", &format).unwrap();
        assert_eq!(
            (t.headers(), t.rows().len()),
            (&[String::new(), String::new()][..], 2)
        );
        let t = TextTable::parse("a,2\n3,4\n", "h.csv", &format).unwrap();
        assert_eq!((t.headers()[0].as_str(), t.rows().len()), ("a", 1));
    }

    #[test]
    fn an_empty_file_needs_a_header_and_a_header_only_file_has_no_rows() {
        assert_eq!(
            message(""),
            "t.csv: empty file; expected a header row naming the columns"
        );
        let header_only = parse("x,y\n\n").unwrap();
        assert_eq!(
            header_only.require_rows().unwrap_err().to_string(),
            "t.csv: no data rows after the header"
        );
    }

    #[test]
    fn a_header_other_than_the_expected_one_is_named_with_it() {
        let t = parse("x,y\n1,2\n").unwrap();
        assert_eq!(t.require_header(&["x", "y"]), Ok(()));
        assert_eq!(
            t.require_header(&["y", "x"]).unwrap_err().to_string(),
            "t.csv:1: header 'x,y': expected `y,x`"
        );
    }

    #[test]
    fn comment_lines_are_skipped_only_when_asked() {
        let format = TableFormat::default().with_comments();
        let t = TextTable::parse("# note\nx\n1\n", "c.csv", &format).unwrap();
        assert_eq!((t.headers()[0].as_str(), t.rows()[0].line), ("x", 3));
        let plain = parse("# note\nx\n1\n").unwrap();
        assert_eq!(
            (plain.headers(), plain.rows().len()),
            (&["# note".to_string()][..], 2)
        );
    }

    #[test]
    fn cells_that_are_not_finite_numbers_name_line_and_column() {
        let t = parse("x,y\n1,NaN\n2,\n3,abc\n4,-inf\n").unwrap();
        let y = t.require_column("y").unwrap();
        let errors: Vec<String> = t
            .rows()
            .iter()
            .map(|r| t.number(r, y).unwrap_err().to_string())
            .collect();
        assert_eq!(
            errors,
            [
                "t.csv:2: column 2 'y': 'NaN' is not a finite number",
                "t.csv:3: column 2 'y': empty cell; expected a number",
                "t.csv:4: column 2 'y': 'abc' is not a number",
                "t.csv:5: column 2 'y': '-inf' is not a finite number",
            ]
        );
        assert_eq!(t.optional_number(&t.rows()[1], y), Ok(None));
        assert_eq!(
            t.require_column("z").unwrap_err().to_string(),
            "t.csv:1: no column 'z' (columns: x, y)"
        );
    }

    #[test]
    fn nul_bytes_make_a_file_not_text() {
        let err = read_text(&b"x,y\n1,\0\n"[..], "b.bin", &InputLimits::default()).unwrap_err();
        assert_eq!(
            err.to_string(),
            "b.bin: not a text/CSV file (it holds NUL bytes)"
        );
    }

    #[test]
    fn invalid_utf8_early_makes_a_file_not_text_and_later_names_its_line() {
        let limits = InputLimits::default();
        let err = read_text(&b"\x89PNG\r\n\x1a\n"[..], "i.png", &limits).unwrap_err();
        assert_eq!(
            err.to_string(),
            "i.png: not a text/CSV file (it is not UTF-8)"
        );
        let mut late = "x\n1\n".repeat(TEXT_PROBE_BYTES).into_bytes();
        late.extend_from_slice(b"\xff\n");
        let err = read_text(&late[..], "l.csv", &limits).unwrap_err();
        assert_eq!(
            err.to_string(),
            format!(
                "l.csv:{}: invalid UTF-8: expected text",
                2 * TEXT_PROBE_BYTES + 1
            )
        );
    }

    #[test]
    fn a_long_line_stops_reading_at_the_line_limit() {
        let limits = InputLimits {
            max_line_bytes: 10,
            ..InputLimits::default()
        };
        // An endless line: reading must stop at the limit, not run out of memory.
        let endless = std::io::repeat(b'7');
        let err = read_text(endless, "stdin", &limits).unwrap_err();
        assert_eq!(
            err.to_string(),
            "stdin:1: longer than 10 bytes (the line length limit)"
        );
        assert!(read_text(&b"0123456789\n0123456789"[..], "ok", &limits).is_ok());
    }

    #[test]
    fn an_endless_stream_stops_at_the_file_size_limit() {
        let limits = InputLimits {
            max_file_bytes: 1000,
            ..InputLimits::default()
        };
        let endless = std::io::repeat(b'\n');
        let err = read_text(endless, "fifo", &limits).unwrap_err();
        assert_eq!(
            err.to_string(),
            "fifo: larger than 1000 bytes (the file size limit)"
        );
    }

    #[test]
    fn the_record_limit_stops_parsing() {
        let format = TableFormat {
            limits: InputLimits {
                max_records: 3,
                ..InputLimits::default()
            },
            ..TableFormat::default()
        };
        assert!(TextTable::parse("x\n1\n2\n", "r.csv", &format).is_ok());
        let err = TextTable::parse("x\n1\n2\n3\n", "r.csv", &format).unwrap_err();
        assert_eq!(
            err.to_string(),
            "r.csv:4: more than 3 records (the record limit)"
        );
    }

    #[test]
    fn a_regular_file_over_the_limit_is_refused_before_reading() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("big.csv");
        std::fs::write(&path, "x\n1\n").unwrap();
        let limits = InputLimits {
            max_file_bytes: 3,
            ..InputLimits::default()
        };
        let err = read_text_file(&path, &limits).unwrap_err();
        assert_eq!(
            err.message,
            "4 bytes, larger than 3 bytes (the file size limit)"
        );
        let missing = read_text_file(&dir.path().join("none.csv"), &limits).unwrap_err();
        assert!(missing.message.starts_with("cannot open: "), "{missing}");
    }
}
