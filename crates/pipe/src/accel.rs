//! The robot's attitude at each stop from a calibrated accelerometer, through laserprof-accel's
//! tilt pipeline (normalisation, calibration, mounting alignment), instead of the angles the raw
//! data file logged.
//!
//! **Frames.** laserprof-accel's robot frame is x forward, y left, z up, with pitch positive
//! nose *down* and roll positive left side up. This crate's robot frame is x forward, y up,
//! z to the right, with pitch positive nose *up* and roll counter-clockwise seen from behind
//! (right side up; see [`Attitude`]). A vector `(x, y, z)` of accel's frame is `(x, z, -y)`
//! here ([`robot_vector_from_accel`]), and both angles change sign
//! ([`attitude_from_accel_angles`]); the conversion is exact, not a small-angle one.
//!
//! **Readings file** (`stop,vx,vy,vz`, header required, columns in any order, extra columns
//! ignored, `#` comments, every row as wide as the header): raw accelerometer channels in the calibration's unit, any number of
//! rows per stop. The rows
//! of a stop are averaged before the tilt is computed (the tilt of the mean reading, which the
//! calibration maps linearly), and the reading noise of the calibration file is divided by
//! `sqrt(n)` for the uncertainty; the calibration's own parameter covariance is systematic and
//! is not divided.

use std::collections::BTreeMap;
use std::path::Path;

use laserprof_accel::{ReadingUnit, Tilt, TiltForm, TiltPipeline, samples_from_table};
use laserprof_stats::text_table::{InputLimits, TableFormat, TextTable, read_text_file};
use nalgebra::Vector3;

use crate::error::Error;
use crate::pose::Attitude;
use crate::scan_layout::StopInfo;

/// A vector of laserprof-accel's robot frame (x forward, y left, z up) in this crate's robot
/// frame (x forward, y up, z right).
pub fn robot_vector_from_accel(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, v.z, -v.y)
}

/// The [`Attitude`] of laserprof-accel's angles: `pitch_nose_down` (its pitch, positive nose
/// down) and `roll_left_up` (its roll, positive left side up), radians.
pub fn attitude_from_accel_angles(pitch_nose_down: f64, roll_left_up: f64) -> Attitude {
    Attitude {
        pitch: -pitch_nose_down,
        roll: -roll_left_up,
    }
}

/// The robot's attitude at one stop from its accelerometer readings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredAttitude {
    /// Pitch and roll in this crate's convention.
    pub attitude: Attitude,
    /// Standard uncertainty of the pitch, radians.
    pub u_pitch: f64,
    /// Standard uncertainty of the roll, radians.
    pub u_roll: f64,
    /// Readings averaged.
    pub readings: usize,
}

impl MeasuredAttitude {
    /// The attitude of a laserprof-accel [`Tilt`] (atan2 form); `None` when either angle is
    /// undefined (the robot standing on its nose or tail).
    pub fn of_tilt(tilt: &Tilt, readings: usize) -> Option<Self> {
        let (pitch, roll) = (tilt.pitch?, tilt.roll?);
        Some(Self {
            attitude: attitude_from_accel_angles(pitch.value_rad, roll.value_rad),
            u_pitch: pitch.u_rad,
            u_roll: roll.u_rad,
            readings,
        })
    }

    /// `info` with this attitude's angles and uncertainties (degrees) in place of the logged
    /// ones.
    pub fn apply_to(&self, info: &StopInfo) -> StopInfo {
        StopInfo {
            roll_deg: self.attitude.roll.to_degrees(),
            pitch_deg: self.attitude.pitch.to_degrees(),
            u_roll_deg: Some(self.u_roll.to_degrees()),
            u_pitch_deg: Some(self.u_pitch.to_degrees()),
            ..info.clone()
        }
    }
}

/// One row of an accelerometer readings file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopReading {
    /// Robot stop number.
    pub stop: u32,
    /// Raw channels x, y, z (the calibration's unit).
    pub v: Vector3<f64>,
    /// 1-based line in the file.
    pub line: usize,
}

