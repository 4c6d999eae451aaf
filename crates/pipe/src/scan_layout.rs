//! The layout of a scan: a raw data file checked and indexed, its stops in order with their
//! distance and attitude, each record at its (stop, head, angular stop) slot.

use std::collections::{HashMap, HashSet};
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

/// The most angular stops a ring may have, given or read from a file (a stepper of 200 full
/// steps in sixteenth steps gives 3,200; this leaves room for any real head).
pub const MAX_STOPS_PER_REV: u32 = 100_000;

/// The most (stop, head, angular stop) slots a scan may have per record of its raw file: a
/// layout that would leave more than 15 of every 16 slots empty is not a scan but a stray
/// index (or a wrong stops-per-revolution), and its rings would cost memory out of all
/// proportion to the file.
pub const MAX_SLOTS_PER_RECORD: usize = 16;

impl ScanLayout {
    /// Checks a raw scan and indexes its records.
    ///
    /// `stops_per_rev` is the ring resolution; `None` takes one more than the largest angular
    /// stop in the file, provided the file supports it: its fullest ring (one head at one stop)
    /// holds at least half that many records.
    ///
    /// Every size is checked against the records before anything is allocated: an angular
    /// stop of at most [`MAX_STOPS_PER_REV`]` - 1`, a ring of at most [`MAX_STOPS_PER_REV`]
    /// stops, and at most [`MAX_SLOTS_PER_RECORD`] slots (stops x stops per revolution x 2
    /// heads) per record, so that the layout and the rings made from it stay proportional to
    /// the file.
    ///
    /// # Errors
    /// [`Error::ScanFile`] naming the line when stops go backwards (out of order), when a
    /// (stop, head, angular stop) appears twice, when an angular stop is not below
    /// `stops_per_rev` or [`MAX_STOPS_PER_REV`], when the largest angular stop is not
    /// supported by the fullest ring, or when the distance, roll or pitch changes within one
    /// stop; [`Error::Config`] naming the file when `stops_per_rev` is 0 or above
    /// [`MAX_STOPS_PER_REV`], or the layout has more than [`MAX_SLOTS_PER_RECORD`] slots per
    /// record.
    pub fn new(scan: &RawScan, file: &Path, stops_per_rev: Option<u32>) -> Result<Self, Error> {
        let err = |line: usize, message: String| Error::ScanFile {
            file: file.to_path_buf(),
            line,
            message,
        };
        let config_err = |message: String| Error::Config {
            what: format!("{}: stops per revolution", file.display()),
            message,
        };
        if let Some(r) = scan
            .records
            .iter()
            .find(|r| r.angular_stop >= MAX_STOPS_PER_REV)
        {
            return Err(err(
                r.line,
                format!(
                    "angular stop {} is outside any ring: at most {MAX_STOPS_PER_REV} stops per \
                     revolution (0..{}) are allowed",
                    r.angular_stop,
                    MAX_STOPS_PER_REV - 1
                ),
            ));
        }
        let per_rev = match stops_per_rev {
            Some(n) if n == 0 || n > MAX_STOPS_PER_REV => {
                return Err(config_err(format!(
                    "{n}: expected 1 to {MAX_STOPS_PER_REV} angular stops per revolution"
                )));
            }
            Some(n) => n,
            None => inferred_stops_per_rev(scan).map_err(|(line, message)| err(line, message))?,
        };
        let stop_count = distinct_stops(scan);
        let slot_count = 2 * stop_count * per_rev as usize;
        if slot_count > MAX_SLOTS_PER_RECORD * scan.records.len() {
            return Err(config_err(format!(
                "{stop_count} stops x {per_rev} angular stops x 2 heads = {slot_count} slots for \
                 {} records: at most {MAX_SLOTS_PER_RECORD} slots per record are allowed (a \
                 stray angular stop, or a wrong stops per revolution?)",
                scan.records.len()
            )));
        }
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

/// One more than the largest angular stop of `scan`, when its fullest ring (the records of one
/// head at one stop) holds at least half that many records; otherwise the line of the record
/// with the largest angular stop and why it is refused.
fn inferred_stops_per_rev(scan: &RawScan) -> Result<u32, (usize, String)> {
    let Some(largest) = scan.records.iter().max_by_key(|r| r.angular_stop) else {
        return Ok(1);
    };
    let per_rev = largest.angular_stop + 1;
    let mut ring_sizes: HashMap<(u32, Head), usize> = HashMap::new();
    for r in &scan.records {
        *ring_sizes.entry((r.stop, r.head)).or_default() += 1;
    }
    let fullest = ring_sizes.values().copied().max().unwrap_or(0);
    if 2 * fullest >= per_rev as usize {
        Ok(per_rev)
    } else {
        Err((
            largest.line,
            format!(
                "angular stop {} would make rings of {per_rev} stops, but the fullest ring \
                 holds {fullest} records: give the stops per revolution if the rings are \
                 really that large",
                largest.angular_stop
            ),
        ))
    }
}

/// The number of different stop numbers in `scan`.
fn distinct_stops(scan: &RawScan) -> usize {
    scan.records
        .iter()
        .map(|r| r.stop)
        .collect::<HashSet<_>>()
        .len()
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

    /// The peak resident memory of this process so far, bytes (Linux only).
    fn peak_resident_bytes() -> Option<u64> {
        let status = std::fs::read_to_string("/proc/self/status").ok()?;
        let kb: u64 = status
            .lines()
            .find_map(|l| l.strip_prefix("VmHWM:"))?
            .trim()
            .trim_end_matches("kB")
            .trim()
            .parse()
            .ok()?;
        Some(kb * 1024)
    }

    #[test]
    fn a_huge_angular_stop_is_an_error_before_anything_is_allocated() {
        let text = with_line(9, "1,F,99999999,5.74E-01,-1.13E+00,-2.54E-01,1.01E+00");
        let scan = parse_raw_scan(&text, Path::new("h.csv")).unwrap();
        for given in [None, Some(5), Some(MAX_STOPS_PER_REV)] {
            let e = ScanLayout::new(&scan, Path::new("h.csv"), given)
                .unwrap_err()
                .to_string();
            assert!(e.contains("h.csv:9") && e.contains("99999999"), "{e}");
            assert!(e.contains("0..99999"), "{e}");
        }
        // Rings of 100,000 stops would take gigabytes for this file; nothing near that was
        // touched (the limit leaves room for the test harness and the other tests).
        if let Some(peak) = peak_resident_bytes() {
            assert!(peak < 512 << 20, "peak resident memory {peak} bytes");
        }
    }

    #[test]
    fn a_ring_size_the_records_do_not_support_is_refused() {
        // One stray index within the limit: the fullest ring holds 5 records, not 50,000.
        let text = with_line(9, "1,F,99999,5.74E-01,-1.13E+00,-2.54E-01,1.01E+00");
        let scan = parse_raw_scan(&text, Path::new("s.csv")).unwrap();
        let e = ScanLayout::new(&scan, Path::new("s.csv"), None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s.csv:9") && e.contains("fullest ring holds 5"),
            "{e}"
        );
        // The same ring size given explicitly leaves 199,990 of 200,000 slots empty.
        let e = ScanLayout::new(&scan, Path::new("s.csv"), Some(100_000))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s.csv") && e.contains("200000 slots for 10 records"),
            "{e}"
        );
        // Zero and too many stops per revolution name the allowed range.
        let seed = parse_raw_scan(SEED_TABLE, Path::new("t.csv")).unwrap();
        for bad in [0, MAX_STOPS_PER_REV + 1] {
            let e = ScanLayout::new(&seed, Path::new("t.csv"), Some(bad))
                .unwrap_err()
                .to_string();
            assert!(e.contains("t.csv") && e.contains("1 to 100000"), "{e}");
        }
        // Half a ring is supported: angular stops 0, 2, 4 and 6 of one head make rings of 7.
        let sparse: String = SEED_TABLE
            .lines()
            .take(4)
            .chain(
                ["0", "2", "4", "6"]
                    .map(|k| format!("1,F,{k},5.74E-01,-1.13E+00,-2.54E-01,1.01E+00"))
                    .iter()
                    .map(String::as_str),
            )
            .collect::<Vec<_>>()
            .join("\n");
        let scan = parse_raw_scan(&sparse, Path::new("p.csv")).unwrap();
        let layout = ScanLayout::new(&scan, Path::new("p.csv"), None).unwrap();
        assert_eq!(layout.stops_per_rev, 7);
        assert_eq!(layout.missing_records(), 10);
    }
}
