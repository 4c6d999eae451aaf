//! Many scans, one task each: the scan list an array job runs over, the status record each
//! task leaves beside its scan's outputs, and the table over scans a merge step makes.
//!
//! A scan list is a CSV table (read by laserprof-stats' `text_table`; `#` lines are comments):
//!
//! ```text
//! scan,out
//! archive/2026-03-01_main-st,main-st
//! archive/2026-03-02_elm-ave,
//! ```
//!
//! The `scan` column (required) is a scan folder, relative to the list file's folder unless
//! absolute; the `out` column (optional, as is its cell) is the scan's output folder under the
//! run's output root, by default the scan folder's own name. Output folders must be distinct,
//! relative and stay under the root. Task `K` of the list is row `K` (0-based, comments and
//! blank lines not counted); a shard of the list is a contiguous run of rows (laserprof-cli's
//! `Shard::slice`).
//!
//! Each task writes `status.json` ([`ScanStatus`]) into its scan's output folder, after the
//! outputs, also when the scan fails; [`summarise_scans`] reads them back with `rings.csv` and
//! `summary.json`: one [`ScanRow`] per listed scan, in list order. A scan without a status
//! record never ran (or did not finish) and is an error naming it, never a silent gap.

use std::collections::{BTreeMap, HashMap};
use std::ffi::OsString;
use std::ops::Range;
use std::path::{Component, Path, PathBuf};

use laserprof_pipe::Source;
use laserprof_pipe::output::table::{RingRow, read_ring_table};
use laserprof_stats::text_table::{
    InputError, InputLimits, TableFormat, TextTable, read_text_file,
};
use serde::{Deserialize, Serialize};

use crate::ScanError;

/// The file each task writes beside its scan's outputs.
pub const STATUS_FILE: &str = "status.json";
/// The `format` of [`STATUS_FILE`].
pub const STATUS_FORMAT: &str = "laserprof/pipe-scan-status";
/// The placeholder in a path flag that each task replaces with its scan folder.
pub const SCAN_PLACEHOLDER: &str = "{scan}";

/// One scan of a list.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScanEntry {
    /// Its 0-based task index in the list.
    pub index: usize,
    /// The line of the list it is on (1-based).
    pub line: u64,
    /// The scan folder (the list's folder joined to a relative cell).
    pub scan: PathBuf,
    /// The output folder, relative to the run's output root.
    pub out: PathBuf,
}

impl ScanEntry {
    /// `template` with every [`SCAN_PLACEHOLDER`] replaced by the scan folder, so that
    /// `{scan}/scan_raw.csv` names this scan's raw file; a path without it is returned as is.
    pub fn expand(&self, template: &Path) -> PathBuf {
        let Some(text) = template.to_str() else {
            return template.to_path_buf();
        };
        let mut expanded = OsString::new();
        let mut pieces = text.split(SCAN_PLACEHOLDER);
        if let Some(first) = pieces.next() {
            expanded.push(first);
        }
        for piece in pieces {
            expanded.push(self.scan.as_os_str());
            expanded.push(piece);
        }
        PathBuf::from(expanded)
    }

    /// Where in the list it is, for messages: `scans.csv:3 (task 1, archive/elm-ave)`.
    pub fn label(&self, list: &Path) -> String {
        format!(
            "{}:{} (task {}, {})",
            list.display(),
            self.line,
            self.index,
            self.scan.display()
        )
    }
}

/// True when `template` holds [`SCAN_PLACEHOLDER`].
pub fn has_placeholder(template: &Path) -> bool {
    template
        .to_str()
        .is_some_and(|t| t.contains(SCAN_PLACEHOLDER))
}

/// A list of scan folders, in the order of the file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScanList {
    /// The list file.
    pub path: PathBuf,
    /// Its scans.
    pub entries: Vec<ScanEntry>,
}

