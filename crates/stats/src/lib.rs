//! laserprof-stats: least squares by QR, regression tables, distributions, intervals and
//! uncertainty propagation, to certify a camera-laser head on evidence.
//!
//! # Conventions
//! - Plain `f64` slices in, plain structs out; units are whatever the caller's data carry
//!   (the dissertation's are inches). The one input format is a CSV file with a header row,
//!   read by [`CsvTable`] into numeric columns.
//! - Coefficients are ordered intercept first, then `x, x^2, ...` (polynomials) or the
//!   columns in the order given. Matrices are row-major `Vec<f64>` (`p x p`) or `Vec<Vec<f64>>`.
//! - `R^2` is centred with an intercept and uncentred without, as NIST and statsmodels.
//! - Non-finite results are real answers, not errors: an exact fit has residual SD 0 and
//!   `F = inf`; serde output writes them as the strings `"inf"`, `"-inf"`, `"nan"`.
//! - Bad input (NaN, too few points, a singular design, an unknown name in an expression) is a
//!   [`StatsError`] saying what was expected; nothing here panics on input.
//!
//! # API overview
//! - Least squares ([`lsq`]): [`fit_polynomial`]`(x, y, degree, intercept)` and
//!   [`fit_linear`]`(&[(name, column)], y, intercept)` give a [`LinearFit`]:
//!   [`coefficients`](LinearFit::coefficients), [`std_errors`](LinearFit::std_errors),
//!   [`covariance`](LinearFit::covariance), [`residual_sd`](LinearFit::residual_sd),
//!   [`residuals`](LinearFit::residuals), [`leverage`](LinearFit::leverage),
//!   [`loo_rmse`](LinearFit::loo_rmse) / [`press`](LinearFit::press), AIC/BIC,
//!   [`predict`](LinearFit::predict)`(&[x0], confidence)` -> [`Prediction`] (mean, its SE,
//!   confidence and prediction intervals) and [`table`](LinearFit::table)`(confidence,
//!   predict_at)` -> [`RegressionTable`] (serde), the full LINEST / statsmodels table.
//! - Data ([`csv_table`]): [`CsvTable::read`]`(path)` and [`CsvTable::column`]`(name)`, with
//!   errors that name the file, line and column of a bad cell.
//! - Text input ([`text_table`]): the bounded, strict reader every laserprof text table goes
//!   through ([`TextTable`], [`InputLimits`], [`InputError`]).
//! - Model selection ([`select`]): [`select_degree`] -> [`DegreeSelection`].
//! - Distributions ([`dist`]): t, F, chi-square and normal CDFs and accurate quantiles.
//! - Summaries ([`summary`]): [`Summary::of`] with [`Summary::mean_ci_z`] and
//!   [`Summary::mean_ci_t`].
//! - Uncertainty propagation ([`propagate`](mod@propagate), GUM): [`Model::parse`]`(&["q =
//!   100*(dmax - dmean)/dmean"])`, inputs [`InputSet::new`]`(vec![`[`Input::new`]`(name, value,
//!   u)])` with [`InputSet::correlate`], or [`InputSet::from_samples`]; then
//!   [`propagate()`]`(&model, &inputs, &`[`PropagationOptions`]`)` -> [`Propagation`]
//!   (values, `u`, second order, `k`, expanded `U`, `nu_eff`, contributions, Monte Carlo,
//!   output covariance / correlation). [`kline_mcclintock`] is the dissertation's
//!   uncorrelated case.
//!
//! # Example
//! ```
//! use laserprof_stats::{fit_polynomial, Summary};
//! // A cubic calibration, noise-free apart from one bump.
//! let x: Vec<f64> = (0..12).map(|i| 100.0 + 25.0 * i as f64).collect();
//! let mut y: Vec<f64> = x.iter().map(|v| 3.1 + 6e-3 * v - 7e-6 * v * v + 1.7e-8 * v * v * v).collect();
//! y[5] += 1e-3;
//! let fit = fit_polynomial(&x, &y, 3, true).unwrap();
//! let table = fit.table(0.99, &[vec![150.0]]).unwrap();
//! assert_eq!(table.coefficients.len(), 4);
//! assert_eq!(table.df_residual, 8);
//! assert!(table.r_squared > 0.999);
//! let at150 = &table.predictions[0];
//! assert!(at150.pi_low < at150.ci_low && at150.ci_high < at150.pi_high);
//! // The dissertation's figure of merit sits beside the standard error of regression.
//! assert_eq!(table.seed_average_error, fit.ss_residual().sqrt() / 12.0);
//!
//! let s = Summary::of(&[1.0, 1.2, 0.9, 1.1]).unwrap();
//! let ci = s.mean_ci_t(0.95).unwrap();
//! assert!(ci.low < 1.05 && 1.05 < ci.high);
//!
//! // Ovality and its uncertainty (dissertation Eq. 7.9-7.11).
//! use laserprof_stats::{Input, InputSet, Model, PropagationOptions, propagate};
//! let model = Model::parse(&["q = 100*(dmax - dmean)/dmean"]).unwrap();
//! let inputs = InputSet::new(vec![
//!     Input::new("dmax", 12.040, 0.001446),
//!     Input::new("dmean", 12.000, 0.001446),
//! ]).unwrap();
//! let result = propagate(&model, &inputs, &PropagationOptions::default()).unwrap();
//! assert!((result.outputs[0].u - 0.017070).abs() < 1e-6);
//! ```

pub mod csv_table;
mod dd;
pub mod dist;
mod error;
pub mod expr;
pub mod json;
pub mod lsq;
pub mod nls;
pub mod propagate;
pub mod select;
pub mod summary;
pub mod table;
pub mod text_table;

pub use csv_table::CsvTable;
pub use error::StatsError;
pub use expr::{Expression, parse_equation};
pub use lsq::{Basis, LinearFit, fit_linear, fit_polynomial};
pub use nls::{
    Evaluation, JacobianSvd, NlsOptions, NlsSolution, Stop, levenberg_marquardt,
    levenberg_marquardt_on,
};
pub use propagate::{
    Contribution, Input, InputSet, Model, MonteCarlo, OutputEstimate, Propagation,
    PropagationOptions, kline_mcclintock, propagate, propagate_sequential,
};
pub use select::{DegreeRow, DegreeSelection, select_degree, select_degree_par};
pub use summary::{Interval, Summary};
pub use table::{CoefficientRow, Observation, Prediction, RegressionTable};
pub use text_table::{InputError, InputLimits, TextTable};
