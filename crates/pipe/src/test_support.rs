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

/// The dissertation's chapter-4 example pose: offsets (0.5, 2.0) and (3.0, 3.5),
/// |PQ| = 32.358.
pub(crate) fn seed_pose() -> PoseEstimate {
    PoseEstimate::from_offsets(
        CentroidOffset { z: 0.5, y: 2.0 },
        CentroidOffset { z: 3.0, y: 3.5 },
        32.358,
    )
    .unwrap()
}

/// The dissertation's Table 6.1: the first ten records of its 36 in scan.
pub(crate) const SEED_TABLE: &str = "\
C:\\Documents and Settings\\andydettmer\\Desktop\\Data Collection 36in 20061026\\2nd set\\36in scan set2 raw.csv
10/26/2006,08:28:,PM
Image file type:,PNG
Stop #,Front/ Rear,Angular Stop,Distance Traveled,Roll Angle,Pitch Angle,Tactile Probe Measurement
1,F,0,5.74E-01,-1.13E+00,-2.54E-01,9.94E-01
1,R,0,5.74E-01,-1.13E+00,-2.54E-01,9.00E-01
1,F,1,5.74E-01,-1.13E+00,-2.54E-01,1.01E+00
1,R,1,5.74E-01,-1.13E+00,-2.54E-01,9.02E-01
1,F,2,5.74E-01,-1.13E+00,-2.54E-01,1.01E+00
1,R,2,5.74E-01,-1.13E+00,-2.54E-01,9.03E-01
1,F,3,5.74E-01,-1.13E+00,-2.54E-01,1.00E+00
1,R,3,5.74E-01,-1.13E+00,-2.54E-01,8.95E-01
1,F,4,5.74E-01,-1.13E+00,-2.54E-01,9.97E-01
1,R,4,5.74E-01,-1.13E+00,-2.54E-01,9.02E-01
";

/// [`SEED_TABLE`] with its line `n` (1-based) replaced.
pub(crate) fn seed_table_with_line(n: usize, replacement: &str) -> String {
    SEED_TABLE
        .lines()
        .enumerate()
        .map(|(i, l)| if i + 1 == n { replacement } else { l })
        .collect::<Vec<_>>()
        .join("\n")
}
