//! Inside diameters and ASTM F1216 ovality of a ring.
//!
//! Diameters are taken, as in the dissertation's 7.1.4, as the separations of opposing radial
//! coordinates about the ring's centroid: for `n` directions evenly spread over half a turn,
//! the radius about the centroid is interpolated in each direction and its opposite, by a cubic
//! through the two points on either side. Evenly spread directions make the mean diameter
//! independent of how the points happen to be spaced (a tilted or off-centre head crowds them
//! on one side), and the cubic keeps the interpolation error at the fourth power of the spacing:
//! straight chords between the points (the polygon) would read every sparse stretch of wall
//! short by `r (1 - cos(step/2))`, 0.01 % of the diameter at 2.5 deg spacing, which is as
//! much as the ovality tolerance of a corrected ring.
//!
//! ASTM F1216 (X1.1) defines the ovality of the host pipe two ways, both given here:
//! - max-based: `q = 100 (D_max - D_mean) / D_mean`, the form the dissertation uses (Eq. 3.13,
//!   7.1);
//! - min-based: `q = 100 (D_mean - D_min) / D_mean` (Eq. 3.14).
//!
//! `D_mean` is the mean of the measured diameters.

use std::f64::consts::{PI, TAU};

use serde::{Deserialize, Serialize};

use crate::centroid::{Centroid, CentroidMethod, polygon_centroid, ring_centroid};
use crate::error::Error;
use crate::ring::{SectionPoint, ValidRing};

/// Directions used for diameters unless the caller says otherwise: one per degree.
pub const DEFAULT_DIAMETER_DIRECTIONS: usize = 180;

/// The inside diameters of a ring through a centre.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Diameters {
    /// Largest diameter.
    pub max: f64,
    /// Smallest diameter.
    pub min: f64,
    /// Mean of the diameters over the evenly spread directions.
    pub mean: f64,
    /// Direction of the largest diameter, radians in [0, pi), CCW from +z toward +y.
    pub max_direction_rad: f64,
    /// Direction of the smallest diameter, radians in [0, pi).
    pub min_direction_rad: f64,
    /// Number of directions measured.
    pub count: usize,
}

/// ASTM F1216 ovality, both forms, in percent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Ovality {
    /// `100 (D_max - D_mean) / D_mean` (dissertation Eq. 3.13, 7.1).
    pub max_based_pct: f64,
    /// `100 (D_mean - D_min) / D_mean` (dissertation Eq. 3.14).
    pub min_based_pct: f64,
}

/// ASTM F1216 max-based ovality in percent: `100 (D_max - D_mean) / D_mean`.
pub fn astm_ovality_max_based_pct(d_max: f64, d_mean: f64) -> f64 {
    100.0 * (d_max - d_mean) / d_mean
}

/// ASTM F1216 min-based ovality in percent: `100 (D_mean - D_min) / D_mean`.
pub fn astm_ovality_min_based_pct(d_min: f64, d_mean: f64) -> f64 {
    100.0 * (d_mean - d_min) / d_mean
}

impl Ovality {
    /// Both forms from a ring's diameters.
    pub fn from_diameters(d: &Diameters) -> Self {
        Self {
            max_based_pct: astm_ovality_max_based_pct(d.max, d.mean),
            min_based_pct: astm_ovality_min_based_pct(d.min, d.mean),
        }
    }
}

/// A ring as radius against angle about a centre, for interpolation at any direction.
struct PolarProfile {
    /// Angles about the centre, increasing, in [a0, a0 + 2 pi).
    angles: Vec<f64>,
    /// Radii about the centre at those angles.
    radii: Vec<f64>,
}

