//! The ring table (feature `table`): the records of [`super::extract_rings_batch`] as CSV or
//! JSON lines.
//!
//! [`COLUMNS`], in order: `path,ray,angle_deg,status,u,v,radius_px,amplitude,width_used,
//! message`. A path that is not UTF-8 is written with its odd bytes as `\xNN`
//! ([`laserprof_cli::path_text`]); an absent value is an empty CSV cell or a JSON `null`.

use std::io::Write;
use std::path::Path;

use laserprof_cli::path_text;
use serde::Serialize;

use super::{RayRecord, RayStatus, RingOptions, extract_rings_batch};
use crate::table::{Cells, TableError, TableFormat, TableSummary, write_error};

/// The column names of the ring table, in order.
pub use super::RING_COLUMNS as COLUMNS;

#[derive(Serialize)]
struct JsonRecord<'a> {
    path: String,
    ray: usize,
    angle_deg: f64,
    status: &'a str,
    u: Option<f64>,
    v: Option<f64>,
    radius_px: Option<f64>,
    amplitude: Option<f64>,
    width_used: Option<usize>,
    message: &'a str,
}

fn csv_cells<'a>(record: &RayRecord, cells: &'a mut Cells) -> [&'a str; 10] {
    let p = record.point;
    cells.clear();
    cells
        .text(&path_text(&record.path))
        .value(record.ray)
        .value(record.angle_deg)
        .text(record.status.as_str())
        .optional(p.map(|p| p.u))
        .optional(p.map(|p| p.v))
        .optional(p.map(|p| p.radius))
        .optional(p.map(|p| p.amplitude))
        .optional(record.width_used)
        .text(&record.message);
    cells.cells()
}

fn json_line(record: &RayRecord) -> Result<Vec<u8>, TableError> {
    let p = record.point;
    let line = JsonRecord {
        path: path_text(&record.path).into_owned(),
        ray: record.ray,
        angle_deg: record.angle_deg,
        status: record.status.as_str(),
        u: p.map(|p| p.u),
        v: p.map(|p| p.v),
        radius_px: p.map(|p| p.radius),
        amplitude: p.map(|p| p.amplitude),
        width_used: record.width_used,
        message: &record.message,
    };
    let mut bytes = serde_json::to_vec(&line).map_err(|e| TableError::Write(e.into()))?;
    bytes.push(b'\n');
    Ok(bytes)
}

/// Runs the ring extraction over `paths` on `jobs` threads and writes the table to `out`;
/// `on_image` runs after each image, for a progress bar. `not_ok` of the summary counts the
/// records whose status is not `ok`.
///
/// # Errors
/// [`TableError::Write`] when the output fails or the format is not CSV or JSON lines,
/// [`TableError::Batch`] for options out of range or threads that cannot start.
pub fn write_ring_table<P, W>(
    paths: &[P],
    options: &RingOptions,
    format: TableFormat,
    jobs: usize,
    out: W,
    mut on_image: impl FnMut(),
) -> Result<(W, TableSummary), TableError>
where
    P: AsRef<Path> + Sync,
    W: Write + Send,
{
    let mut summary = TableSummary::default();
    let mut count = |records: &[RayRecord]| {
        summary.records += records.len() as u64;
        summary.not_ok += records.iter().filter(|r| r.status != RayStatus::Ok).count() as u64;
    };
    let out = match format {
        TableFormat::Csv => {
            let mut w = csv::Writer::from_writer(out);
            w.write_record(COLUMNS).map_err(write_error)?;
            let mut cells = Cells::default();
            extract_rings_batch(paths, options, jobs, |_, records| {
                count(&records);
                for r in &records {
                    w.write_record(csv_cells(r, &mut cells))
                        .map_err(write_error)?;
                }
                on_image();
                Ok::<(), TableError>(())
            })?;
            w.into_inner()
                .map_err(|e| TableError::Write(e.into_error()))?
        }
        TableFormat::Jsonl => {
            let mut w = out;
            extract_rings_batch(paths, options, jobs, |_, records| {
                count(&records);
                for r in &records {
                    w.write_all(&json_line(r)?).map_err(TableError::Write)?;
                }
                on_image();
                Ok::<(), TableError>(())
            })?;
            w.flush().map_err(TableError::Write)?;
            w
        }
        #[cfg(feature = "parquet")]
        TableFormat::Parquet => {
            return Err(TableError::Write(std::io::Error::other(
                "the ring table is written as CSV or JSON lines, not Parquet",
            )));
        }
    };
    Ok((out, summary))
}
