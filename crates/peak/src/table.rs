//! The detect table (feature `table`): the records of [`crate::detect_batch`] written as CSV,
//! JSON lines or (feature `parquet`) Parquet, whole or as one shard of a run split over many
//! machines, and the merge of such shards back into the bytes the whole run writes.
//!
//! # Columns
//!
//! [`COLUMNS`], in order: `path,row,status,peaks_found,location,amplitude,second_derivative,
//! width_used,message,threshold`. A path that is not UTF-8 is written with its odd bytes as
//! `\xNN` ([`laserprof_cli::path_text`]). With [`crate::Selection::All`] the three peak columns
//! hold every selected peak: `;`-separated in CSV (and in Parquet, as text), arrays in JSON
//! lines. An absent value is an empty CSV cell, a JSON `null`, a Parquet null.
//!
//! # Shard files
//!
//! A shard file is self-contained: one header line, the body, one end line.
//!
//! ```text
//! #laserprof-peak-shard {"format":"laserprof/peak-shard","version":1,"shard":2,"count":4,...}
//! <body: the table's bytes for this shard's inputs, without the CSV header row>
//! #laserprof-peak-shard-end {"records":120,"not_ok":3,"bytes":9001,"checksum":"..."}
//! ```
//!
//! The header holds the shard's index and count, the number of inputs of the whole run, the
//! input indices `first..end` of this shard, the table format, whether the peak columns are
//! lists, and two 64-bit FNV-1a hashes: `options`, of the table format and every field of the
//! [`PeakOptions`] (so every flag that changes a record), and `list`, of the whole expanded,
//! ordered input list. The end line gives the body's record count, its records that are not
//! `ok`, its length in bytes and its checksum: a shard cut short or altered has no valid end
//! line, or one that does not match its body. The body of a CSV or JSON lines shard is
//! byte for byte the part of the whole run's output for its inputs; a Parquet shard's body is
//! CSV (Parquet files do not concatenate), which the merge turns into the same Parquet file
//! the whole run writes.

use std::fmt::Write as _;
use std::fs::File;
use std::io::{self, BufRead, BufReader, Read, Seek, SeekFrom, Write};
use std::ops::Range;
use std::path::{Path, PathBuf};

use laserprof_cli::path_text;
use serde::{Deserialize, Serialize};

use crate::{Peak, PeakError, PeakOptions, RowRecord, RowStatus, Selection, detect_batch};

#[cfg(feature = "parquet")]
mod parquet_table;

/// The column names of the detect table, in order.
pub const COLUMNS: [&str; 10] = [
    "path",
    "row",
    "status",
    "peaks_found",
    "location",
    "amplitude",
    "second_derivative",
    "width_used",
    "message",
    "threshold",
];

/// The format of the detect table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TableFormat {
    /// CSV with a header row.
    Csv,
    /// One JSON object per line.
    Jsonl,
    /// An Apache Parquet file (feature `parquet`).
    #[cfg(feature = "parquet")]
    Parquet,
}

impl TableFormat {
    /// True for a binary format (Parquet), which is never written to a terminal or a pipe.
    pub fn is_binary(self) -> bool {
        match self {
            TableFormat::Csv | TableFormat::Jsonl => false,
            #[cfg(feature = "parquet")]
            TableFormat::Parquet => true,
        }
    }
}

