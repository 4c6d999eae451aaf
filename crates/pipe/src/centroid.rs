//! Ring centroids by the discrete Green's theorem (dissertation Eq. 2.12-2.16, 4.1-4.2).
//!
//! Two discretisations of the same boundary integrals are offered:
//!
//! - [`CentroidMethod::Polygon`], the dissertation's: the ring is the closed polygon through its
//!   points and Green's theorem is integrated exactly along its straight edges. Its error is the
//!   polygon's departure from the wall, second order in the angular step: on the dissertation's
//!   chapter-4 example (30 points per ring) it moves the front centroid by 0.02 in, i.e.
//!   theta_h by about 0.04 deg.
//! - [`CentroidMethod::Polar`]: the boundary parameterised by the head's angle,
//!   `A = 1/2 ∮ r^2 dθ`, `Q = 1/3 ∮ r^3 (cos θ, sin θ) dθ`, integrated by the trapezoidal rule
//!   in `θ`. With the evenly spaced angles of a stepper the rule is the periodic trapezoidal rule,
//!   whose error falls faster than any power of the step for a smooth wall: the dissertation's
//!   example is recovered to 1e-15 in with 30 points. Gaps (skipped samples) degrade it gracefully
//!   to second order. It needs the samples' angles, so it applies to rings as measured by a head.
//!
//! Erratum: the dissertation's Eq. 2.15 (and 4.1) divide by `1/2 Σ (y_i + y_{i+1})(x_{i+1} - x_i)`,
//! which is `-A` for a counter-clockwise ring (Eq. 2.12 has the minus sign): as printed, x̄ comes
//! out with the wrong sign. Here both moments are divided by the signed area of Eq. 2.12, so the
//! result is right for either direction of travel.

use std::f64::consts::{FRAC_PI_2, TAU};

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::ring::{SectionPoint, ValidRing};

/// How a ring's centroid is integrated (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum CentroidMethod {
    /// Green's theorem along the straight edges of the polygon of points (dissertation Eq.
    /// 4.1-4.2).
    Polygon,
    /// Green's theorem in polar form about the head, trapezoidal rule in angle (the default:
    /// spectrally accurate for evenly spaced angles).
    #[default]
    Polar,
}

/// The centroid and area of a ring, in the coordinates of the points given (relative to the
/// head's point of measurement for a ring as measured).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Centroid {
    /// Horizontal coordinate of the centroid.
    pub z: f64,
    /// Vertical coordinate of the centroid.
    pub y: f64,
    /// Enclosed area (positive), the flow area of the ring.
    pub area: f64,
}

/// The largest angular gap a ring may have between consecutive valid samples: beyond a quarter
/// turn the ring no longer goes round the head and its centroid means nothing.
pub const MAX_ANGULAR_GAP_RAD: f64 = FRAC_PI_2;

/// Centroid of the closed polygon through `points` (in order, either direction) by the
/// dissertation's discrete Green's theorem, Eq. 2.12-2.14 with the sign of Eq. 2.12 on both
/// moments.
///
/// # Errors
/// [`Error::TooFewPoints`] for fewer than 3 points; [`Error::InvalidValue`] for a non-finite
/// coordinate; [`Error::Degenerate`] when the polygon encloses no area.
pub fn polygon_centroid(what: &str, points: &[SectionPoint]) -> Result<Centroid, Error> {
    let n = points.len();
    if n < 3 {
        return Err(Error::TooFewPoints {
            what: what.to_string(),
            found: n,
            needed: 3,
        });
    }
    if let Some(i) = points
        .iter()
        .position(|p| !(p.z.is_finite() && p.y.is_finite()))
    {
        return Err(Error::invalid(
            what,
            format!("point {i} is not finite: expected finite coordinates"),
        ));
    }
    // Work about the mean vertex: the sums of squares then do not cancel catastrophically
    // for a ring far from the origin.
    let nf = n as f64;
    let z0 = points.iter().map(|p| p.z).sum::<f64>() / nf;
    let y0 = points.iter().map(|p| p.y).sum::<f64>() / nf;
    let (mut twice_minus_area, mut six_qz, mut six_qy, mut extent) = (0.0, 0.0, 0.0, 0.0f64);
    for i in 0..n {
        let (a, b) = (points[i], points[(i + 1) % n]);
        let (za, ya, zb, yb) = (a.z - z0, a.y - y0, b.z - z0, b.y - y0);
        // Eq. 2.12: A = -1/2 Σ (y_i + y_{i+1})(z_{i+1} - z_i)
        twice_minus_area += (ya + yb) * (zb - za);
        // Eq. 2.14 (about y, giving z̄): Q = 1/6 Σ (y_{i+1} - y_i)(z_i² + z_i z_{i+1} + z_{i+1}²)
        six_qz += (yb - ya) * (za * za + za * zb + zb * zb);
        // Eq. 2.13 (giving ȳ): Q = -1/6 Σ (z_{i+1} - z_i)(y_i² + y_i y_{i+1} + y_{i+1}²)
        six_qy -= (zb - za) * (ya * ya + ya * yb + yb * yb);
        extent = extent.max(za.abs()).max(ya.abs());
    }
    let signed_area = -0.5 * twice_minus_area;
    if signed_area.abs() <= 1e-12 * extent * extent || !signed_area.is_finite() {
        return Err(Error::degenerate(
            what,
            format!("the {n} points enclose no area (collinear or coincident)"),
        ));
    }
    Ok(Centroid {
        z: z0 + six_qz / (6.0 * signed_area),
        y: y0 + six_qy / (6.0 * signed_area),
        area: signed_area.abs(),
    })
}

