//! Rings of radial measurements: one revolution of a head at one stop.
//!
//! A head measures the radius `r` from its point of measurement (P at the rear, Q at the front)
//! at angle `theta`, counter-clockwise from the robot's right (+z') toward its top (+y') as seen
//! from behind the robot (dissertation Eq. 4.9-4.10, Fig. 4.8): `z = r cos theta`, `y = r sin
//! theta`.

use std::f64::consts::TAU;
use std::path::Path;

use laserprof_stats::text_table::{InputLimits, TableFormat, TextTable, read_text_file};
use serde::{Deserialize, Serialize};

use crate::error::Error;

/// Which radial measuring head took a ring.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Head {
    /// The rear head, point of measurement P (the origin of the robot frame).
    Rear,
    /// The front head, point of measurement Q, `|PQ|` ahead of P along the robot's axis.
    Front,
}

impl Head {
    /// Both heads, front first (the order of the dissertation's records).
    pub const BOTH: [Head; 2] = [Head::Front, Head::Rear];

    /// The head's point of measurement on the robot's x axis, given `|PQ|`: 0 for the rear
    /// head, `pq` for the front head.
    pub fn axial_position(self, pq: f64) -> f64 {
        match self {
            Self::Rear => 0.0,
            Self::Front => pq,
        }
    }
}

/// The dissertation's letters for the heads (`F` front, `R` rear).
impl Head {
    /// The dissertation's letter: `F` or `R`.
    pub fn letter(self) -> char {
        match self {
            Self::Front => 'F',
            Self::Rear => 'R',
        }
    }

    /// The head of a letter (`F`/`R`, either case).
    pub fn from_letter(c: char) -> Option<Self> {
        match c.to_ascii_uppercase() {
            'F' => Some(Self::Front),
            'R' => Some(Self::Rear),
            _ => None,
        }
    }

    /// A lowercase word for file names and reports.
    pub fn word(self) -> &'static str {
        match self {
            Self::Front => "front",
            Self::Rear => "rear",
        }
    }
}

/// Where a radius came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// The camera-laser head (images, peaks, a head model).
    Laser,
    /// The tactile probe.
    Tactile,
}

impl Source {
    /// The word used in files.
    pub fn word(self) -> &'static str {
        match self {
            Self::Laser => "laser",
            Self::Tactile => "tactile",
        }
    }
}

/// One radial measurement: angle (radians, robot frame, CCW from +z' toward +y' seen from
/// behind) and radius from the head's point of measurement (inches or any one length unit).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RadialSample {
    /// Angle in radians, counter-clockwise from the robot's right (+z') toward its top (+y').
    pub angle_rad: f64,
    /// Radius from the head's point of measurement; zero, negative or non-finite means the head
    /// returned no measurement at this angle.
    pub radius: f64,
}

impl RadialSample {
    /// A sample from an angle in degrees (as in ring files) and a radius.
    pub fn from_degrees(angle_deg: f64, radius: f64) -> Self {
        Self {
            angle_rad: angle_deg.to_radians(),
            radius,
        }
    }

    /// True when the head returned a usable radius (finite and positive) at a finite angle.
    pub fn is_valid(&self) -> bool {
        self.radius.is_finite() && self.radius > 0.0 && self.angle_rad.is_finite()
    }

    /// The point in the measurement plane, relative to the head's point of measurement.
    pub fn point(&self) -> SectionPoint {
        SectionPoint::from_polar(self.angle_rad, self.radius)
    }
}

/// A point in a plane perpendicular to the robot's (or the pipe's) x axis: `z` horizontal to the
/// right, `y` up.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SectionPoint {
    /// Horizontal coordinate (to the right).
    pub z: f64,
    /// Vertical coordinate (up).
    pub y: f64,
}

impl SectionPoint {
    /// The point at `radius` along the direction `angle_rad` (CCW from +z toward +y).
    pub fn from_polar(angle_rad: f64, radius: f64) -> Self {
        Self {
            z: radius * angle_rad.cos(),
            y: radius * angle_rad.sin(),
        }
    }
}

/// The valid samples of a ring in increasing angle, with the indices of the samples that were
/// left out because the head returned nothing there (so nothing is dropped silently).
#[derive(Debug, Clone, PartialEq)]
pub struct ValidRing {
    /// Valid samples, angles reduced to [0, 2 pi) and sorted increasing.
    pub samples: Vec<RadialSample>,
    /// Indices (into the input) of the samples that were not valid.
    pub skipped: Vec<usize>,
}