/// Something that went wrong writing a table, reading shard files or merging them.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// The output could not be written.
    #[error("writing the table: {0}")]
    Write(#[source] io::Error),
    /// The batch could not run.
    #[error(transparent)]
    Batch(#[from] PeakError),
    /// A shard file could not be read.
    #[error("{path}: cannot read: {source}", path = path.display())]
    Read {
        /// The shard file.
        path: PathBuf,
        /// The operating system's error.
        source: io::Error,
    },
    /// A shard file is not one, is cut short, altered, or belongs to another run.
    #[error("{path}: {detail}", path = path.display())]
    BadShard {
        /// The shard file.
        path: PathBuf,
        /// What is wrong with it.
        detail: String,
    },
    /// The shard files given are not exactly the shards of one run.
    #[error("{0}")]
    ShardSet(String),
    /// The Parquet writer failed.
    #[cfg(feature = "parquet")]
    #[error("writing the Parquet table: {0}")]
    Parquet(String),
}

pub(crate) fn write_error(err: csv::Error) -> TableError {
    TableError::Write(match err.into_kind() {
        csv::ErrorKind::Io(io) => io,
        other => io::Error::other(format!("{other:?}")),
    })
}

/// The cells of one record, written into one buffer that is reused from record to record: a
/// table of millions of records would otherwise allocate a string per cell (about 5 % of the
/// CPU of `detect --all-rows`).
#[derive(Default)]
pub(crate) struct Cells {
    text: String,
    /// Where each cell ends in `text`.
    ends: Vec<usize>,
}

impl Cells {
    /// Starts the next record.
    pub(crate) fn clear(&mut self) {
        self.text.clear();
        self.ends.clear();
    }

    fn close(&mut self) -> &mut Self {
        self.ends.push(self.text.len());
        self
    }

    /// A cell of `value` as `Display` writes it (`to_string`'s text).
    pub(crate) fn value(&mut self, value: impl std::fmt::Display) -> &mut Self {
        // Writing into a String cannot fail.
        let _ = write!(self.text, "{value}");
        self.close()
    }

    /// A cell of `value`, empty for `None`.
    pub(crate) fn optional(&mut self, value: Option<impl std::fmt::Display>) -> &mut Self {
        match value {
            Some(v) => self.value(v),
            None => self.close(),
        }
    }

    /// A cell of text.
    pub(crate) fn text(&mut self, text: &str) -> &mut Self {
        self.text.push_str(text);
        self.close()
    }

    /// A cell of `values` joined by `;`.
    fn joined(&mut self, values: impl Iterator<Item = f64>) -> &mut Self {
        for (k, v) in values.enumerate() {
            if k > 0 {
                self.text.push(';');
            }
            let _ = write!(self.text, "{v}");
        }
        self.close()
    }

    /// The record's `N` cells.
    pub(crate) fn cells<const N: usize>(&self) -> [&str; N] {
        std::array::from_fn(|k| {
            let start = if k == 0 { 0 } else { self.ends[k - 1] };
            &self.text[start..self.ends[k]]
        })
    }
}

/// Writes the CSV cells of a record into `cells`, as [`COLUMNS`] orders them.
fn csv_cells<'a>(record: &RowRecord, cells: &'a mut Cells) -> [&'a str; 10] {
    cells.clear();
    cells
        .text(&path_text(&record.path))
        .optional(record.row)
        .text(record.status.as_str())
        .value(record.peaks_found)
        .joined(record.peaks.iter().map(|p| p.location))
        .joined(record.peaks.iter().map(|p| p.amplitude))
        .joined(record.peaks.iter().map(|p| p.second_derivative))
        .optional(record.width_used)
        .text(&record.message)
        .optional(record.threshold);
    cells.cells()
}

/// A peak field of a JSON line: a number (or null), or an array when every peak is kept.
#[derive(Serialize)]
#[serde(untagged)]
enum JsonPeaks {
    One(Option<f64>),
    All(Vec<f64>),
}

#[derive(Serialize)]
struct JsonRecord<'a> {
    path: String,
    row: Option<usize>,
    status: &'a str,
    peaks_found: usize,
    location: JsonPeaks,
    amplitude: JsonPeaks,
    second_derivative: JsonPeaks,
    width_used: Option<usize>,
    message: &'a str,
    threshold: Option<f64>,
}