/// Centroid of a ring as measured by a head, relative to the head's point of measurement.
///
/// # Errors
/// [`Error::Degenerate`] when consecutive valid samples are more than
/// [`MAX_ANGULAR_GAP_RAD`] apart (the ring does not go round the head) or the ring encloses no
/// area; the errors of [`polygon_centroid`] for [`CentroidMethod::Polygon`].
pub fn ring_centroid(
    what: &str,
    ring: &ValidRing,
    method: CentroidMethod,
) -> Result<Centroid, Error> {
    let gaps = angular_gaps(&ring.samples);
    let (widest, at) =
        gaps.iter().enumerate().fold(
            (0.0f64, 0),
            |(w, at), (i, &g)| if g > w { (g, i) } else { (w, at) },
        );
    if widest > MAX_ANGULAR_GAP_RAD {
        return Err(Error::degenerate(
            what,
            format!(
                "no valid sample for {:.1} deg after {:.1} deg: a ring must go round the head \
                 (largest gap at most {:.0} deg)",
                widest.to_degrees(),
                ring.samples[at].angle_rad.to_degrees(),
                MAX_ANGULAR_GAP_RAD.to_degrees()
            ),
        ));
    }
    match method {
        CentroidMethod::Polygon => polygon_centroid(what, &ring.points()),
        CentroidMethod::Polar => {
            let n = ring.samples.len();
            let (mut area, mut qz, mut qy) = (0.0, 0.0, 0.0);
            for (i, s) in ring.samples.iter().enumerate() {
                // Trapezoidal weight: half of each neighbouring gap.
                let w = 0.5 * (gaps[(i + n - 1) % n] + gaps[i]);
                let r2 = s.radius * s.radius;
                area += 0.5 * w * r2;
                qz += w * r2 * s.radius * s.angle_rad.cos() / 3.0;
                qy += w * r2 * s.radius * s.angle_rad.sin() / 3.0;
            }
            if area <= 0.0 || !area.is_finite() {
                return Err(Error::degenerate(what, "the ring encloses no area"));
            }
            Ok(Centroid {
                z: qz / area,
                y: qy / area,
                area,
            })
        }
    }
}

