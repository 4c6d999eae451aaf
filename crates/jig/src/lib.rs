//! laserprof-jig: camera–laser head models — polynomial, 1-D pinhole, and the full pinhole head
//! of laserprof-camera read on one row — calibrated on a one-axis jig; their model files,
//! certification and reports.
//!
//! # Conventions
//! - A *pixel* is the sub-pixel column of the laser peak on the calibrated image row (pixel
//!   (0, 0) is the centre of the top-left pixel, u right, v down).
//! - A *distance* is the jig's block position, the radius from the head's point of measurement,
//!   in the model's [`Unit`] (inches by default). Every model maps pixel -> distance and gives a
//!   standard uncertainty for it ([`JigModel::distance_at`]).
//! - Residuals are `distance - model(pixel)`; the standard error of regression is
//!   `sqrt(SS_res / dof)`; the dissertation's "average error" `sqrt(SS_res) / n` is reported
//!   beside it.
//!
//! # Models
//! - `poly:N` — `distance = sum a_k pixel^k`, fitted by laserprof-stats (QR), stored in a
//!   scaled pixel so its covariance stays well conditioned.
//! - `pinhole1d[:N]` — the 1-D projective map `u = (a d + b)/(c d + 1)` plus `N` distortion
//!   terms, fitted by Levenberg–Marquardt with an analytic Jacobian ([`pinhole1d`]).
//! - `auto` — the lowest BIC among the models whose leave-one-out RMSE is within 10 % of the
//!   best ([`calibrate`]).
//! - `pinhole` — a full pinhole camera + laser plane + head frame (laserprof-camera's
//!   [`laserprof_camera::PinholeRaster`]) read on one image row, built by
//!   [`pinhole_model::pinhole_jig_model`] from the head and its jig images.
//!
//! # Pipeline
//! [`jigset`] (images + distances table, matched by name) -> [`detect_jig_peaks`] (one
//! [`JigPoint`] per image) -> [`calibrate`] ([`JigCalibration`]: the [`JigModel`] file and the
//! model comparison) -> [`certify`] -> [`certification_report::html_report`].
//!
//! # Adding a model kind
//! Add a variant to [`ModelParams`] (serialised as `{"kind": "<snake_case>", "parameters":
//! {...}}`) and fill in its arms of `label`, `parameter_names`, `n_params` and
//! `distance_and_gradient` (the distance at a pixel and its gradient in the order of the
//! parameter names). Store its covariance in [`JigModel::covariance`] in that order. Then
//! [`JigModel::distance_at`] (apply), [`certify`], [`compare`] and the report work unchanged.
//!
//! # Example
//! ```
//! use laserprof_jig::{CalibrationInput, JigPoint, ModelSpec, Unit, calibrate, certify};
//! // An ideal head: pixel = (120 d - 200) / (-0.02 d + 1), 12 positions 4.50..7.25 in.
//! let points: Vec<JigPoint> = (0..12)
//!     .map(|i| {
//!         let d = 4.5 + 0.25 * i as f64;
//!         let wobble = 1e-4 * if i % 2 == 0 { 1.0 } else { -1.0 };
//!         JigPoint { image: None, pixel: (120.0 * d - 200.0) / (1.0 - 0.02 * d), distance: d + wobble }
//!     })
//!     .collect();
//! let input = CalibrationInput {
//!     head: "front".into(), unit: Unit::In, points, row: Some(384.0), image_width: Some(1024),
//!     peak_settings: serde_json::Value::Null, created: "2026-01-01T00:00:00Z".into(),
//!     tool_version: "doc".into(),
//! };
//! let cal = calibrate(&input, ModelSpec::Pinhole1d(0)).unwrap();
//! let at = cal.model.distance_at(500.0).unwrap();
//! assert!(!at.extrapolated && at.u > 0.0);
//! let verdict = certify(&cal.model, 0.002, 0.95).unwrap();
//! assert!(verdict.pass, "{}", verdict.summary());
//! ```

mod calibration;
pub mod certification_report;
mod certify;
mod error;
mod fit;
mod jig_peaks;
pub mod jigset;
mod model;
mod model_check;
mod model_spec;
pub mod pinhole1d;
pub mod pinhole_model;
mod unit;

pub use calibration::{CalibrationInput, JigCalibration, JigPoint, calibrate, check_points};
pub use certify::{Certification, Comparison, Worst, certify, compare};
pub use error::JigError;
pub use fit::{FittedModel, fit_model};
pub use jig_peaks::{JigPeaks, detect_jig_peaks};
pub use model::{
    CalibrationPoint, CandidateSummary, DistanceEstimate, JigModel, MODEL_FORMAT, MODEL_VERSION,
    ModelParams, ModelSelection, ParameterEstimate, Polynomial, ResidualStats, ValidRange,
};
pub use model_spec::ModelSpec;
pub use unit::Unit;
