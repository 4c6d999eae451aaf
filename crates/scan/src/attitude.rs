//! Per-stop pitch and roll from a calibrated accelerometer (laserprof-accel's normalisation,
//! calibration and mounting alignment) in place of the angles the raw data file logged.

use std::path::Path;

use laserprof_accel::{AlignmentFile, CalibrationFile, TiltPipeline};
use laserprof_pipe::accel::{read_stop_readings_csv, stop_attitudes};
use laserprof_pipe::scan_layout::StopInfo;
use nalgebra::Vector3;

use crate::ScanError;

/// The stops with pitch and roll (and their standard uncertainties) from the accelerometer
/// readings file `readings` (`stop,vx,vy,vz`, see [`laserprof_pipe::accel`]) through the
/// calibration file `calibration` and the alignment file `alignment` (default: the
/// calibration file's own alignment).
///
/// # Errors
/// [`ScanError::AccelCalibration`] or [`ScanError::AccelAlignment`] for a file that cannot be
/// read or is not what it should be; [`ScanError::Pipe`] for a readings file that cannot be
/// read, does not parse or names a stop the raw data file does not have; [`ScanError::StopAttitudes`] when a stop has no readings or an
/// undefined angle.
pub fn accelerometer_stops(
    stops: &[StopInfo],
    calibration: &Path,
    alignment: Option<&Path>,
    readings: &Path,
) -> Result<Vec<StopInfo>, ScanError> {
    let cal = CalibrationFile::load(calibration).map_err(|source| ScanError::AccelCalibration {
        path: calibration.to_path_buf(),
        source: Box::new(source),
    })?;
    let alignment = match alignment {
        Some(path) => Some(
            AlignmentFile::load(path)
                .map_err(|source| ScanError::AccelAlignment {
                    path: path.to_path_buf(),
                    source: Box::new(source),
                })?
                .alignment,
        ),
        None => cal.alignment.clone(),
    };
    let pipeline = TiltPipeline {
        normalisation: cal.reading.normalisation,
        noise_sd: Vector3::from(cal.calibration.reading_noise_sd),
        calibration: Some(cal.calibration),
        alignment,
    };
    let parsed = read_stop_readings_csv(readings, cal.reading.unit)?;
    let attitudes = stop_attitudes(&pipeline, stops, &parsed, readings)?;
    let failed: Vec<&str> = attitudes
        .iter()
        .filter_map(|a| a.as_ref().err().map(String::as_str))
        .collect();
    if !failed.is_empty() {
        return Err(ScanError::StopAttitudes {
            path: readings.to_path_buf(),
            message: failed.join("; "),
        });
    }
    Ok(stops
        .iter()
        .zip(attitudes.iter().flatten())
        .map(|(s, a)| a.apply_to(s))
        .collect())
}