/// The gap from each sample to the next (the last wraps round to the first), radians.
fn angular_gaps(samples: &[crate::ring::RadialSample]) -> Vec<f64> {
    let n = samples.len();
    (0..n)
        .map(|i| {
            let next = if i + 1 < n {
                samples[i + 1].angle_rad
            } else {
                samples[0].angle_rad + TAU
            };
            next - samples[i].angle_rad
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ring::RadialSample;
    use proptest::prelude::*;

    /// Samples of a circle of radius `r` centred at (cz, cy) seen from the origin, `n` evenly
    /// spaced head angles.
    fn shifted_circle(r: f64, cz: f64, cy: f64, n: usize) -> Vec<RadialSample> {
        (0..n)
            .map(|i| {
                let t = TAU * i as f64 / n as f64;
                let (c, s) = (t.cos(), t.sin());
                // Ray from the origin: |t d - c|^2 = r^2, the positive root.
                let b = c * cz + s * cy;
                let rho = b + (b * b - (cz * cz + cy * cy - r * r)).sqrt();
                RadialSample {
                    angle_rad: t,
                    radius: rho,
                }
            })
            .collect()
    }

    #[test]
    fn unit_square_both_directions() {
        let sq =
            [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)].map(|(z, y)| SectionPoint { z, y });
        let c = polygon_centroid("square", &sq).unwrap();
        assert!(
            (c.z - 0.5).abs() < 1e-15 && (c.y - 0.5).abs() < 1e-15 && (c.area - 1.0).abs() < 1e-15
        );
        let mut rev = sq;
        rev.reverse();
        let c = polygon_centroid("square", &rev).unwrap();
        assert!(
            (c.z - 0.5).abs() < 1e-15 && (c.y - 0.5).abs() < 1e-15 && (c.area - 1.0).abs() < 1e-15
        );
    }

    #[test]
    fn seed_printed_denominator_gets_the_sign_of_z_wrong() {
        // Eq. 2.15 as printed: x̄ = (1/6 Σ dy (..)) / (1/2 Σ (y_i + y_{i+1}) dx).
        let sq: [(f64, f64); 4] = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)];
        let (mut num, mut den) = (0.0, 0.0);
        for i in 0..4 {
            let ((za, ya), (zb, yb)) = (sq[i], sq[(i + 1) % 4]);
            num += (yb - ya) * (za * za + za * zb + zb * zb) / 6.0;
            den += 0.5 * (ya + yb) * (zb - za);
        }
        assert!((num / den + 0.5).abs() < 1e-15, "printed form gives -0.5");
        let c = polygon_centroid("square", &sq.map(|(z, y)| SectionPoint { z, y })).unwrap();
        assert!((c.z - 0.5).abs() < 1e-15);
    }

    #[test]
    fn collinear_and_short_rings_are_errors() {
        let line: Vec<_> = (0..5)
            .map(|i| SectionPoint {
                z: f64::from(i),
                y: 2.0 * f64::from(i),
            })
            .collect();
        assert!(matches!(
            polygon_centroid("line", &line),
            Err(Error::Degenerate { .. })
        ));
        assert!(matches!(
            polygon_centroid("two", &line[..2]),
            Err(Error::TooFewPoints { found: 2, .. })
        ));
    }

    #[test]
    fn a_ring_that_does_not_go_round_is_an_error() {
        let mut s = shifted_circle(6.0, 0.5, 1.0, 40);
        for x in s.iter_mut().skip(10).take(12) {
            x.radius = 0.0;
        }
        let ring = ValidRing::new("gappy", &s).unwrap();
        let err = ring_centroid("gappy", &ring, CentroidMethod::Polar).unwrap_err();
        assert!(err.to_string().contains("go round"), "{err}");
    }

    #[test]
    fn polar_method_converges_much_faster_than_the_polygon() {
        let s = shifted_circle(6.0, -0.5, -2.0, 30);
        let ring = ValidRing::new("circle", &s).unwrap();
        let polar = ring_centroid("c", &ring, CentroidMethod::Polar).unwrap();
        let poly = ring_centroid("c", &ring, CentroidMethod::Polygon).unwrap();
        let e_polar = (polar.z + 0.5).hypot(polar.y + 2.0);
        let e_poly = (poly.z + 0.5).hypot(poly.y + 2.0);
        assert!(e_polar < 1e-12, "{e_polar}");
        assert!(e_poly > 1e-4 && e_poly < 0.05, "{e_poly}");
        assert!((polar.area - std::f64::consts::PI * 36.0).abs() < 1e-10);
    }

    proptest! {
        #[test]
        fn centroid_of_a_shifted_circle(r in 1.0f64..20.0, fz in -0.7f64..0.7, fy in -0.7f64..0.7, n in 24usize..400) {
            let (cz, cy) = (fz * r, fy * r);
            let s = shifted_circle(r, cz, cy, n);
            let ring = ValidRing::new("circle", &s).unwrap();
            let polar = ring_centroid("c", &ring, CentroidMethod::Polar).unwrap();
            // Spectral convergence: the error depends on how far off-centre the head is; with
            // at least 24 points and an offset below 0.7 r it is below 1e-6 r.
            prop_assert!((polar.z - cz).abs() < 1e-6 * r && (polar.y - cy).abs() < 1e-6 * r);
            // The polygon: inscribed, so the area is short by O(step^2).
            let poly = ring_centroid("c", &ring, CentroidMethod::Polygon).unwrap();
            prop_assert!(poly.area < std::f64::consts::PI * r * r);
            let step = TAU / n as f64;
            let bound = 2.0 * r * (step * (1.0 + fz.hypot(fy)) / (1.0 - fz.hypot(fy))).powi(2);
            prop_assert!((poly.z - cz).hypot(poly.y - cy) < bound);
        }
    }
}