fn json_line(record: &RowRecord, all_peaks: bool) -> Result<Vec<u8>, TableError> {
    let peaks = |value: fn(&Peak) -> f64| {
        if all_peaks {
            JsonPeaks::All(record.peaks.iter().map(value).collect())
        } else {
            JsonPeaks::One(record.peaks.first().map(value))
        }
    };
    let line = JsonRecord {
        path: path_text(&record.path).into_owned(),
        row: record.row,
        status: record.status.as_str(),
        peaks_found: record.peaks_found,
        location: peaks(|p| p.location),
        amplitude: peaks(|p| p.amplitude),
        second_derivative: peaks(|p| p.second_derivative),
        width_used: record.width_used,
        message: &record.message,
        threshold: record.threshold,
    };
    let mut bytes = serde_json::to_vec(&line).map_err(|e| TableError::Write(e.into()))?;
    bytes.push(b'\n');
    Ok(bytes)
}

enum Sink<W: Write + Send> {
    Csv(Box<csv::Writer<W>>),
    Jsonl(W),
    #[cfg(feature = "parquet")]
    Parquet(Box<parquet_table::ParquetTable<W>>),
}

/// Writes the records of a run as the detect table, counting those that are not `ok`.
pub struct TableWriter<W: Write + Send> {
    sink: Sink<W>,
    all_peaks: bool,
    cells: Cells,
    records: u64,
    not_ok: u64,
}

/// What a table or a merge held.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TableSummary {
    /// Records written.
    pub records: u64,
    /// Records whose status is not `ok`.
    pub not_ok: u64,
}

impl<W: Write + Send> TableWriter<W> {
    /// A table on `out`; the CSV header row is written at once. `all_peaks` (every peak kept,
    /// [`Selection::All`]) makes the peak columns lists.
    ///
    /// # Errors
    /// [`TableError::Write`] when the header cannot be written.
    pub fn new(out: W, format: TableFormat, all_peaks: bool) -> Result<Self, TableError> {
        let sink = match format {
            TableFormat::Csv => {
                let mut w = csv::Writer::from_writer(out);
                w.write_record(COLUMNS).map_err(write_error)?;
                Sink::Csv(Box::new(w))
            }
            TableFormat::Jsonl => Sink::Jsonl(out),
            #[cfg(feature = "parquet")]
            TableFormat::Parquet => {
                Sink::Parquet(Box::new(parquet_table::ParquetTable::new(out, all_peaks)?))
            }
        };
        Ok(Self::with_sink(sink, all_peaks))
    }

    fn with_sink(sink: Sink<W>, all_peaks: bool) -> Self {
        Self {
            sink,
            all_peaks,
            cells: Cells::default(),
            records: 0,
            not_ok: 0,
        }
    }

    /// A shard body: CSV records without the header row (for CSV and Parquet), or JSON lines.
    fn body(out: W, format: TableFormat, all_peaks: bool) -> Self {
        let sink = match format {
            TableFormat::Jsonl => Sink::Jsonl(out),
            _ => Sink::Csv(Box::new(
                csv::WriterBuilder::new()
                    .has_headers(false)
                    .from_writer(out),
            )),
        };
        Self::with_sink(sink, all_peaks)
    }

    /// Appends one record.
    ///
    /// # Errors
    /// [`TableError::Write`] when the output fails.
    pub fn write(&mut self, record: &RowRecord) -> Result<(), TableError> {
        self.records += 1;
        self.not_ok += u64::from(record.status != RowStatus::Ok);
        match &mut self.sink {
            Sink::Csv(w) => w
                .write_record(csv_cells(record, &mut self.cells))
                .map_err(write_error),
            Sink::Jsonl(w) => w
                .write_all(&json_line(record, self.all_peaks)?)
                .map_err(TableError::Write),
            #[cfg(feature = "parquet")]
            Sink::Parquet(table) => table.push(&csv_cells(record, &mut self.cells)),
        }
    }

    /// Flushes the table and hands back the output, with what was written.
    ///
    /// # Errors
    /// [`TableError::Write`] when the output fails.
    pub fn finish(self) -> Result<(W, TableSummary), TableError> {
        let out = match self.sink {
            Sink::Csv(w) => w
                .into_inner()
                .map_err(|e| TableError::Write(e.into_error()))?,
            Sink::Jsonl(mut w) => {
                w.flush().map_err(TableError::Write)?;
                w
            }
            #[cfg(feature = "parquet")]
            Sink::Parquet(table) => table.finish()?,
        };
        let summary = TableSummary {
            records: self.records,
            not_ok: self.not_ok,
        };
        Ok((out, summary))
    }
}

