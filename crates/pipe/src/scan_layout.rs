//! The layout of a scan: a raw data file checked and indexed, its stops in order with their
//! distance and attitude, each record at its (stop, head, angular stop) slot.

use std::collections::HashMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::raw_file::RawScan;
use crate::ring::Head;

/// The per-stop values of a scan, from its first record at each stop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StopInfo {
    /// Robot stop number.
    pub stop: u32,
    /// Distance travelled since the previous stop, inches.
    pub increment_in: f64,
    /// Cumulative distance from the start of the scan (dissertation 7.1.1 step 1), inches.
    pub distance_in: f64,
    /// Accelerometer roll, degrees.
    pub roll_deg: f64,
    /// Accelerometer pitch, degrees.
    pub pitch_deg: f64,
    /// Standard uncertainty of `roll_deg`, degrees, when the angles come from a calibrated
    /// accelerometer ([`crate::accel`]); `None` for the raw file's logged angles.
    #[serde(default)]
    pub u_roll_deg: Option<f64>,
    /// Standard uncertainty of `pitch_deg`, degrees (as `u_roll_deg`).
    #[serde(default)]
    pub u_pitch_deg: Option<f64>,
}

/// A raw scan checked and indexed: stops in order, each record at its (stop, head, angular
/// stop) slot.
#[derive(Debug, Clone)]
pub struct ScanLayout {
    /// One entry per stop, in scan order.
    pub stops: Vec<StopInfo>,
    /// Angular stops per ring (one more than the largest angular stop in the file, or the
    /// stepper's setting when given).
    pub stops_per_rev: u32,
    /// `slots[stop index][head][angular stop]`: index into the scan's records, or `None`
    /// when the file has no record there (a missing record, flagged downstream).
    pub slots: Vec<[Vec<Option<usize>>; 2]>,
}

fn head_index(head: Head) -> usize {
    match head {
        Head::Front => 0,
        Head::Rear => 1,
    }
}

impl ScanLayout {
    /// Checks a raw scan and indexes its records.
    ///
    /// `stops_per_rev` is the ring resolution; `None` takes one more than the largest angular
    /// stop in the file.
    ///
    /// # Errors
    /// [`Error::ScanFile`] naming the line when stops go backwards (out of order), when a
    /// (stop, head, angular stop) appears twice, when an angular stop is not below
    /// `stops_per_rev`, or when the distance, roll or pitch changes within one stop.
    pub fn new(scan: &RawScan, file: &Path, stops_per_rev: Option<u32>) -> Result<Self, Error> {
        let err = |line: usize, message: String| Error::ScanFile {
            file: file.to_path_buf(),
            line,
            message,
        };
        let max_angular = scan
            .records
            .iter()
            .map(|r| r.angular_stop)
            .max()
            .unwrap_or(0);
        let per_rev = stops_per_rev.unwrap_or(max_angular + 1);
        let mut stops: Vec<StopInfo> = Vec::new();
        let mut slots: Vec<[Vec<Option<usize>>; 2]> = Vec::new();
        let mut first_line: HashMap<(u32, Head, u32), usize> = HashMap::new();
        let mut distance = 0.0;
        for (i, r) in scan.records.iter().enumerate() {
            if r.angular_stop >= per_rev {
                return Err(err(
                    r.line,
                    format!(
                        "angular stop {} is outside the ring of {per_rev} stops (0..{})",
                        r.angular_stop,
                        per_rev - 1
                    ),
                ));
            }
            match stops.last() {
                Some(last) if r.stop < last.stop => {
                    return Err(err(
                        r.line,
                        format!(
                            "stops out of order: stop {} after stop {} (records must be in \
                             increasing stop order)",
                            r.stop, last.stop
                        ),
                    ));
                }
                Some(last) if r.stop == last.stop => {
                    for (what, a, b) in [
                        (
                            "distance traveled",
                            last.increment_in,
                            r.distance_traveled_in,
                        ),
                        ("roll angle", last.roll_deg, r.roll_deg),
                        ("pitch angle", last.pitch_deg, r.pitch_deg),
                    ] {
                        if a != b {
                            return Err(err(
                                r.line,
                                format!(
                                    "{what} {b} differs from {a} earlier in stop {}: one value \
                                     per stop is expected",
                                    r.stop
                                ),
                            ));
                        }
                    }
                }
                _ => {
                    distance += r.distance_traveled_in;
                    stops.push(StopInfo {
                        stop: r.stop,
                        increment_in: r.distance_traveled_in,
                        distance_in: distance,
                        roll_deg: r.roll_deg,
                        pitch_deg: r.pitch_deg,
                        u_roll_deg: None,
                        u_pitch_deg: None,
                    });
                    let n = per_rev as usize;
                    slots.push([vec![None; n], vec![None; n]]);
                }
            }
            if let Some(&prev) = first_line.get(&(r.stop, r.head, r.angular_stop)) {
                return Err(err(
                    r.line,
                    format!(
                        "stop {} head {} angular stop {} appears twice (first at line {prev})",
                        r.stop,
                        r.head.letter(),
                        r.angular_stop
                    ),
                ));
            }
            first_line.insert((r.stop, r.head, r.angular_stop), r.line);
            if let Some(slot) = slots.last_mut() {
                slot[head_index(r.head)][r.angular_stop as usize] = Some(i);
            }
        }
        Ok(Self {
            stops,
            stops_per_rev: per_rev,
            slots,
        })
    }

