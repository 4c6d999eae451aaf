//! Ring records: the radial extraction's table, one record per (image, ray) in order,
//! `path,ray,angle_deg,status,u,v,radius_px,amplitude,width_used,message`. A record of status
//! `ok` carries the ring pixel `(u, v)`; any other status (`no_peak` where the ring is hidden,
//! ...) carries none, and its message says why.

use std::path::Path;

use laserprof_stats::text_table::{TableFormat, TextTable};
use nalgebra::Vector2;

use crate::CameraError;

/// The columns of a ring-records table, in order: those `laserprof-peak rings` writes.
pub use laserprof_peak::rings::RING_COLUMNS as RING_RECORD_COLUMNS;

/// One (image, ray) record.
#[derive(Debug, Clone, PartialEq)]
pub struct RingRecord {
    /// The record's line in its file (1-based).
    pub line: u64,
    /// The image.
    pub path: String,
    /// The ray's index.
    pub ray: u32,
    /// The ray's angle in the image, degrees.
    pub angle_deg: f64,
    /// The extractor's status (`ok` when a ring point was found).
    pub status: String,
    /// The ring pixel, for status `ok`.
    pub pixel: Option<Vector2<f64>>,
    /// The extractor's message.
    pub message: String,
}

/// The records of one image, in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct RingImage {
    /// The image, as the records name it.
    pub path: String,
    /// Its records.
    pub records: Vec<RingRecord>,
}

impl RingImage {
    /// The ring pixels of the records with status `ok`.
    pub fn pixels(&self) -> Vec<Vector2<f64>> {
        self.records.iter().filter_map(|r| r.pixel).collect()
    }
}

/// Parses a ring-records table; `source` names it in errors. The records are grouped by image
/// in order of first appearance.
///
/// # Errors
/// [`CameraError::InvalidArgument`] naming the file, line and column: a header other than
/// [`RING_RECORD_COLUMNS`], no records, a ray that is not a non-negative integer, an angle
/// that is not a number, or a record of status `ok` whose `u` or `v` is not a finite number.
pub fn parse_ring_records(text: &str, source: &str) -> Result<Vec<RingImage>, CameraError> {
    let fail = |e: laserprof_stats::InputError| CameraError::InvalidArgument(e.to_string());
    let table = TextTable::parse(text, source, &TableFormat::default()).map_err(fail)?;
    table.require_header(&RING_RECORD_COLUMNS).map_err(fail)?;
    table.require_rows().map_err(fail)?;
    let mut images: Vec<RingImage> = Vec::new();
    for row in table.rows() {
        let ray: u32 = row.cell(1).parse().map_err(|_| {
            fail(table.cell_error(row, 1, "expected a ray index, a non-negative integer"))
        })?;
        let angle_deg = table.number(row, 2).map_err(fail)?;
        let status = row.cell(3).to_string();
        let pixel = if status == "ok" {
            Some(Vector2::new(
                table.number(row, 4).map_err(fail)?,
                table.number(row, 5).map_err(fail)?,
            ))
        } else {
            None
        };
        let record = RingRecord {
            line: row.line,
            path: row.cell(0).to_string(),
            ray,
            angle_deg,
            status,
            pixel,
            message: row.cell(9).to_string(),
        };
        match images.iter_mut().find(|i| i.path == record.path) {
            Some(image) => image.records.push(record),
            None => images.push(RingImage {
                path: record.path.clone(),
                records: vec![record],
            }),
        }
    }
    Ok(images)
}

/// Reads a ring-records file (see [`parse_ring_records`]).
///
/// # Errors
/// As [`parse_ring_records`], and when the file cannot be read.
pub fn read_ring_records(path: &Path) -> Result<Vec<RingImage>, CameraError> {
    let text =
        laserprof_stats::text_table::read_text_file(path, &laserprof_stats::InputLimits::default())
            .map_err(|e| CameraError::InvalidArgument(e.to_string()))?;
    parse_ring_records(&text, &path.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str = "path,ray,angle_deg,status,u,v,radius_px,amplitude,width_used,message\n";

    #[test]
    fn records_group_by_image_and_keep_hidden_rays_without_a_pixel() {
        let text = format!(
            "{HEADER}a.png,0,0,ok,500.5,360,20.5,80,5,\na.png,1,90,no_peak,,,,,,ring hidden\n\
             b.png,0,0,ok,510,361,30,70,5,\n"
        );
        let images = parse_ring_records(&text, "rings.csv").unwrap();
        assert_eq!(images.len(), 2);
        assert_eq!(images[0].records.len(), 2);
        assert_eq!(images[0].pixels(), vec![Vector2::new(500.5, 360.0)]);
        assert_eq!(images[0].records[1].message, "ring hidden");
        assert_eq!(images[1].path, "b.png");
    }

    #[test]
    fn bad_records_name_the_line_and_column() {
        let e = parse_ring_records(&format!("{HEADER}a.png,0,0,ok,nan,360,,,,\n"), "rings.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("rings.csv:2") && e.contains("'u'"), "{e}");
        let e = parse_ring_records(&format!("{HEADER}a.png,-1,0,ok,1,2,,,,\n"), "rings.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("rings.csv:2") && e.contains("ray index"), "{e}");
        let e = parse_ring_records("path,ray\n", "rings.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("rings.csv"), "{e}");
    }
}
