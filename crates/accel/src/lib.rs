//! laserprof-accel: tri-axis accelerometer normalisation, mounting alignment, multi-position
//! calibration and tilt (the dissertation's sections 5.3.1, 6.1.5 and the "Pitch and Roll" VI).
//!
//! Conventions:
//! - **Readings** are three channels `vx, vy, vz` in volts or whole ADC counts
//!   ([`ReadingUnit`]); the dissertation's normalisation (Eq. 6.3) maps them to roughly -1..1 with
//!   per-axis Vmin/Vmax ([`Normalisation`], default -1/1 as in the seed).
//! - **Calibration** maps a normalised reading `v` to the specific force `a = M (v - b)` in g
//!   in the sensor's orthogonalised frame ([`Calibration`]); the 9-parameter imu_tk model
//!   `M = T K` is the default, the 12-parameter affine model is fitted for comparison (only 9
//!   of its parameters are identifiable from `|a|`), the six-position closed form needs known
//!   orientations.
//! - **Robot frame** for tilt: x forward, y left, z up; the specific force `G` is `(0, 0, 1)`
//!   g when level and upright; `G_robot = R s` ([`Alignment`]). The dissertation writes the level
//!   reading as `(0, 0, -1)` (the direction of gravity): its `V'` is `-G`.
//! - **Angles** are radians in code, degrees in files and on the command line: pitch
//!   `atan2(-Gx, sqrt(Gy^2 + Gz^2))` (positive nose down), roll `atan2(Gy, Gz)` (positive
//!   left side up), or the dissertation's Eq. 6.9/6.10 ([`TiltForm`]).
//!
//! ```
//! use laserprof_accel::{SeedMatrix, TiltForm, TiltPipeline, Normalisation};
//! use nalgebra::Vector3;
//!
//! // The dissertation's direction-cosine matrix (Eq. 6.7) is not orthonormal.
//! let seed = SeedMatrix::seed_eq_6_7();
//! assert!((seed.defect().column_norms[2] - 1.0227).abs() < 1e-4);
//!
//! // A level, upright reading gives zero pitch and roll by the atan2 forms, 90 deg by the
//! // dissertation's.
//! let pipeline = TiltPipeline {
//!     normalisation: Normalisation::default(),
//!     calibration: None,
//!     alignment: None,
//!     noise_sd: Vector3::repeat(1e-3),
//! };
//! let t = pipeline.tilt(&Vector3::new(0.0, 0.0, 1.0), TiltForm::Atan2);
//! assert_eq!(t.pitch.unwrap().value_rad, 0.0);
//! assert!((t.pitch.unwrap().u_rad - 1e-3).abs() < 1e-12); // 1 mg noise -> 1 mrad
//! let s = pipeline.tilt(&Vector3::new(0.0, 0.0, 1.0), TiltForm::Seed);
//! assert!((s.roll.unwrap().value_rad.to_degrees() - 90.0).abs() < 1e-12);
//! ```

mod align;
mod calibrate;
mod detect;
mod error;
mod file;
mod readings;
pub mod tilt;

pub use align::{
    Alignment, AlignmentMethod, OrthonormalityDefect, Reference, SeedMatrix, TiltAxis, align_level,
    align_references, nearest_rotation, reference_direction,
};
pub use calibrate::{
    Calibration, CalibrationModel, MIN_DIRECTION_SPREAD, Parameter, calibrate_multi_position,
    calibrate_six_position, direction_spread,
};
pub use detect::{DetectionParams, StaticDetection, ThresholdTrial, detect_static_intervals};
pub use error::{AccelError, Result};
pub use file::{
    ALIGNMENT_FORMAT, AlignmentFile, CALIBRATION_FORMAT, CalibrationFile, FILE_VERSION,
    ModelSummary, ReadingSetup,
};
pub use readings::{
    AXIS_NAMES, MAX_PLAUSIBLE_VOLTS, Normalisation, Ratiometric, ReadingUnit, Sample, StaticPose,
    average_labelled_poses, average_window, parse_readings_csv, read_readings_csv,
    samples_from_table,
};
pub use tilt::{Angle, ROLL_GUARD_DEG, Tilt, TiltForm, TiltPipeline, tilt_atan2, tilt_seed};