/// Parses an accelerometer readings file (`stop,vx,vy,vz`; see the module doc), read strictly
/// by [`TextTable`] (a header with distinct, non-empty names; every row as wide). The channels
/// are read by laserprof-accel's reader (`vx,vy,vz` or `ai0,ai1,ai2`, checked against `unit`);
/// the `stop` column is read here.
///
/// # Errors
/// [`Error::Input`] for text past a limit, an ambiguous header, a row of the wrong width, a
/// missing `stop` column or a stop that is not a whole number (naming line and column);
/// [`Error::Accel`] for a missing, non-numeric or non-finite channel, values that do not fit
/// `unit`, or a file without readings.
pub fn parse_stop_readings_csv(
    text: &str,
    file: &Path,
    unit: ReadingUnit,
) -> Result<Vec<StopReading>, Error> {
    let format = TableFormat::default().with_comments();
    let table = TextTable::parse(text, &file.display().to_string(), &format)?;
    let column = table
        .headers()
        .iter()
        .position(|h| h.eq_ignore_ascii_case("stop"))
        .ok_or_else(|| table.header_error("no 'stop' column: expected a header stop,vx,vy,vz"))?;
    let samples = samples_from_table(&table, unit)?;
    table
        .rows()
        .iter()
        .zip(samples)
        .map(|(row, sample)| -> Result<StopReading, Error> {
            let cell = row.cell(column);
            let stop: u32 = cell.parse().map_err(|_| {
                table.cell_error(
                    row,
                    column,
                    format!("'{cell}': expected a whole stop number"),
                )
            })?;
            Ok(StopReading {
                stop,
                v: sample.v,
                line: row.line as usize,
            })
        })
        .collect()
}

/// Reads and parses the readings file at `path` (see [`parse_stop_readings_csv`]) within the
/// default [`InputLimits`].
///
/// # Errors
/// [`Error::Input`] when the file cannot be read, passes a limit or is not text, else as
/// [`parse_stop_readings_csv`].
pub fn read_stop_readings_csv(path: &Path, unit: ReadingUnit) -> Result<Vec<StopReading>, Error> {
    let text = read_text_file(path, &InputLimits::default())?;
    parse_stop_readings_csv(&text, path, unit)
}