impl ValidRing {
    /// Keeps the valid samples of `samples` in angular order. A zero or non-finite radius is
    /// "no measurement" and skipped; a negative radius is no such thing (a radius from the
    /// head's point of measurement cannot be negative: a sign or zero error upstream) and
    /// refuses the ring.
    ///
    /// # Errors
    /// [`Error::InvalidValue`] naming `what` and the sample for a negative radius;
    /// [`Error::TooFewPoints`] when fewer than 3 samples are valid (an all-zero ring included),
    /// naming `what`.
    pub fn new(what: &str, samples: &[RadialSample]) -> Result<Self, Error> {
        let mut valid = Vec::with_capacity(samples.len());
        let mut skipped = Vec::new();
        for (i, s) in samples.iter().enumerate() {
            if s.radius < 0.0 {
                return Err(Error::invalid(
                    format!(
                        "{what}: sample {} (angle {:.2} deg)",
                        i + 1,
                        s.angle_rad.to_degrees()
                    ),
                    format!(
                        "radius {}: a radius from the head cannot be negative (0 or empty is \
                         no measurement)",
                        s.radius
                    ),
                ));
            }
            if s.is_valid() {
                valid.push(RadialSample {
                    angle_rad: s.angle_rad.rem_euclid(TAU),
                    radius: s.radius,
                });
            } else {
                skipped.push(i);
            }
        }
        if valid.len() < 3 {
            return Err(Error::TooFewPoints {
                what: what.to_string(),
                found: valid.len(),
                needed: 3,
            });
        }
        valid.sort_by(|a, b| a.angle_rad.total_cmp(&b.angle_rad));
        Ok(Self {
            samples: valid,
            skipped,
        })
    }

    /// The samples as points in the measurement plane, relative to the head.
    pub fn points(&self) -> Vec<SectionPoint> {
        self.samples.iter().map(RadialSample::point).collect()
    }
}

/// The header of a ring file.
pub const RING_HEADER: [&str; 2] = ["angle_deg", "radius"];

/// Reads a ring file: CSV with the header `angle_deg,radius` and one sample per line, read
/// strictly by [`TextTable`]. An empty radius or a radius of 0 is "no measurement" (the
/// dissertation's loggers write 0); a negative radius, or anything else that is not a finite
/// number, is an error. `source` names the file in errors.
///
/// # Errors
/// [`Error::Input`] naming `source`, the line and the column for a wrong header, a malformed
/// line (a row of the wrong width), a non-numeric, non-finite or negative value, or an empty
/// file.
pub fn parse_ring_csv(text: &str, source: &str) -> Result<Vec<RadialSample>, Error> {
    let table = TextTable::parse(text, source, &TableFormat::default())?;
    table.require_header(&RING_HEADER)?;
    if table.rows().is_empty() {
        return Err(table
            .header_error("no samples: expected one `angle_deg,radius` line per sample")
            .into());
    }
    table
        .rows()
        .iter()
        .map(|row| -> Result<RadialSample, Error> {
            let angle_deg = table.number(row, 0)?;
            let radius = table.optional_number(row, 1)?.unwrap_or(0.0);
            if radius < 0.0 {
                return Err(table
                    .cell_error(
                        row,
                        1,
                        format!("radius {radius} is negative: expected 0 or empty (no measurement) or a positive radius"),
                    )
                    .into());
            }
            Ok(RadialSample::from_degrees(angle_deg, radius))
        })
        .collect()
}

/// Reads and parses the ring file at `path` (see [`parse_ring_csv`]) within the default
/// [`InputLimits`].
///
/// # Errors
/// [`Error::Input`] when the file cannot be read, passes a limit or is not text, else as
/// [`parse_ring_csv`].
pub fn read_ring_csv(path: &Path) -> Result<Vec<RadialSample>, Error> {
    let text = read_text_file(path, &InputLimits::default())?;
    parse_ring_csv(&text, &path.display().to_string())
}