/// 64-bit FNV-1a: a small, stable hash (the same on every platform and Rust version) for the
/// run's fingerprints and the shard checksum; it guards against mistakes, not attacks.
#[derive(Debug, Clone, Copy)]
struct Fnv1a(u64);

impl Fnv1a {
    fn new() -> Self {
        Fnv1a(0xcbf2_9ce4_8422_2325)
    }

    fn update(&mut self, bytes: &[u8]) {
        for &byte in bytes {
            self.0 = (self.0 ^ u64::from(byte)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    fn hex(self) -> String {
        format!("{:016x}", self.0)
    }
}

/// A writer that counts and hashes what passes through it.
struct Hashing<W> {
    inner: W,
    bytes: u64,
    hash: Fnv1a,
}

impl<W: Write> Write for Hashing<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.bytes += n as u64;
        self.hash.update(&buf[..n]);
        Ok(n)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

/// Which part of a run's input list a shard handles.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShardPart {
    /// The shard's 0-based index.
    pub index: usize,
    /// The number of shards of the run.
    pub count: usize,
    /// The input indices of this shard (within `0..` the whole list's length).
    pub inputs: Range<usize>,
}

const HEADER_TAG: &str = "#laserprof-peak-shard ";
const END_TAG: &str = "#laserprof-peak-shard-end ";
const SHARD_FORMAT: &str = "laserprof/peak-shard";
const SHARD_VERSION: u32 = 1;
/// The longest header or end line read: far more than either needs, so that a file that is
/// not a shard is refused without reading it whole.
const MAX_FRAME_LINE: u64 = 4096;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct ShardHeader {
    format: String,
    version: u32,
    shard: usize,
    count: usize,
    inputs: usize,
    first: usize,
    end: usize,
    table: TableFormat,
    all_peaks: bool,
    options: String,
    list: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct ShardEnd {
    records: u64,
    not_ok: u64,
    bytes: u64,
    checksum: String,
}

/// The fingerprint of everything that makes the records and their bytes: the table format and
/// every field of the options (their `Debug` form, which prints each number exactly).
fn options_hash(options: &PeakOptions, format: TableFormat) -> String {
    let mut hash = Fnv1a::new();
    hash.update(format!("{format:?} {options:?}").as_bytes());
    hash.hex()
}

/// The fingerprint of the ordered input list (each path's bytes and length).
fn list_hash<P: AsRef<Path>>(paths: &[P]) -> String {
    let mut hash = Fnv1a::new();
    for path in paths {
        let bytes = path.as_ref().as_os_str().as_encoded_bytes();
        hash.update(&(bytes.len() as u64).to_le_bytes());
        hash.update(bytes);
    }
    hash.hex()
}

/// Runs the detection over `paths` (or, with `shard`, over its part of them) on `jobs`
/// threads and writes the table to `out`: the whole table, or a shard file (see the
/// [module docs](self)). `on_image` runs after each image, for a progress bar.
///
/// # Errors
/// [`TableError::Write`] when the output fails, [`TableError::Batch`] when the threads cannot
/// start, [`TableError::ShardSet`] when the shard's inputs lie outside `paths`.
pub fn write_detect_table<P, W>(
    paths: &[P],
    options: &PeakOptions,
    format: TableFormat,
    jobs: usize,
    shard: Option<&ShardPart>,
    out: W,
    mut on_image: impl FnMut(),
) -> Result<(W, TableSummary), TableError>
where
    P: AsRef<Path> + Sync,
    W: Write + Send,
{
    let all_peaks = options.detector.selection == Selection::All;
    let Some(shard) = shard else {
        let mut table = TableWriter::new(out, format, all_peaks)?;
        detect_batch(paths, options, jobs, |_, records| {
            records.iter().try_for_each(|r| table.write(r))?;
            on_image();
            Ok::<(), TableError>(())
        })?;
        return table.finish();
    };
    let inputs = &shard.inputs;
    if inputs.start > inputs.end || inputs.end > paths.len() || shard.index >= shard.count {
        return Err(TableError::ShardSet(format!(
            "shard {}/{} of inputs {}..{} does not fit a list of {} inputs",
            shard.index,
            shard.count,
            inputs.start,
            inputs.end,
            paths.len()
        )));
    }
    let header = ShardHeader {
        format: SHARD_FORMAT.to_string(),
        version: SHARD_VERSION,
        shard: shard.index,
        count: shard.count,
        inputs: paths.len(),
        first: inputs.start,
        end: inputs.end,
        table: format,
        all_peaks,
        options: options_hash(options, format),
        list: list_hash(paths),
    };
    let mut out = out;
    write_frame_line(&mut out, HEADER_TAG, &header)?;
    let hashing = Hashing {
        inner: out,
        bytes: 0,
        hash: Fnv1a::new(),
    };
    let mut table = TableWriter::body(hashing, format, all_peaks);
    detect_batch(&paths[inputs.clone()], options, jobs, |_, records| {
        records.iter().try_for_each(|r| table.write(r))?;
        on_image();
        Ok::<(), TableError>(())
    })?;
    let (hashing, summary) = table.finish()?;
    let end = ShardEnd {
        records: summary.records,
        not_ok: summary.not_ok,
        bytes: hashing.bytes,
        checksum: hashing.hash.hex(),
    };
    let mut out = hashing.inner;
    write_frame_line(&mut out, END_TAG, &end)?;
    Ok((out, summary))
}

fn write_frame_line<W: Write>(
    out: &mut W,
    tag: &str,
    value: &impl Serialize,
) -> Result<(), TableError> {
    let json = serde_json::to_string(value).map_err(|e| TableError::Write(e.into()))?;
    let mut line = String::with_capacity(tag.len() + json.len() + 1);
    let _ = writeln!(line, "{tag}{json}");
    out.write_all(line.as_bytes()).map_err(TableError::Write)
}

/// One shard file, checked on its own: its header, end line and where its body lies.
struct ShardFile {
    path: PathBuf,
    header: ShardHeader,
    end: ShardEnd,
    body: Range<u64>,
}

fn bad(path: &Path, detail: impl Into<String>) -> TableError {
    TableError::BadShard {
        path: path.to_path_buf(),
        detail: detail.into(),
    }
}

impl ShardFile {
    /// Reads and checks one shard file whole: header, end line, body length and checksum.
    fn open(path: &Path) -> Result<Self, TableError> {
        let read = |source| TableError::Read {
            path: path.to_path_buf(),
            source,
        };
        let mut file = File::open(path).map_err(read)?;
        let len = file.metadata().map_err(read)?.len();
        let mut first = Vec::new();
        BufReader::new(&mut file)
            .take(MAX_FRAME_LINE)
            .read_until(b'\n', &mut first)
            .map_err(read)?;
        let header = read_header(path, &first)?;
        let body_start = first.len() as u64;
        let tail_len = (len - body_start).min(MAX_FRAME_LINE);
        file.seek(SeekFrom::Start(len - tail_len)).map_err(read)?;
        let mut tail = Vec::new();
        file.read_to_end(&mut tail).map_err(read)?;
        let truncated = || {
            bad(
                path,
                "truncated or incomplete: it does not end with a valid shard end line (was its detect run cut short?)",
            )
        };
        if tail.last() != Some(&b'\n') {
            return Err(truncated());
        }
        let last_start = tail[..tail.len() - 1]
            .iter()
            .rposition(|&b| b == b'\n')
            .map_or(0, |i| i + 1);
        let end: ShardEnd = parse_frame_line(&tail[last_start..], END_TAG).ok_or_else(truncated)?;
        let body_end = len - (tail.len() - last_start) as u64;
        if body_end < body_start || body_end - body_start != end.bytes {
            return Err(bad(
                path,
                format!(
                    "truncated or altered: its body holds {} bytes, its end line says {}",
                    body_end.saturating_sub(body_start),
                    end.bytes
                ),
            ));
        }
        let mut hash = Fnv1a::new();
        file.seek(SeekFrom::Start(body_start)).map_err(read)?;
        let mut body = BufReader::new(file.take(end.bytes));
        loop {
            let chunk = body.fill_buf().map_err(read)?;
            if chunk.is_empty() {
                break;
            }
            hash.update(chunk);
            let n = chunk.len();
            body.consume(n);
        }
        if hash.hex() != end.checksum {
            return Err(bad(
                path,
                "altered: its body does not match the checksum of its end line",
            ));
        }
        Ok(Self {
            path: path.to_path_buf(),
            header,
            end,
            body: body_start..body_end,
        })
    }

    /// Copies the body to `out`.
    fn copy_body(&self, out: &mut impl Write) -> Result<(), TableError> {
        let mut body = self.body_reader()?;
        let copied = io::copy(&mut body, out).map_err(TableError::Write)?;
        if copied == self.body.end - self.body.start {
            Ok(())
        } else {
            Err(bad(&self.path, "changed while it was being merged"))
        }
    }

    fn body_reader(&self) -> Result<io::Take<BufReader<File>>, TableError> {
        let read = |source| TableError::Read {
            path: self.path.clone(),
            source,
        };
        let mut file = File::open(&self.path).map_err(read)?;
        file.seek(SeekFrom::Start(self.body.start)).map_err(read)?;
        Ok(BufReader::new(file).take(self.body.end - self.body.start))
    }
}

fn read_header(path: &Path, first_line: &[u8]) -> Result<ShardHeader, TableError> {
    let header: ShardHeader = parse_frame_line(first_line, HEADER_TAG)
        .filter(|h: &ShardHeader| h.format == SHARD_FORMAT)
        .ok_or_else(|| {
            bad(
                path,
                "not a laserprof-peak shard file (its first line is not a shard header; write shards with detect --shard)",
            )
        })?;
    if header.version != SHARD_VERSION {
        return Err(bad(
            path,
            format!(
                "shard file version {} (this tool reads version {SHARD_VERSION})",
                header.version
            ),
        ));
    }
    Ok(header)
}

fn parse_frame_line<T: for<'de> Deserialize<'de>>(line: &[u8], tag: &str) -> Option<T> {
    let line = line.strip_suffix(b"\n")?;
    let json = line.strip_prefix(tag.as_bytes())?;
    serde_json::from_slice(json).ok()
}

/// The table format of a shard file, read from its header (to refuse a binary merge to
/// stdout before any work).
///
/// # Errors
/// As [`merge_shards`] does for a file that cannot be read or is not a shard.
pub fn shard_table_format(path: &Path) -> Result<TableFormat, TableError> {
    let read = |source| TableError::Read {
        path: path.to_path_buf(),
        source,
    };
    let mut first = Vec::new();
    BufReader::new(File::open(path).map_err(read)?)
        .take(MAX_FRAME_LINE)
        .read_until(b'\n', &mut first)
        .map_err(read)?;
    read_header(path, &first).map(|h| h.table)
}

/// Checks that `files` are exactly the shards of one run (same format, options and input
/// list; every index `0..count` once; their inputs tiling the list in order; none cut short
/// or altered), then writes to `out` the table the whole run writes, byte for byte.
///
/// Every file is read and checked before anything is written, so a bad set writes nothing.
///
/// # Errors
/// [`TableError::Read`] or [`TableError::BadShard`] naming the file that is not a shard, is
/// truncated, altered or of another run; [`TableError::ShardSet`] for missing or duplicated
/// shards; [`TableError::Write`] when the output fails.
pub fn merge_shards<P: AsRef<Path>, W: Write + Send>(
    files: &[P],
    out: W,
) -> Result<(W, TableSummary), TableError> {
    let mut shards = files
        .iter()
        .map(|p| ShardFile::open(p.as_ref()))
        .collect::<Result<Vec<_>, _>>()?;
    let Some(reference) = shards.first() else {
        return Err(TableError::ShardSet("no shard files to merge".to_string()));
    };
    let reference = reference.header.clone();
    let first_path = shards[0].path.clone();
    for shard in &shards[1..] {
        let h = &shard.header;
        let differs = |what: &str, theirs: String, ours: String| {
            bad(
                &shard.path,
                format!(
                    "a shard of another run: its {what} ({theirs}) differs from that of {} ({ours})",
                    first_path.display()
                ),
            )
        };
        if h.options != reference.options || h.table != reference.table {
            return Err(differs(
                "options hash (detection flags and format)",
                format!("{:?} {}", h.table, h.options),
                format!("{:?} {}", reference.table, reference.options),
            ));
        }
        if h.list != reference.list || h.inputs != reference.inputs {
            return Err(differs(
                "input list",
                format!("{} inputs, hash {}", h.inputs, h.list),
                format!("{} inputs, hash {}", reference.inputs, reference.list),
            ));
        }
        if h.count != reference.count {
            return Err(differs(
                "shard count",
                h.count.to_string(),
                reference.count.to_string(),
            ));
        }
    }
    shards.sort_by_key(|s| s.header.shard);
    for pair in shards.windows(2) {
        if pair[0].header.shard == pair[1].header.shard {
            return Err(TableError::ShardSet(format!(
                "shard {}/{} given twice: {} and {}",
                pair[0].header.shard,
                reference.count,
                pair[0].path.display(),
                pair[1].path.display()
            )));
        }
    }
    let missing: Vec<String> = (0..reference.count)
        .filter(|i| shards.binary_search_by_key(i, |s| s.header.shard).is_err())
        .map(|i| i.to_string())
        .collect();
    if !missing.is_empty() {
        return Err(TableError::ShardSet(format!(
            "shards missing from the run of {} shards: {} (have {})",
            reference.count,
            missing.join(", "),
            shards.len()
        )));
    }
    let mut next = 0;
    for shard in &shards {
        let h = &shard.header;
        if h.first != next || h.end < h.first {
            return Err(bad(
                &shard.path,
                format!(
                    "shard {}/{} holds inputs {}..{}, expected it to start at input {next}",
                    h.shard, h.count, h.first, h.end
                ),
            ));
        }
        next = h.end;
    }
    if next != reference.inputs {
        return Err(TableError::ShardSet(format!(
            "the shards hold inputs 0..{next} of {}",
            reference.inputs
        )));
    }
    let summary = TableSummary {
        records: shards.iter().map(|s| s.end.records).sum(),
        not_ok: shards.iter().map(|s| s.end.not_ok).sum(),
    };
    let out = match reference.table {
        TableFormat::Csv => {
            let mut header = csv::Writer::from_writer(out);
            header.write_record(COLUMNS).map_err(write_error)?;
            let mut out = header
                .into_inner()
                .map_err(|e| TableError::Write(e.into_error()))?;
            shards.iter().try_for_each(|s| s.copy_body(&mut out))?;
            out
        }
        TableFormat::Jsonl => {
            let mut out = out;
            shards.iter().try_for_each(|s| s.copy_body(&mut out))?;
            out
        }
        #[cfg(feature = "parquet")]
        TableFormat::Parquet => {
            let mut table = parquet_table::ParquetTable::new(out, reference.all_peaks)?;
            for shard in &shards {
                let mut reader = csv::ReaderBuilder::new()
                    .has_headers(false)
                    .from_reader(shard.body_reader()?);
                for cells in reader.records() {
                    let cells = cells.map_err(|e| bad(&shard.path, e.to_string()))?;
                    table.push(&cells.iter().collect::<Vec<_>>())?;
                }
            }
            table.finish()?
        }
    };
    Ok((out, summary))
}
