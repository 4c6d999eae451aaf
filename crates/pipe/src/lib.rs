//! laserprof-pipe: pipe scan records, rings, centroids, pose estimate, transforms, ovality and
//! the chapter-3 error models of the dissertation.
//!
//! # Conventions
//! - **Units**: lengths in one unit throughout a computation (the dissertation's inches by default;
//!   nothing here assumes a unit except where a function says so); angles in radians in code.
//! - **Frames** (dissertation 4.2.1; see [`frames`]): x along the robot (or pipe) axis, y up, z to
//!   the robot's right. The *robot* frame has its origin at the rear point of measurement P, the
//!   *centroid* frame at the rear ring's centroid C1 with the robot's axes, the *pipe* frame has
//!   x'' along the pipe axis and z'' horizontal, the *gravity* frame has y''' up.
//! - **Attitude** ([`Attitude`]): pitch nose up, roll counter-clockwise seen from behind, in
//!   this crate's robot frame; [`accel`] converts laserprof-accel's tilt (x forward, y left,
//!   z up; pitch nose down, roll left side up) to it.
//! - **Rings**: a head's sample is an angle counter-clockwise from the robot's right (+z')
//!   toward its top (+y') as seen from behind, and a radius from the head's point of measurement
//!   (P at the rear, Q at the front, `|PQ|` apart). A radius of zero or NaN is "no measurement".
//!
//! ```
//! use laserprof_pipe::{CentroidMethod, PoseEstimate, RadialSample};
//! // A 12 in pipe seen by two heads: the rear one 2 in above the axis, the front one 3.5 in.
//! let ring = |dz: f64, dy: f64| -> Vec<RadialSample> {
//!     (0..60).map(|i| {
//!         let t = std::f64::consts::TAU * i as f64 / 60.0;
//!         // Distance from the head at (dz, dy) off the axis to a circle of radius 6.
//!         let b = -(t.cos() * dz + t.sin() * dy);
//!         RadialSample { angle_rad: t, radius: b + (b * b - (dz * dz + dy * dy - 36.0)).sqrt() }
//!     }).collect()
//! };
//! let pose = PoseEstimate::from_rings(&ring(0.0, 2.0), &ring(0.0, 3.5), 32.358,
//!                                     CentroidMethod::Polar).unwrap();
//! assert!((pose.theta_v.to_degrees() - (1.5f64 / 32.358).atan().to_degrees()).abs() < 1e-9);
//! assert!(pose.theta_h.abs() < 1e-12);
//! ```

pub mod accel;
pub mod centroid;
pub mod correct;
pub mod encoder;
mod error;
pub mod fit;
pub mod frames;
pub mod image_name;
pub mod liner;
pub mod misalignment;
pub mod output;
pub mod ovality;
pub mod pose;
pub mod raw_file;
pub mod readings;
pub mod repair;
pub mod ring;
pub mod scan;
pub mod scan_layout;
pub mod scan_points;
pub mod stepper;
#[cfg(test)]
mod test_support;

pub use centroid::{Centroid, CentroidMethod, polygon_centroid, ring_centroid};
pub use correct::{
    CorrectedRing, CorrectedStop, CorrectionOptions, StopRings, correct_stop, correct_stops,
    correct_stops_par,
};
pub use error::Error;
pub use frames::{ChainKind, FrameChain};
pub use ovality::{Diameters, Ovality, SectionGeometry};
pub use pose::{Attitude, CentroidOffset, PoseEstimate};
pub use ring::{
    Head, RING_HEADER, RadialSample, SectionPoint, Source, ValidRing, parse_ring_csv,
    read_ring_csv, ring_csv,
};