/// Writes samples as a ring file (`angle_deg,radius`; a missing measurement as an empty radius).
pub fn ring_csv(samples: &[RadialSample]) -> String {
    let mut out = String::from("angle_deg,radius\n");
    for s in samples {
        let radius = if s.is_valid() {
            format!("{}", s.radius)
        } else {
            String::new()
        };
        out.push_str(&format!("{},{radius}\n", s.angle_rad.to_degrees()));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_files_round_trip() {
        let s = vec![
            RadialSample::from_degrees(0.0, 6.25),
            RadialSample::from_degrees(120.0, 0.0),
            RadialSample::from_degrees(240.0, 5.5),
        ];
        let text = ring_csv(&s);
        let back = parse_ring_csv(&text, "r.csv").unwrap();
        assert_eq!(back.len(), 3);
        assert!((back[0].radius - 6.25).abs() < 1e-15 && !back[1].is_valid());
        assert!((back[2].angle_rad - s[2].angle_rad).abs() < 1e-12);
    }

    fn ring_error(text: &str) -> String {
        parse_ring_csv(text, "r.csv").unwrap_err().to_string()
    }

    #[test]
    fn a_non_finite_ring_cell_names_line_and_column() {
        assert_eq!(
            ring_error("angle_deg,radius\n0,6\n90,NaN\n"),
            "r.csv:3: column 2 'radius': 'NaN' is not a finite number"
        );
        assert_eq!(
            ring_error("angle_deg,radius\ninf,6\n"),
            "r.csv:2: column 1 'angle_deg': 'inf' is not a finite number"
        );
    }

    #[test]
    fn a_wrong_ring_header_names_the_expected_one() {
        assert_eq!(
            ring_error("angle,r\n0,6\n"),
            "r.csv:1: header 'angle,r': expected `angle_deg,radius`"
        );
    }

    #[test]
    fn an_empty_or_header_only_ring_file_is_refused() {
        assert_eq!(
            ring_error("angle_deg,radius\n"),
            "r.csv:1: no samples: expected one `angle_deg,radius` line per sample"
        );
        assert_eq!(
            ring_error(""),
            "r.csv: empty file; expected a header row naming the columns"
        );
    }

    #[test]
    fn a_ring_row_with_an_extra_cell_is_refused() {
        assert_eq!(
            ring_error("angle_deg,radius\n0,6,7\n"),
            "r.csv:2: column 3: extra cell: the row has 3 cells, the table 2 columns"
        );
    }

    #[test]
    fn a_ring_row_with_a_missing_cell_is_refused() {
        assert_eq!(
            ring_error("angle_deg,radius\n0,6\n90\n"),
            "r.csv:3: column 2 'radius': missing cell: the row has 1 cells, the table 2 columns"
        );
    }

    #[test]
    fn a_duplicated_ring_column_is_refused() {
        assert_eq!(
            ring_error("angle_deg,angle_deg\n0,6\n"),
            "r.csv:1: column 2 'angle_deg': duplicated column name (also column 1)"
        );
    }

    #[test]
    fn a_negative_radius_is_refused_with_its_line() {
        assert_eq!(
            ring_error("angle_deg,radius\n0,6\n90,-0.5\n"),
            "r.csv:3: column 2 'radius': radius -0.5 is negative: expected 0 or empty (no measurement) or a positive radius"
        );
    }

    #[test]
    fn invalid_samples_are_skipped_and_counted() {
        let s = [
            RadialSample::from_degrees(0.0, 6.0),
            RadialSample::from_degrees(90.0, 0.0),
            RadialSample::from_degrees(180.0, f64::NAN),
            RadialSample::from_degrees(270.0, 6.0),
            RadialSample::from_degrees(-45.0, 6.0),
        ];
        let ring = ValidRing::new("test ring", &s).unwrap();
        assert_eq!(ring.skipped, vec![1, 2]);
        assert_eq!(ring.samples.len(), 3);
        // -45 deg became 315 deg and sorts last.
        assert!((ring.samples[2].angle_rad - 315f64.to_radians()).abs() < 1e-12);
    }

    #[test]
    fn a_negative_radius_refuses_the_ring_naming_the_sample() {
        let mut s: Vec<_> = (0..8)
            .map(|i| RadialSample::from_degrees(45.0 * f64::from(i), 6.0))
            .collect();
        s[3].radius = -6.0;
        let msg = ValidRing::new("ring.csv", &s).unwrap_err().to_string();
        assert!(
            msg.contains("ring.csv: sample 4 (angle 135")
                && msg.contains("radius -6")
                && msg.contains("cannot be negative"),
            "{msg}"
        );
        // Zero stays "no measurement"; the smallest positive radius is a measurement.
        s[3].radius = 0.0;
        s[4].radius = f64::MIN_POSITIVE;
        let ring = ValidRing::new("ring.csv", &s).unwrap();
        assert_eq!((ring.skipped.clone(), ring.samples.len()), (vec![3], 7));
    }

    #[test]
    fn an_all_zero_ring_is_an_error_naming_the_ring() {
        let s: Vec<_> = (0..10)
            .map(|i| RadialSample::from_degrees(36.0 * f64::from(i), 0.0))
            .collect();
        let err = ValidRing::new("rear ring of stop 3", &s).unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("rear ring of stop 3") && msg.contains("0 valid"),
            "{msg}"
        );
    }
}