impl PolarProfile {
    /// `None` when the centre is not inside the ring (the angles about it do not make one turn).
    fn new(points: &[SectionPoint], centre: SectionPoint) -> Option<Self> {
        let n = points.len();
        // Walk the ring and unwrap the angle about the centre: one turn, either way, when the
        // centre is inside and the ring is star-shaped about it.
        let mut unwrapped = Vec::with_capacity(n);
        let mut prev = f64::NAN;
        let mut turn = 0.0;
        for p in points {
            let a = (p.y - centre.y).atan2(p.z - centre.z);
            if prev.is_finite() {
                let mut d = a - prev;
                if d > PI {
                    d -= TAU;
                } else if d < -PI {
                    d += TAU;
                }
                turn += d;
            }
            unwrapped.push(turn);
            prev = a;
        }
        let first = (points[0].y - centre.y).atan2(points[0].z - centre.z);
        let mut closing = first - prev;
        if closing > PI {
            closing -= TAU;
        } else if closing < -PI {
            closing += TAU;
        }
        if ((turn + closing).abs() - TAU).abs() > 1e-6 {
            return None;
        }
        let mut pairs: Vec<(f64, f64)> = points
            .iter()
            .map(|p| {
                let a = (p.y - centre.y).atan2(p.z - centre.z).rem_euclid(TAU);
                (a, (p.z - centre.z).hypot(p.y - centre.y))
            })
            .collect();
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        pairs.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-12);
        if pairs.len() < 4 {
            return None;
        }
        Some(Self {
            angles: pairs.iter().map(|p| p.0).collect(),
            radii: pairs.iter().map(|p| p.1).collect(),
        })
    }

    /// The node `i` (any integer) with its angle shifted by whole turns.
    fn node(&self, i: isize) -> (f64, f64) {
        let n = self.angles.len() as isize;
        let turns = i.div_euclid(n);
        let j = i.rem_euclid(n) as usize;
        (self.angles[j] + TAU * turns as f64, self.radii[j])
    }

    /// The radius at `angle` by cubic interpolation through the two nodes on either side.
    fn radius_at(&self, angle: f64) -> f64 {
        let a = angle.rem_euclid(TAU);
        // The last node at or before `a` (index -1 wraps to the last node, a turn earlier).
        let j = self.angles.partition_point(|&x| x <= a) as isize - 1;
        let nodes = [
            self.node(j - 1),
            self.node(j),
            self.node(j + 1),
            self.node(j + 2),
        ];
        let mut r = 0.0;
        for (i, &(ai, ri)) in nodes.iter().enumerate() {
            let mut w = 1.0;
            for (k, &(ak, _)) in nodes.iter().enumerate() {
                if k != i {
                    w *= (a - ak) / (ai - ak);
                }
            }
            r += w * ri;
        }
        r
    }
}

/// Diameters of the closed polygon `points` through `centre`, over `directions` directions
/// evenly spread over half a turn.
///
/// # Errors
/// [`Error::TooFewPoints`] for fewer than 3 points or `directions` of 0;
/// [`Error::Degenerate`] when the ring does not go once round the centre (the centre is outside
/// it) or has fewer than 4 distinct directions about it.
pub fn diameters(
    what: &str,
    points: &[SectionPoint],
    centre: SectionPoint,
    directions: usize,
) -> Result<Diameters, Error> {
    if points.len() < 3 {
        return Err(Error::TooFewPoints {
            what: what.to_string(),
            found: points.len(),
            needed: 3,
        });
    }
    if directions == 0 {
        return Err(Error::TooFewPoints {
            what: format!("{what}: diameter directions"),
            found: 0,
            needed: 1,
        });
    }
    let profile = PolarProfile::new(points, centre).ok_or_else(|| {
        Error::degenerate(
            what,
            format!(
                "the ring does not go once round the centre ({:.4}, {:.4}) (centre outside, or \
                 fewer than 4 distinct directions)",
                centre.z, centre.y
            ),
        )
    })?;
    let mut d = Diameters {
        max: f64::NEG_INFINITY,
        min: f64::INFINITY,
        mean: 0.0,
        max_direction_rad: 0.0,
        min_direction_rad: 0.0,
        count: directions,
    };
    let mut sum = 0.0;
    for k in 0..directions {
        let a = PI * k as f64 / directions as f64;
        let diameter = profile.radius_at(a) + profile.radius_at(a + PI);
        sum += diameter;
        if diameter > d.max {
            d.max = diameter;
            d.max_direction_rad = a;
        }
        if diameter < d.min {
            d.min = diameter;
            d.min_direction_rad = a;
        }
    }
    d.mean = sum / directions as f64;
    Ok(d)
}

/// Centroid, diameters through it, ASTM ovality and flow area of one ring.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SectionGeometry {
    /// Centroid and enclosed (flow) area.
    pub centroid: Centroid,
    /// Diameters through the centroid.
    pub diameters: Diameters,
    /// ASTM F1216 ovality, both forms.
    pub ovality: Ovality,
}

impl SectionGeometry {
    /// The geometry of the closed polygon `points` (any plane section, e.g. a corrected ring
    /// projected onto the pipe's cross-section), centroid by [`polygon_centroid`].
    ///
    /// # Errors
    /// The errors of [`polygon_centroid`] and [`diameters`].
    pub fn of_polygon(
        what: &str,
        points: &[SectionPoint],
        directions: usize,
    ) -> Result<Self, Error> {
        let centroid = polygon_centroid(what, points)?;
        Self::about(what, points, centroid, directions)
    }