impl ScanList {
    /// Reads a scan list (see the module doc).
    ///
    /// # Errors
    /// [`ScanError::Input`] naming the file (and line, and column) when it cannot be read, is
    /// past an input limit or not text, is empty or has no rows, has no `scan` column or another
    /// column than `scan` and `out`, an empty `scan` cell, an output folder that is absolute or
    /// leaves the output root, or two scans with the same output folder.
    pub fn read(path: &Path) -> Result<Self, ScanError> {
        let name = path.display().to_string();
        let expected = "expected the header `scan` (or `scan,out`) and one scan folder per row";
        let text = read_text_file(path, &InputLimits::default())?;
        if text.lines().all(|l| l.trim().is_empty()) {
            return Err(InputError::file(&name, format!("empty file; {expected}")).into());
        }
        let table = TextTable::parse(&text, &name, &TableFormat::default().with_comments())?;
        let scan_column = table.require_column("scan")?;
        let out_column = table.column_index("out");
        if let Some(extra) = (table.headers().iter())
            .find(|h| !h.eq_ignore_ascii_case("scan") && !h.eq_ignore_ascii_case("out"))
        {
            return Err(table
                .header_error(format!("unknown column '{extra}': {expected}"))
                .into());
        }
        if table.rows().is_empty() {
            return Err(InputError::file(&name, format!("no scans; {expected}")).into());
        }
        let base = path.parent().unwrap_or(Path::new(""));
        let mut by_out: HashMap<PathBuf, u64> = HashMap::new();
        let mut entries = Vec::with_capacity(table.rows().len());
        for (index, row) in table.rows().iter().enumerate() {
            let cell = row.cell(scan_column);
            if cell.is_empty() {
                return Err(table
                    .cell_error(row, scan_column, "empty: expected a scan folder")
                    .into());
            }
            let scan = base.join(cell);
            let out_cell = out_column.map_or("", |c| row.cell(c));
            let out = if out_cell.is_empty() {
                let Some(own) = Path::new(cell.trim_end_matches('/')).file_name() else {
                    return Err(table
                        .cell_error(
                            row,
                            scan_column,
                            format!("'{cell}' has no folder name to name its outputs by: give an `out` column"),
                        )
                        .into());
                };
                PathBuf::from(own)
            } else {
                PathBuf::from(out_cell)
            };
            if !stays_below(&out) {
                let column = out_column
                    .filter(|_| !out_cell.is_empty())
                    .unwrap_or(scan_column);
                return Err(table
                    .cell_error(
                        row,
                        column,
                        format!(
                            "output folder '{}' must be relative and stay under the output root",
                            out.display()
                        ),
                    )
                    .into());
            }
            if let Some(first) = by_out.insert(out.clone(), row.line) {
                return Err(InputError::line(
                    &name,
                    row.line,
                    format!(
                        "output folder '{}' is also line {first}'s: give each scan its own `out`",
                        out.display()
                    ),
                )
                .into());
            }
            entries.push(ScanEntry {
                index,
                line: row.line,
                scan,
                out,
            });
        }
        Ok(Self {
            path: path.to_path_buf(),
            entries,
        })
    }

    /// The scan of task `index`.
    ///
    /// # Errors
    /// [`ScanError::ScanIndex`] when the list has no such row (naming the list and its range).
    pub fn task(&self, index: usize) -> Result<&ScanEntry, ScanError> {
        self.entries.get(index).ok_or_else(|| ScanError::ScanIndex {
            list: self.path.clone(),
            task: format!("task {index}"),
            scans: self.entries.len(),
        })
    }

    /// The scans of tasks `range` (a shard's slice of the list); `asked` names the shard in
    /// the error.
    ///
    /// # Errors
    /// [`ScanError::ScanIndex`] when the range is empty or passes the list's end: an array
    /// larger than the list.
    pub fn tasks(&self, range: Range<usize>, asked: &str) -> Result<&[ScanEntry], ScanError> {
        match self.entries.get(range) {
            Some(scans) if !scans.is_empty() => Ok(scans),
            _ => Err(ScanError::ScanIndex {
                list: self.path.clone(),
                task: asked.to_string(),
                scans: self.entries.len(),
            }),
        }
    }
}

/// True for a relative path of normal components only (no `..`, no root).
fn stays_below(path: &Path) -> bool {
    path.components().next().is_some()
        && path
            .components()
            .all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
}

/// How one scan's task ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScanOutcome {
    /// Everything processed (exit status 0).
    Ok,
    /// Outputs written, but something was lost: images, records, points or poses (exit 1).
    Partial,
    /// No outputs: the scan could not be processed (exit 2).
    Failed,
    /// No status record: the task did not run or did not finish (only in the summary).
    Missing,
}

impl ScanOutcome {
    /// The word of the tables: `ok`, `partial`, `failed`, `missing`.
    pub fn word(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::Partial => "partial",
            Self::Failed => "failed",
            Self::Missing => "missing",
        }
    }
}

/// The record a task leaves in its scan's output folder ([`STATUS_FILE`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScanStatus {
    /// [`STATUS_FORMAT`].
    pub format: String,
    /// 1.
    pub version: u32,
    /// The scan folder.
    pub scan: String,
    /// How the task ended.
    pub status: ScanOutcome,
    /// Why it is not `ok` (one reason per problem); empty when it is.
    pub reasons: Vec<String>,
}

impl ScanStatus {
    /// The status of the scan of `entry`.
    pub fn new(entry: &ScanEntry, status: ScanOutcome, reasons: Vec<String>) -> Self {
        Self {
            format: STATUS_FORMAT.into(),
            version: 1,
            scan: entry.scan.display().to_string(),
            status,
            reasons,
        }
    }

