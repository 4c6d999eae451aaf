//! laserprof-scan: the scan pipeline, where laserprof-peak, laserprof-jig, laserprof-accel and
//! laserprof-pipe meet. A scan's raw records ([`ScanRecords`]), its laser images and the two
//! head models ([`LaserInputs`]) and, optionally, per-stop attitudes from a calibrated
//! accelerometer ([`accelerometer_stops`]) go through [`process_scan`] to readings, repaired
//! rings, poses and corrected rings ([`ScanResult`]); [`write_outputs`] writes the ring table,
//! point clouds, radius maps, plots, `summary.json` and `report.html`.
//!
//! # Conventions
//! - **Rings**: a sample's angle is counter-clockwise from the robot's right toward its top,
//!   seen from behind; angular stop `k` lies at `angle_offset + k * 360 deg / stops_per_rev`.
//!   Radii are inches from the head's point of measurement (P at the rear, Q at the front).
//! - **Images**: one laser image per record, named `{stop}{F|R}L{angular stop}.png` (seed
//!   6.2.4; the extension is the raw data file's image type), in one directory.
//! - **Pixels**: pixel (0, 0) is the centre of the top-left pixel, u to the right, v down, as
//!   in laserprof-peak and laserprof-jig; a peak's location is a fractional column.
//! - **Per record**: a missing or unreadable image, a peak the head model cannot convert, or a
//!   stop without a pose does not stop the scan: each is kept with its record or stop
//!   ([`ScanResult::images`], the stops of [`ScanResult::series`]) in input order.
//!
//! ```
//! use std::path::Path;
//! use laserprof_pipe::raw_file::parse_raw_scan;
//! use laserprof_pipe::readings::TactileZero;
//! use laserprof_scan::{ScanInputs, ScanOptions, ScanRecords, process_scan};
//!
//! // Two stops of 12 tactile readings in a 6 in pipe, both probes 0.2 in above its axis and
//! // zeroed at 5 in (radius = 5 in + rack travel).
//! let mut text = String::from(
//!     "C:\\scan.csv\n10/26/2006,08:28:,PM\nImage file type:,PNG\nStop #,Front/Rear,\
//!      Angular Stop,Distance Traveled,Roll Angle,Pitch Angle,Tactile Probe Measurement\n",
//! );
//! for stop in 1..=2 {
//!     for k in 0..12 {
//!         let b = -(f64::from(k) * std::f64::consts::TAU / 12.0).sin() * 0.2;
//!         let radius = b + (b * b - (0.04 - 36.0)).sqrt();
//!         for head in ["F", "R"] {
//!             text.push_str(&format!("{stop},{head},{k},0.5,0,0,{}\n", radius - 5.0));
//!         }
//!     }
//! }
//! let path = Path::new("scan.csv");
//! let records = ScanRecords::new(path, parse_raw_scan(&text, path).unwrap(), None).unwrap();
//! let inputs = ScanInputs { records, accelerometer: None, laser: None };
//! let options = ScanOptions {
//!     tactile_zero: Some(TactileZero { front_in: 5.0, rear_in: 5.0 }),
//!     ..ScanOptions::new(32.358)
//! };
//! let result = process_scan(&inputs, &options, &()).unwrap();
//! let tactile = &result.series[0];
//! assert_eq!(tactile.stops.len(), 2);
//! assert!(tactile.mean_ovality(true).unwrap().mean_pct.abs() < 1e-3);
//! assert!(!result.has_failures());
//! ```

mod attitude;
pub mod bumps;
mod error;
mod laser;
mod outputs;
mod process;
pub mod ring_scan;
pub mod scan_list;

pub use attitude::accelerometer_stops;
pub use error::ScanError;
pub use laser::{
    ImageCounts, ImageOutcome, LaserImage, LaserInputs, Progress, check_model_rows,
    peak_options_for, read_laser_image, read_laser_images,
};
pub use outputs::{OutputOptions, WrittenOutputs, write_outputs};
pub use process::{AttitudeSource, ScanInputs, ScanOptions, ScanRecords, ScanResult, process_scan};

/// A table of `rows` as CSV, one row per item, the header from the row type's fields; `table`
/// names it in the error.
fn table_csv<T: serde::Serialize>(table: &'static str, rows: &[T]) -> Result<Vec<u8>, ScanError> {
    let fail = |source| ScanError::TableWrite { table, source };
    let mut w = csv::Writer::from_writer(Vec::new());
    for row in rows {
        w.serialize(row).map_err(fail)?;
    }
    w.into_inner().map_err(|e| fail(e.into_error().into()))
}
