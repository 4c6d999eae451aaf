//! Test fixtures shared by the unit tests of several modules.

#![allow(clippy::unwrap_used)] // fixtures of known-good input

use crate::pose::{CentroidOffset, PoseEstimate};
use crate::ring::SectionPoint;

/// `n` points evenly spaced over the first `arc` radians of an ellipse with semi-axes `a`
/// (along `tilt`) and `b`, centred on `(cz, cy)`.
pub(crate) fn ellipse_arc(
    a: f64,
    b: f64,
    tilt: f64,
    cz: f64,
    cy: f64,
    n: usize,
    arc: f64,
) -> Vec<SectionPoint> {
    let (s, c) = tilt.sin_cos();
    (0..n)
        .map(|i| {
            let t = arc * i as f64 / n as f64;
            let (u, v) = (a * t.cos(), b * t.sin());
            SectionPoint {
                z: cz + c * u - s * v,
                y: cy + s * u + c * v,
            }
        })
        .collect()
}

/// The seed's chapter-4 example pose (VECTORS.md): offsets (0.5, 2.0) and (3.0, 3.5),
/// |PQ| = 32.358.
pub(crate) fn seed_pose() -> PoseEstimate {
    PoseEstimate::from_offsets(
        CentroidOffset { z: 0.5, y: 2.0 },
        CentroidOffset { z: 3.0, y: 3.5 },
        32.358,
    )
    .unwrap()
}