    /// The record as JSON.
    ///
    /// # Errors
    /// [`ScanError::Json`] if serialisation fails.
    pub fn to_json(&self) -> Result<String, ScanError> {
        Ok(serde_json::to_string_pretty(self)? + "\n")
    }
}

/// One row of the table over scans: how the scan's task ended and the figures a city engineer
/// compares across scans, from the rings of one source (empty cells when there are none).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScanRow {
    /// The scan folder.
    pub scan: String,
    /// Its output folder under the root.
    pub out: String,
    /// `ok`, `partial`, `failed` or `missing`.
    pub status: &'static str,
    /// Stops of the scan.
    pub stops: Option<usize>,
    /// Rings of the source.
    pub rings: usize,
    /// Rings with a corrected ovality.
    pub rings_ok: usize,
    /// Mean of the rings' mean corrected radius, inches.
    pub mean_radius_in: Option<f64>,
    /// Smallest corrected diameter of any ring, inches.
    pub min_diameter_in: Option<f64>,
    /// Largest corrected diameter of any ring, inches.
    pub max_diameter_in: Option<f64>,
    /// Mean corrected max-based ovality, percent.
    pub mean_ovality_pct: Option<f64>,
    /// Largest corrected max-based ovality of a ring, percent.
    pub max_ovality_pct: Option<f64>,
    /// Where it is: stop and head, e.g. `12F`.
    pub max_ovality_at: Option<String>,
    /// Kline-McClintock uncertainty of that ring's ovality, percent.
    pub max_ovality_uncertainty_pct: Option<f64>,
    /// Smallest corrected flow area of a ring, square inches.
    pub min_flow_area_in2: Option<f64>,
    /// Points repaired over the rings.
    pub repaired: usize,
    /// Points left without a value.
    pub unrepaired: usize,
    /// Stops without a pose (of the source's series).
    pub stops_without_pose: Option<usize>,
    /// Laser images missing (both heads).
    pub images_missing: Option<usize>,
    /// Laser images unreadable (both heads).
    pub images_unreadable: Option<usize>,
    /// Why it is not `ok`, `; `-separated.
    pub reason: String,
}

/// The parts of `summary.json` the table over scans uses.
#[derive(Debug, Deserialize)]
struct ProcessSummary {
    stops: usize,
    images: BTreeMap<String, ImageTally>,
    series: Vec<SeriesTally>,
}

#[derive(Debug, Deserialize)]
struct ImageTally {
    missing: usize,
    unreadable: usize,
}

#[derive(Debug, Deserialize)]
struct SeriesTally {
    source: String,
    stops_without_pose: usize,
}

impl ScanRow {
    fn empty(entry: &ScanEntry, status: ScanOutcome, reason: String) -> Self {
        Self {
            scan: entry.scan.display().to_string(),
            out: entry.out.display().to_string(),
            status: status.word(),
            stops: None,
            rings: 0,
            rings_ok: 0,
            mean_radius_in: None,
            min_diameter_in: None,
            max_diameter_in: None,
            mean_ovality_pct: None,
            max_ovality_pct: None,
            max_ovality_at: None,
            max_ovality_uncertainty_pct: None,
            min_flow_area_in2: None,
            repaired: 0,
            unrepaired: 0,
            stops_without_pose: None,
            images_missing: None,
            images_unreadable: None,
            reason,
        }
    }

    /// The figures of the `source` rings of `rings` and the counts of `summary`.
    fn with_outputs(mut self, rings: &[RingRow], summary: &ProcessSummary, source: Source) -> Self {
        let rings: Vec<&RingRow> = rings.iter().filter(|r| r.source == source).collect();
        let values = |f: fn(&RingRow) -> Option<f64>| -> Vec<f64> {
            rings
                .iter()
                .filter_map(|r| f(r))
                .filter(|v| v.is_finite())
                .collect()
        };
        let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
        let min = |v: &[f64]| v.iter().copied().reduce(f64::min);
        let max = |v: &[f64]| v.iter().copied().reduce(f64::max);
        let ovality = values(|r| r.ovality_pct);
        let worst = (rings.iter())
            .filter(|r| r.ovality_pct.is_some_and(f64::is_finite))
            .max_by(|a, b| {
                a.ovality_pct
                    .partial_cmp(&b.ovality_pct)
                    .unwrap_or(std::cmp::Ordering::Equal)
            });
        let radii: Vec<f64> = values(|r| r.d_mean_in).iter().map(|d| d / 2.0).collect();
        self.stops = Some(summary.stops);
        self.rings = rings.len();
        self.rings_ok = ovality.len();
        self.mean_radius_in = mean(&radii);
        self.min_diameter_in = min(&values(|r| r.d_min_in));
        self.max_diameter_in = max(&values(|r| r.d_max_in));
        self.mean_ovality_pct = mean(&ovality);
        self.max_ovality_pct = worst.and_then(|r| r.ovality_pct);
        self.max_ovality_at = worst.map(|r| format!("{}{}", r.stop, r.head));
        self.max_ovality_uncertainty_pct = worst.and_then(|r| r.ovality_uncertainty_pct);
        self.min_flow_area_in2 = min(&values(|r| r.flow_area_in2));
        self.repaired = rings.iter().map(|r| r.repaired).sum();
        self.unrepaired = rings.iter().map(|r| r.unrepaired).sum();
        self.stops_without_pose = (summary.series.iter())
            .find(|s| s.source == source.word())
            .map(|s| s.stops_without_pose);
        if !summary.images.is_empty() {
            self.images_missing = Some(summary.images.values().map(|c| c.missing).sum());
            self.images_unreadable = Some(summary.images.values().map(|c| c.unreadable).sum());
        }
        if rings.is_empty() && self.reason.is_empty() {
            self.reason = format!("no {} rings", source.word());
        }
        self
    }
}

