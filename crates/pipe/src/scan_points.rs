//! The scan-point CSV of this crate: one row per measured point of every ring, after repair.
//!
//! Header `stop,head,angular_stop,angle_deg,distance_in,roll_deg,pitch_deg,source,radius_in,status,defect`:
//! `head` is `F` or `R`; `source` is `laser` or `tactile`; `radius_in` is the radius from the
//! head's point of measurement (P or Q) after repair (empty when it could not be repaired);
//! `status` is `measured`, `repaired_ring`, `repaired_adjacent` or `unrepaired`; `defect` is
//! empty, `missing`, `zero` or `outlier`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::repair::{Defect, PointStatus};
use crate::ring::{Head, Source};

/// Serialises a [`Head`] as its seed letter in CSV files.
mod head_letter {
    use serde::{Deserialize, Deserializer, Serializer};

    use crate::ring::Head;

    pub fn serialize<S: Serializer>(head: &Head, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_char(head.letter())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Head, D::Error> {
        let text = String::deserialize(d)?;
        let mut chars = text.trim().chars();
        match (chars.next(), chars.next()) {
            (Some(c), None) => Head::from_letter(c),
            _ => None,
        }
        .ok_or_else(|| {
            serde::de::Error::custom(format!("head '{text}': expected F (front) or R (rear)"))
        })
    }
}

/// One row of the scan-point CSV.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScanPoint {
    /// Robot stop number.
    pub stop: u32,
    /// Front or rear head (`F` or `R` in the file).
    #[serde(with = "head_letter")]
    pub head: Head,
    /// Stepper angular stop.
    pub angular_stop: u32,
    /// Head angle, degrees counter-clockwise from the robot's right (+z') toward its top.
    pub angle_deg: f64,
    /// Cumulative axial distance of the stop, inches.
    pub distance_in: f64,
    /// Accelerometer roll at the stop, degrees.
    pub roll_deg: f64,
    /// Accelerometer pitch at the stop, degrees.
    pub pitch_deg: f64,
    /// Laser or tactile.
    pub source: Source,
    /// Radius from the head's point of measurement after repair, inches; `None` when it could
    /// not be repaired.
    pub radius_in: Option<f64>,
    /// Measured or how it was repaired.
    pub status: PointStatus,
    /// What was wrong with the reading, if anything.
    pub defect: Option<Defect>,
}

/// Writes scan points as the scan-point CSV.
///
/// # Errors
/// [`Error::Output`] if the CSV writer fails (it writes to memory, so only on a serde error).
pub fn write_scan_points(points: &[ScanPoint]) -> Result<String, Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for p in points {
        w.serialize(p).map_err(|e| Error::Output {
            what: "scan-point CSV".into(),
            message: e.to_string(),
        })?;
    }
    let bytes = w.into_inner().map_err(|e| Error::Output {
        what: "scan-point CSV".into(),
        message: e.to_string(),
    })?;
    String::from_utf8(bytes).map_err(|e| Error::Output {
        what: "scan-point CSV".into(),
        message: e.to_string(),
    })
}

/// Reads the scan-point CSV.
///
/// # Errors
/// [`Error::ScanFile`] naming the line of a row that does not parse (a bad head letter, a
/// number that is not one, a non-finite value).
pub fn read_scan_points(text: &str, file: &Path) -> Result<Vec<ScanPoint>, Error> {
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let mut out = Vec::new();
    for row in r.deserialize::<ScanPoint>() {
        let p = row.map_err(|e| Error::ScanFile {
            file: file.to_path_buf(),
            line: e.position().map_or(0, |p| p.line() as usize),
            message: e.to_string(),
        })?;
        let finite = [p.angle_deg, p.distance_in, p.roll_deg, p.pitch_deg]
            .iter()
            .chain(p.radius_in.iter())
            .all(|v| v.is_finite());
        if !finite {
            return Err(Error::ScanFile {
                file: file.to_path_buf(),
                line: out.len() + 2,
                message: "a value is not finite".into(),
            });
        }
        out.push(p);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scan_points_round_trip() {
        let points = vec![
            ScanPoint {
                stop: 1,
                head: Head::Front,
                angular_stop: 0,
                angle_deg: 0.0,
                distance_in: 0.574,
                roll_deg: -1.13,
                pitch_deg: -0.254,
                source: Source::Tactile,
                radius_in: Some(5.994),
                status: PointStatus::Measured,
                defect: None,
            },
            ScanPoint {
                stop: 1,
                head: Head::Rear,
                angular_stop: 1,
                angle_deg: 1.8,
                distance_in: 0.574,
                roll_deg: -1.13,
                pitch_deg: -0.254,
                source: Source::Laser,
                radius_in: None,
                status: PointStatus::Unrepaired,
                defect: Some(Defect::Missing),
            },
        ];
        let text = write_scan_points(&points).unwrap();
        assert!(text.starts_with(
            "stop,head,angular_stop,angle_deg,distance_in,roll_deg,pitch_deg,source,radius_in,status,defect\n"
        ));
        assert!(text.contains(",laser,,unrepaired,missing"), "{text}");
        assert_eq!(read_scan_points(&text, Path::new("p.csv")).unwrap(), points);
        let bad = text.replace(",F,", ",Q,");
        assert!(
            read_scan_points(&bad, Path::new("p.csv"))
                .unwrap_err()
                .to_string()
                .contains("p.csv:2")
        );
    }
}
