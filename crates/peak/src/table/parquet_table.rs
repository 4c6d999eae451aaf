//! The detect table as an Apache Parquet file, written with the parquet crate's column writers
//! (no Arrow, no compression codec: dictionary and run-length encoding already fold the
//! repeated paths and statuses).
//!
//! The columns are the CSV's, in its order, typed: `path`, `status` UTF-8 strings; `row`,
//! `peaks_found`, `width_used` 64-bit integers; `location`, `amplitude`, `second_derivative`,
//! `threshold` doubles; `message` a string. Every column the CSV can leave empty is nullable
//! and null there (`message` is null when the CSV cell is empty). With every peak kept, the
//! three peak columns are the CSV's `;`-separated text. A row group holds
//! [`ROW_GROUP_ROWS`] records, so the file depends only on the records, never on how they
//! were produced.

use std::io::Write;
use std::sync::Arc;

use parquet::basic::Compression;
use parquet::column::writer::ColumnWriter;
use parquet::data_type::ByteArray;
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::parser::parse_message_type;

use super::{COLUMNS, TableError};

/// Records per row group.
pub const ROW_GROUP_ROWS: usize = 65_536;

fn parquet_error(err: parquet::errors::ParquetError) -> TableError {
    TableError::Parquet(err.to_string())
}

/// The schema, with the peak columns as doubles or (every peak kept) as text.
fn schema(all_peaks: bool) -> String {
    let peak = if all_peaks { "binary" } else { "double" };
    let peak_note = if all_peaks { " (UTF8)" } else { "" };
    format!(
        "message laserprof_peak_detect {{
            required binary path (UTF8);
            optional int64 row;
            required binary status (UTF8);
            required int64 peaks_found;
            optional {peak} location{peak_note};
            optional {peak} amplitude{peak_note};
            optional {peak} second_derivative{peak_note};
            optional int64 width_used;
            optional binary message (UTF8);
            optional double threshold;
        }}"
    )
}

/// The values of one column for the pending row group, with definition levels (0: null) for
/// a nullable column.
enum Column {
    Text(Vec<ByteArray>),
    Int(Vec<i64>),
    Double(Vec<f64>),
}

struct Pending {
    values: Column,
    nullable: bool,
    defined: Vec<i16>,
}

/// A Parquet table being written; rows arrive as the CSV's cells.
pub struct ParquetTable<W: Write + Send> {
    writer: SerializedFileWriter<W>,
    columns: Vec<Pending>,
    rows: usize,
}

impl<W: Write + Send> ParquetTable<W> {
    /// A table on `out`.
    ///
    /// # Errors
    /// [`TableError::Parquet`] when the writer cannot start.
    pub fn new(out: W, all_peaks: bool) -> Result<Self, TableError> {
        let schema = Arc::new(parse_message_type(&schema(all_peaks)).map_err(parquet_error)?);
        let properties = WriterProperties::builder()
            .set_compression(Compression::UNCOMPRESSED)
            .set_max_row_group_row_count(Some(ROW_GROUP_ROWS))
            .set_created_by(format!("laserprof-peak {}", env!("CARGO_PKG_VERSION")))
            .build();
        let writer =
            SerializedFileWriter::new(out, schema, Arc::new(properties)).map_err(parquet_error)?;
        let column = |values, nullable| Pending {
            values,
            nullable,
            defined: Vec::new(),
        };
        let peak = || {
            if all_peaks {
                Column::Text(Vec::new())
            } else {
                Column::Double(Vec::new())
            }
        };
        let columns = vec![
            column(Column::Text(Vec::new()), false),
            column(Column::Int(Vec::new()), true),
            column(Column::Text(Vec::new()), false),
            column(Column::Int(Vec::new()), false),
            column(peak(), true),
            column(peak(), true),
            column(peak(), true),
            column(Column::Int(Vec::new()), true),
            column(Column::Text(Vec::new()), true),
            column(Column::Double(Vec::new()), true),
        ];
        Ok(Self {
            writer,
            columns,
            rows: 0,
        })
    }

    /// Appends one record given as its CSV cells, in [`COLUMNS`] order.
    ///
    /// # Errors
    /// [`TableError::Parquet`] for a row of another length or a cell that is not of its
    /// column's type, or when a full row group cannot be written.
    pub fn push<S: AsRef<str>>(&mut self, cells: &[S]) -> Result<(), TableError> {
        if cells.len() != COLUMNS.len() {
            return Err(TableError::Parquet(format!(
                "a record of {} cells, expected {}",
                cells.len(),
                COLUMNS.len()
            )));
        }
        for ((column, cell), name) in self.columns.iter_mut().zip(cells).zip(COLUMNS) {
            let cell = cell.as_ref();
            if column.nullable {
                column.defined.push(i16::from(!cell.is_empty()));
                if cell.is_empty() {
                    continue;
                }
            }
            let not_a =
                |what: &str| TableError::Parquet(format!("column {name}: '{cell}' is not {what}"));
            match &mut column.values {
                Column::Text(values) => values.push(ByteArray::from(cell)),
                Column::Int(values) => values.push(cell.parse().map_err(|_| not_a("an integer"))?),
                Column::Double(values) => values.push(cell.parse().map_err(|_| not_a("a number"))?),
            }
        }
        self.rows += 1;
        if self.rows == ROW_GROUP_ROWS {
            self.flush_row_group()?;
        }
        Ok(())
    }

    fn flush_row_group(&mut self) -> Result<(), TableError> {
        if self.rows == 0 {
            return Ok(());
        }
        let mut group = self.writer.next_row_group().map_err(parquet_error)?;
        for column in &mut self.columns {
            let Some(mut writer) = group.next_column().map_err(parquet_error)? else {
                return Err(TableError::Parquet("the schema has too few columns".into()));
            };
            let defined = column.nullable.then_some(column.defined.as_slice());
            let written = match (writer.untyped(), &column.values) {
                (ColumnWriter::ByteArrayColumnWriter(w), Column::Text(v)) => {
                    w.write_batch(v, defined, None)
                }
                (ColumnWriter::Int64ColumnWriter(w), Column::Int(v)) => {
                    w.write_batch(v, defined, None)
                }
                (ColumnWriter::DoubleColumnWriter(w), Column::Double(v)) => {
                    w.write_batch(v, defined, None)
                }
                _ => {
                    return Err(TableError::Parquet(
                        "a column's type does not match the schema".into(),
                    ));
                }
            };
            written.map_err(parquet_error)?;
            writer.close().map_err(parquet_error)?;
            column.defined.clear();
            match &mut column.values {
                Column::Text(v) => v.clear(),
                Column::Int(v) => v.clear(),
                Column::Double(v) => v.clear(),
            }
        }
        group.close().map_err(parquet_error)?;
        self.rows = 0;
        Ok(())
    }

    /// Writes the last row group and the footer; hands back the output.
    ///
    /// # Errors
    /// [`TableError::Parquet`] when writing fails.
    pub fn finish(mut self) -> Result<W, TableError> {
        self.flush_row_group()?;
        self.writer.into_inner().map_err(parquet_error)
    }
}