/// The row of one scan whose status record says it wrote outputs: an unreadable output makes
/// it `failed`, naming the file.
fn row_with_outputs(entry: &ScanEntry, dir: &Path, status: &ScanStatus, source: Source) -> ScanRow {
    let row = ScanRow::empty(entry, status.status, status.reasons.join("; "));
    let read = || -> Result<(Vec<RingRow>, ProcessSummary), String> {
        let rings_path = dir.join("rings.csv");
        let rings_text =
            read_text_file(&rings_path, &InputLimits::default()).map_err(|e| e.to_string())?;
        let rings = read_ring_table(&rings_text, &rings_path).map_err(|e| e.to_string())?;
        let summary_path = dir.join("summary.json");
        let summary_text =
            read_text_file(&summary_path, &InputLimits::default()).map_err(|e| e.to_string())?;
        let summary = serde_json::from_str(&summary_text)
            .map_err(|e| format!("{}: {e}", summary_path.display()))?;
        Ok((rings, summary))
    };
    match read() {
        Ok((rings, summary)) => row.with_outputs(&rings, &summary, source),
        Err(e) => ScanRow::empty(
            entry,
            ScanOutcome::Failed,
            format!("reading its outputs: {e}"),
        ),
    }
}

/// The status record in `dir`, `None` when there is none.
fn read_status(dir: &Path) -> Result<Option<ScanStatus>, String> {
    let path = dir.join(STATUS_FILE);
    if !path.exists() {
        return Ok(None);
    }
    let text = read_text_file(&path, &InputLimits::default()).map_err(|e| e.to_string())?;
    let status: ScanStatus =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    if status.format != STATUS_FORMAT {
        return Err(format!(
            "{}: format '{}', expected '{STATUS_FORMAT}'",
            path.display(),
            status.format
        ));
    }
    Ok(Some(status))
}

/// The table over the scans of `list` whose outputs are under `root`, in list order, with the
/// figures of the `source` rings. A failed scan is a row with its reason; so is a scan whose
/// status record or outputs cannot be read.
///
/// # Errors
/// [`ScanError::MissingScans`] naming every scan without a status record (its task did not run
/// or did not finish).
pub fn summarise_scans(
    list: &ScanList,
    root: &Path,
    source: Source,
) -> Result<Vec<ScanRow>, ScanError> {
    let mut rows = Vec::with_capacity(list.entries.len());
    let mut missing = Vec::new();
    for entry in &list.entries {
        let dir = root.join(&entry.out);
        let row = match read_status(&dir) {
            Ok(None) => {
                missing.push(format!(
                    "{}: no {STATUS_FILE} in {}",
                    entry.label(&list.path),
                    dir.display()
                ));
                ScanRow::empty(
                    entry,
                    ScanOutcome::Missing,
                    "its task did not run or did not finish".into(),
                )
            }
            Ok(Some(status)) if status.status == ScanOutcome::Failed => {
                ScanRow::empty(entry, ScanOutcome::Failed, status.reasons.join("; "))
            }
            Ok(Some(status)) => row_with_outputs(entry, &dir, &status, source),
            Err(e) => ScanRow::empty(
                entry,
                ScanOutcome::Failed,
                format!("reading its status: {e}"),
            ),
        };
        rows.push(row);
    }
    if missing.is_empty() {
        Ok(rows)
    } else {
        Err(ScanError::MissingScans {
            list: list.path.clone(),
            missing,
        })
    }
}

/// The table over scans as CSV.
///
/// # Errors
/// [`ScanError::TableWrite`] if the CSV writer fails (it writes to memory).
pub fn scan_table_csv(rows: &[ScanRow]) -> Result<Vec<u8>, ScanError> {
    crate::table_csv("scan", rows)
}