/// The attitude of every stop from its readings: one entry per stop of `stops`, in order,
/// each the averaged readings' attitude or why there is none (no readings at that stop, or an
/// undefined angle).
///
/// # Errors
/// [`Error::ScanFile`] for a reading of a stop that `stops` does not have (naming its line).
pub fn stop_attitudes(
    pipeline: &TiltPipeline,
    stops: &[StopInfo],
    readings: &[StopReading],
    file: &Path,
) -> Result<Vec<Result<MeasuredAttitude, String>>, Error> {
    let index: BTreeMap<u32, usize> = stops.iter().enumerate().map(|(i, s)| (s.stop, i)).collect();
    let mut sums = vec![(Vector3::zeros(), 0usize); stops.len()];
    for r in readings {
        let i = *index.get(&r.stop).ok_or_else(|| Error::ScanFile {
            file: file.to_path_buf(),
            line: r.line,
            message: format!("stop {}: not a stop of the raw data file", r.stop),
        })?;
        sums[i].0 += r.v;
        sums[i].1 += 1;
    }
    Ok(stops
        .iter()
        .zip(sums)
        .map(|(info, (sum, n))| {
            if n == 0 {
                return Err(format!("stop {}: no accelerometer readings", info.stop));
            }
            let per_stop = TiltPipeline {
                noise_sd: pipeline.noise_sd / (n as f64).sqrt(),
                ..pipeline.clone()
            };
            let tilt = per_stop.tilt(&(sum / n as f64), TiltForm::Atan2);
            MeasuredAttitude::of_tilt(&tilt, n).ok_or_else(|| {
                format!(
                    "stop {}: pitch or roll undefined (the reading lies along the x axis)",
                    info.stop
                )
            })
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use laserprof_accel::tilt_atan2;
    use nalgebra::Matrix3;

    #[test]
    fn the_conversion_agrees_with_the_up_vector_of_both_crates() {
        for (pitch, roll) in [(0.1, 0.2), (-0.3, 1.0), (0.02, -2.5), (0.7, 3.0)] {
            // laserprof-sim's (and accel's) specific force of a robot pitched nose-down by
            // `pitch` and rolled left side up by `roll`.
            let g = laserprof_sim::accel::specific_force(pitch, roll);
            let t = tilt_atan2(&g, &Matrix3::zeros());
            let from_angles = MeasuredAttitude::of_tilt(&t, 1).unwrap().attitude;
            let from_vector = Attitude::from_up(robot_vector_from_accel(&g)).unwrap();
            assert!((from_angles.pitch - from_vector.pitch).abs() < 1e-14);
            assert!((from_angles.roll - from_vector.roll).abs() < 1e-14);
            assert!((from_angles.pitch + pitch).abs() < 1e-14);
            assert!((from_angles.roll + roll).abs() < 1e-14);
            let up = from_angles.up_in_robot();
            assert!((up - robot_vector_from_accel(&g)).norm() < 1e-14);
        }
        // Nose up (accel pitch negative) is positive pitch here; left side up lifts the left
        // (-z) side, which is clockwise seen from behind: negative roll here.
        let nose_up = laserprof_sim::accel::specific_force(-0.1, 0.0);
        assert!(
            Attitude::from_up(robot_vector_from_accel(&nose_up))
                .unwrap()
                .pitch
                > 0.0
        );
        let left_up = laserprof_sim::accel::specific_force(0.0, 0.1);
        let up = robot_vector_from_accel(&left_up);
        assert!(
            up.z < 0.0,
            "gravity's up leans toward the lower, right side: {up:?}"
        );
    }

    fn readings_error(text: &str) -> String {
        parse_stop_readings_csv(text, Path::new("a.csv"), ReadingUnit::Volts)
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn readings_file_errors_name_the_line() {
        let volts = ReadingUnit::Volts;
        let parse = |text: &str| parse_stop_readings_csv(text, Path::new("a.csv"), volts);
        assert_eq!(
            readings_error("stop,vx,vy,vz\n1,0,0,1\n2,0,x,1\n"),
            "a.csv:3: column 3 'vy': 'x' is not a number"
        );
        let e = readings_error("stop,vx,vy\n1,0,0\n");
        assert!(e.contains("no 'vz' column"), "{e}");
        assert_eq!(
            readings_error("stop,vx,vy,vz\n1,0,NaN,1\n"),
            "a.csv:2: column 3 'vy': 'NaN' is not a finite number"
        );
        assert_eq!(
            readings_error("vx,vy,vz\n0,0,1\n"),
            "a.csv:1: no 'stop' column: expected a header stop,vx,vy,vz"
        );
        assert_eq!(
            readings_error("stop,vx,vy,vz\n1.5,0,0,1\n"),
            "a.csv:2: column 1 'stop': '1.5': expected a whole stop number"
        );
        // ADC counts handed over as volts.
        let e = readings_error("stop,vx,vy,vz\n1,8192,8192,9000\n");
        assert!(e.contains("ADC counts"), "{e}");
        assert!(parse("stop,vx,vy,vz\n").is_err());
        let ok = parse("# c\nstop,vz,vx,vy,t\n3, 1,0,0,5\n\n4,1,0,0,6\n").unwrap();
        assert_eq!(ok.len(), 2);
        assert_eq!((ok[0].stop, ok[0].line, ok[1].stop), (3, 3, 4));
        assert_eq!(ok[0].v, Vector3::new(0.0, 0.0, 1.0));
    }

    #[test]
    fn a_readings_row_with_a_missing_stop_cell_is_refused() {
        assert_eq!(
            readings_error("vx,vy,vz,stop\n0,0,1,1\n0,0,1\n"),
            "a.csv:3: column 4 'stop': missing cell: the row has 3 cells, the table 4 columns"
        );
    }

    #[test]
    fn a_duplicated_stop_column_is_refused() {
        assert_eq!(
            readings_error("stop,vx,vy,vz,Stop\n1,0,0,1,2\n"),
            "a.csv:1: column 5 'Stop': duplicated column name (also column 1)"
        );
    }
}