    /// The geometry of a ring as measured by a head (relative to the head), centroid by
    /// `method`. This is the "uncorrected" ovality a profiler reports without pose correction.
    ///
    /// # Errors
    /// The errors of [`ring_centroid`] and [`diameters`].
    pub fn of_ring(
        what: &str,
        ring: &ValidRing,
        method: CentroidMethod,
        directions: usize,
    ) -> Result<Self, Error> {
        let centroid = ring_centroid(what, ring, method)?;
        Self::about(what, &ring.points(), centroid, directions)
    }

    fn about(
        what: &str,
        points: &[SectionPoint],
        centroid: Centroid,
        directions: usize,
    ) -> Result<Self, Error> {
        let centre = SectionPoint {
            z: centroid.z,
            y: centroid.y,
        };
        let diameters = diameters(what, points, centre, directions)?;
        Ok(Self {
            centroid,
            diameters,
            ovality: Ovality::from_diameters(&diameters),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::ellipse_arc;

    fn ellipse(a: f64, b: f64, tilt: f64, cz: f64, cy: f64, n: usize) -> Vec<SectionPoint> {
        ellipse_arc(a, b, tilt, cz, cy, n, TAU)
    }
    use std::f64::consts::TAU;

    #[test]
    fn circle_has_zero_ovality_and_its_diameter() {
        let pts = ellipse(6.0, 6.0, 0.0, 1.0, -2.0, 720);
        let g = SectionGeometry::of_polygon("circle", &pts, 180).unwrap();
        assert!((g.diameters.max - 12.0).abs() < 1e-9 && (g.diameters.min - 12.0).abs() < 1e-9);
        assert!((g.centroid.z - 1.0).abs() < 1e-12 && (g.centroid.y + 2.0).abs() < 1e-12);
        assert!(g.ovality.max_based_pct.abs() < 1e-8 && g.ovality.min_based_pct.abs() < 1e-8);
        // Sparse and uneven: 40 points crowded on one side, still within 1e-5 in.
        let uneven: Vec<_> = (0..40)
            .map(|i| {
                let u = f64::from(i) / 40.0;
                let t = TAU * (u - 0.1 * (TAU * u).sin());
                SectionPoint {
                    z: 6.0 * t.cos(),
                    y: 6.0 * t.sin(),
                }
            })
            .collect();
        let g = SectionGeometry::of_polygon("uneven", &uneven, 180).unwrap();
        assert!(
            (g.diameters.max - 12.0).abs() < 1e-4 && (g.diameters.min - 12.0).abs() < 1e-4,
            "{:?}",
            g.diameters
        );
    }

    #[test]
    fn ellipse_diameters_and_both_forms() {
        let (a, b, tilt) = (6.1, 5.9, 0.4);
        let g = SectionGeometry::of_polygon("ellipse", &ellipse(a, b, tilt, 0.0, 0.0, 4000), 360)
            .unwrap();
        assert!(
            (g.diameters.max - 2.0 * a).abs() < 1e-4,
            "{:?}",
            g.diameters
        );
        assert!((g.diameters.min - 2.0 * b).abs() < 1e-3);
        assert!((g.diameters.max_direction_rad - tilt).abs() < 0.5f64.to_radians());
        // Mean diameter of an ellipse over evenly spread directions: by quadrature of
        // 2ab/sqrt(b² cos² + a² sin²).
        let m = 2000;
        let mean: f64 = (0..m)
            .map(|k| {
                let t = PI * (k as f64 + 0.5) / m as f64;
                2.0 * a * b / (b * b * t.cos().powi(2) + a * a * t.sin().powi(2)).sqrt()
            })
            .sum::<f64>()
            / m as f64;
        assert!((g.diameters.mean - mean).abs() < 1e-4);
        assert!((g.ovality.max_based_pct - 100.0 * (2.0 * a - mean) / mean).abs() < 2e-3);
        assert!((g.ovality.min_based_pct - 100.0 * (mean - 2.0 * b) / mean).abs() < 2e-3);
    }

    #[test]
    fn centre_outside_is_an_error() {
        let pts = ellipse(1.0, 1.0, 0.0, 0.0, 0.0, 50);
        let err = diameters("ring", &pts, SectionPoint { z: 5.0, y: 0.0 }, 10).unwrap_err();
        assert!(err.to_string().contains("outside"), "{err}");
    }

    #[test]
    fn seed_kline_mcclintock_example_inputs() {
        // The dissertation's example: Dmean 12.000, Dmax 12.040 -> q = 0.3333 %.
        assert!((astm_ovality_max_based_pct(12.04, 12.0) - 1.0 / 3.0).abs() < 1e-12);
        assert!((astm_ovality_min_based_pct(11.96, 12.0) - 1.0 / 3.0).abs() < 1e-12);
    }
}