    /// The record index at (stop index, head, angular stop), if the file has one.
    pub fn record(&self, stop_index: usize, head: Head, angular_stop: usize) -> Option<usize> {
        self.slots
            .get(stop_index)
            .and_then(|s| s[head_index(head)].get(angular_stop).copied().flatten())
    }

    /// The number of (stop, head, angular stop) slots without a record.
    pub fn missing_records(&self) -> usize {
        self.slots
            .iter()
            .flat_map(|s| s.iter())
            .flat_map(|v| v.iter())
            .filter(|r| r.is_none())
            .count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raw_file::parse_raw_scan;
    use crate::test_support::{SEED_TABLE, seed_table_with_line as with_line};

    #[test]
    fn stops_out_of_order_and_duplicates_are_errors() {
        let mut text = SEED_TABLE.to_string();
        text.push_str("2,F,0,5.0E-01,-1.1E+00,-2.5E-01,9.9E-01\n");
        text.push_str("1,F,1,5.0E-01,-1.1E+00,-2.5E-01,9.9E-01\n");
        let scan = parse_raw_scan(&text, Path::new("o.csv")).unwrap();
        let e = ScanLayout::new(&scan, Path::new("o.csv"), None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("o.csv:16") && e.contains("out of order"), "{e}");
        let dup = with_line(7, "1,F,0,5.74E-01,-1.13E+00,-2.54E-01,1.01E+00");
        let scan = parse_raw_scan(&dup, Path::new("d.csv")).unwrap();
        let e = ScanLayout::new(&scan, Path::new("d.csv"), None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("appears twice") && e.contains("line 5"), "{e}");
        let moved = with_line(7, "1,F,1,9.0E-01,-1.13E+00,-2.54E-01,1.01E+00");
        let scan = parse_raw_scan(&moved, Path::new("m.csv")).unwrap();
        assert!(
            ScanLayout::new(&scan, Path::new("m.csv"), None)
                .unwrap_err()
                .to_string()
                .contains("distance traveled")
        );
        let scan = parse_raw_scan(SEED_TABLE, Path::new("t.csv")).unwrap();
        assert!(
            ScanLayout::new(&scan, Path::new("t.csv"), Some(4))
                .unwrap_err()
                .to_string()
                .contains("outside the ring")
        );
    }

    #[test]
    fn missing_records_are_counted_and_distances_accumulate() {
        let mut text = SEED_TABLE.to_string();
        text.push_str("2,F,0,5.0E-01,-1.1E+00,-2.5E-01,9.9E-01\n");
        text.push_str("2,R,3,5.0E-01,-1.1E+00,-2.5E-01,9.9E-01\n");
        let scan = parse_raw_scan(&text, Path::new("o.csv")).unwrap();
        let layout = ScanLayout::new(&scan, Path::new("o.csv"), None).unwrap();
        assert_eq!(layout.stops.len(), 2);
        assert!((layout.stops[1].distance_in - 1.074).abs() < 1e-12);
        assert_eq!(layout.missing_records(), 8);
        assert_eq!(layout.record(1, Head::Front, 1), None);
    }
}
