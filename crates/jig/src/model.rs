//! Head models (pixel -> distance with a standard uncertainty), their fitting, and the model
//! file.

use std::fmt;
use std::path::Path;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::JigError;
use crate::pinhole1d::Pinhole1d;

/// The `"format"` field of a model file.
pub const MODEL_FORMAT: &str = "laserprof/jig-model";
/// The `"version"` field of a model file this crate writes and reads.
pub const MODEL_VERSION: u32 = 1;

/// The length unit of a model's distances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Unit {
    /// Inches (the default, as in the dissertation).
    #[default]
    #[serde(rename = "in")]
    In,
    /// Millimetres.
    #[serde(rename = "mm")]
    Mm,
}

impl Unit {
    /// The unit as written in files (`in`, `mm`).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::In => "in",
            Self::Mm => "mm",
        }
    }

    /// How many of this unit make one inch.
    pub fn per_inch(self) -> f64 {
        match self {
            Self::In => 1.0,
            Self::Mm => 25.4,
        }
    }
}

impl fmt::Display for Unit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Which model to fit, as given on a command line: `poly:N`, `pinhole1d`, `pinhole1d:N`, `auto`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelSpec {
    /// Polynomial of this degree in the pixel (1..=9); the seed used 3.
    Poly(usize),
    /// The 1-D pinhole model with this many distortion terms (0..=3).
    Pinhole1d(usize),
    /// Choose among `poly:1..=5` and `pinhole1d:0..=2` by leave-one-out RMSE and BIC.
    Auto,
}

impl ModelSpec {
    /// The candidates [`ModelSpec::Auto`] chooses among.
    pub fn auto_candidates() -> Vec<ModelSpec> {
        let mut v: Vec<ModelSpec> = (1..=5).map(ModelSpec::Poly).collect();
        v.extend((0..=2).map(ModelSpec::Pinhole1d));
        v
    }
}

impl fmt::Display for ModelSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Poly(n) => write!(f, "poly:{n}"),
            Self::Pinhole1d(0) => write!(f, "pinhole1d"),
            Self::Pinhole1d(n) => write!(f, "pinhole1d:{n}"),
            Self::Auto => write!(f, "auto"),
        }
    }
}

impl FromStr for ModelSpec {
    type Err = JigError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim().to_ascii_lowercase();
        let bad = || JigError::ModelSpec(s.to_string());
        match t.as_str() {
            "auto" => Ok(Self::Auto),
            "pinhole1d" => Ok(Self::Pinhole1d(0)),
            "poly" | "cubic" => Ok(Self::Poly(3)),
            _ => {
                let (kind, n) = t.split_once(':').ok_or_else(bad)?;
                let n: usize = n.parse().map_err(|_| bad())?;
                match kind {
                    "poly" if (1..=9).contains(&n) => Ok(Self::Poly(n)),
                    "pinhole1d" if n <= 3 => Ok(Self::Pinhole1d(n)),
                    _ => Err(bad()),
                }
            }
        }
    }
}

/// A polynomial in the scaled pixel `t = (pixel - pixel_offset) / pixel_scale`:
/// `distance = sum_k coefficients[k] t^k`. Scaling keeps the covariance well conditioned at
/// degree 5 and beyond; `raw_coefficients` are the same polynomial in the pixel itself (the
/// seed's form, `a0 + a1 x + ...`), for display.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Polynomial {
    /// Degree.
    pub degree: usize,
    /// Centre of the scaled variable (pixels).
    pub pixel_offset: f64,
    /// Scale of the scaled variable (pixels).
    pub pixel_scale: f64,
    /// Coefficients of `t^0 .. t^degree`.
    pub coefficients: Vec<f64>,
    /// Coefficients of `pixel^0 .. pixel^degree`.
    pub raw_coefficients: Vec<f64>,
}

impl Polynomial {
    fn distance_and_gradient(&self, pixel: f64) -> (f64, Vec<f64>) {
        let t = (pixel - self.pixel_offset) / self.pixel_scale;
        let mut grad = Vec::with_capacity(self.coefficients.len());
        let mut power = 1.0;
        for _ in 0..self.coefficients.len() {
            grad.push(power);
            power *= t;
        }
        let d = grad
            .iter()
            .zip(&self.coefficients)
            .map(|(g, c)| g * c)
            .sum();
        (d, grad)
    }
}

/// The kind and parameters of a head model, written to the model file as
/// `{"kind": "...", "parameters": {...}}`.
///
/// Every kind maps a pixel on the calibrated raster to a distance and gives the gradient of that
/// distance with respect to its parameter vector (the order of [`ModelParams::parameter_names`]),
/// which with the covariance gives the uncertainty. See the crate doc for how to add a kind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", content = "parameters", rename_all = "snake_case")]
pub enum ModelParams {
    /// `poly:N`.
    Poly(Polynomial),
    /// `pinhole1d` / `pinhole1d:N`.
    Pinhole1d(Pinhole1d),
    /// `pinhole`: a full pinhole camera + laser plane + head frame, read on one row
    /// ([`crate::camera::head::PinholeRaster`]).
    Pinhole(Box<crate::camera::head::PinholeRaster>),
}

impl ModelParams {
    /// The model's label (`poly:3`, `pinhole1d`, `pinhole1d:2`).
    pub fn label(&self) -> String {
        match self {
            Self::Poly(p) => ModelSpec::Poly(p.degree).to_string(),
            Self::Pinhole1d(p) => ModelSpec::Pinhole1d(p.distortion.len()).to_string(),
            Self::Pinhole(_) => "pinhole".to_string(),
        }
    }

    /// Names of the parameters, in vector order.
    pub fn parameter_names(&self) -> Vec<String> {
        match self {
            Self::Poly(p) => (0..=p.degree).map(|k| format!("t^{k}")).collect(),
            Self::Pinhole1d(p) => p.parameter_names(),
            Self::Pinhole(p) => p.parameter_names(),
        }
    }

    /// Number of fitted parameters.
    pub fn n_params(&self) -> usize {
        match self {
            Self::Poly(p) => p.degree + 1,
            Self::Pinhole1d(p) => p.n_params(),
            Self::Pinhole(p) => p.n_params(),
        }
    }

    /// The distance at `pixel` and its gradient with respect to the parameters.
    ///
    /// # Errors
    /// [`JigError::Pixel`] for a pixel that is not finite or where the model has no inverse.
    pub fn distance_and_gradient(&self, pixel: f64) -> Result<(f64, Vec<f64>), JigError> {
        if !pixel.is_finite() {
            return Err(JigError::Pixel {
                pixel,
                message: "not a finite pixel".into(),
            });
        }
        match self {
            Self::Poly(p) => Ok(p.distance_and_gradient(pixel)),
            Self::Pinhole1d(p) => p.distance_and_gradient(pixel),
            Self::Pinhole(p) => p.distance_and_gradient(pixel),
        }
    }
}

/// A distance read through a model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DistanceEstimate {
    /// The pixel given.
    pub pixel: f64,
    /// The distance, in the model's unit.
    pub distance: f64,
    /// Its standard uncertainty as one new measurement: `sqrt(s^2 + g^T C g)` with `s` the
    /// standard error of regression, `C` the parameter covariance and `g` the gradient — so
    /// `t * u` is the prediction-interval half-width.
    pub u: f64,
    /// True when the pixel lies outside the calibrated pixel range.
    pub extrapolated: bool,
}

/// The calibrated range of a model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ValidRange {
    /// Smallest calibration pixel.
    pub pixel_min: f64,
    /// Largest calibration pixel.
    pub pixel_max: f64,
    /// Smallest calibration distance.
    pub distance_min: f64,
    /// Largest calibration distance.
    pub distance_max: f64,
}

impl ValidRange {
    /// Whether `pixel` lies in the calibrated pixel range.
    pub fn contains_pixel(&self, pixel: f64) -> bool {
        pixel >= self.pixel_min && pixel <= self.pixel_max
    }
}

/// One calibration point as stored in the model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationPoint {
    /// The image it came from, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image: Option<String>,
    /// The peak pixel.
    pub pixel: f64,
    /// The jig's distance.
    pub distance: f64,
    /// `distance - model(pixel)`.
    pub residual: f64,
    /// Leave-one-out prediction error: `distance` minus the prediction of the model fitted
    /// without this point.
    pub loo_error: f64,
}

/// Residual statistics of a fit, in the model's unit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ResidualStats {
    /// Number of points.
    pub n: usize,
    /// Number of parameters.
    pub n_params: usize,
    /// Residual degrees of freedom, `n - n_params`.
    pub dof: usize,
    /// Residual sum of squares.
    pub ss_residual: f64,
    /// Standard error of regression `sqrt(SS_res / dof)`.
    pub residual_sd: f64,
    /// The seed's "average error" `sqrt(SS_res) / n` (Eq. 7.4).
    pub seed_average_error: f64,
    /// Root-mean-square residual `sqrt(SS_res / n)`.
    pub rms: f64,
    /// Largest absolute residual.
    pub max_abs_residual: f64,
    /// Coefficient of determination.
    pub r_squared: f64,
    /// Akaike information criterion (Gaussian likelihood at `SS_res / n`, as statsmodels).
    pub aic: f64,
    /// Bayesian information criterion (same likelihood).
    pub bic: f64,
    /// Leave-one-out root-mean-square prediction error.
    pub loo_rmse: f64,
    /// Largest absolute leave-one-out error.
    pub max_abs_loo: f64,
}

/// One row of a regression table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoefficientRow {
    /// Parameter name.
    pub name: String,
    /// Estimate.
    pub estimate: f64,
    /// Standard error.
    pub std_error: f64,
    /// `estimate / std_error`.
    pub t_value: f64,
    /// Two-sided p-value on `dof` degrees of freedom.
    pub p_value: f64,
}

/// Why `auto` chose the model it chose, and the figures of every candidate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelSelection {
    /// The chosen model's label.
    pub chosen: String,
    /// The rule applied and its outcome, in words.
    pub reason: String,
    /// All candidates that could be fitted.
    pub candidates: Vec<CandidateSummary>,
}

/// A candidate model's figures in a comparison.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CandidateSummary {
    /// Label.
    pub model: String,
    /// Parameters.
    pub n_params: usize,
    /// Standard error of regression.
    pub residual_sd: f64,
    /// Leave-one-out RMSE.
    pub loo_rmse: f64,
    /// Largest absolute leave-one-out error.
    pub max_abs_loo: f64,
    /// BIC.
    pub bic: f64,
    /// AIC.
    pub aic: f64,
    /// Why it could not be fitted, if it could not (then the figures are NaN).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// A head model and everything the model file holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JigModel {
    /// Always [`MODEL_FORMAT`].
    pub format: String,
    /// Always [`MODEL_VERSION`].
    pub version: u32,
    /// The head's name (`front`, `rear`, ...).
    pub head: String,
    /// Unit of every distance in the file.
    pub unit: Unit,
    /// Kind and parameters.
    pub model: ModelParams,
    /// Parameter names, in the order of `covariance`.
    pub parameter_names: Vec<String>,
    /// Parameter covariance `s^2 (J^T J)^-1`, row-major nested.
    pub covariance: Vec<Vec<f64>>,
    /// The calibrated pixel and distance range.
    pub valid_range: ValidRange,
    /// The calibration data with residuals.
    pub calibration: Vec<CalibrationPoint>,
    /// Residual statistics.
    pub statistics: ResidualStats,
    /// Regression table of the parameters; for polynomials, in the pixel itself (seed form).
    pub regression_table: Vec<CoefficientRow>,
    /// Set when `auto` chose the model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub selection: Option<ModelSelection>,
    /// The image row the peaks were taken on, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub row: Option<f64>,
    /// The peak-detection settings used (as the tool recorded them).
    #[serde(default)]
    pub peak_settings: serde_json::Value,
    /// Creation time, RFC 3339 UTC.
    pub created: String,
    /// The version of the tool that wrote the file.
    pub tool_version: String,
}

impl JigModel {
    /// Reads and checks a model file.
    ///
    /// # Errors
    /// [`JigError::Io`] when the file cannot be read; [`JigError::ModelFile`] when it is not
    /// JSON, not a `laserprof/jig-model`, of another version, or inconsistent.
    pub fn from_json_file(path: &Path) -> Result<Self, JigError> {
        let text = std::fs::read_to_string(path).map_err(|source| JigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json_str(&text, path)
    }

    /// Parses and checks a model from JSON text; `path` names it in errors.
    ///
    /// # Errors
    /// As [`JigModel::from_json_file`].
    pub fn from_json_str(text: &str, path: &Path) -> Result<Self, JigError> {
        let bad = |message: String| JigError::ModelFile {
            path: path.to_path_buf(),
            message,
        };
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| bad(format!("invalid JSON: {e}")))?;
        let format = value.get("format").and_then(|f| f.as_str());
        if format != Some(MODEL_FORMAT) {
            return Err(bad(format!(
                "\"format\" is {}, expected \"{MODEL_FORMAT}\"",
                format.map_or("missing".to_string(), |f| format!("\"{f}\""))
            )));
        }
        let version = value.get("version").and_then(serde_json::Value::as_u64);
        if version != Some(u64::from(MODEL_VERSION)) {
            return Err(bad(format!(
                "\"version\" is {version:?}, this build reads version {MODEL_VERSION}"
            )));
        }
        let model: Self = serde_json::from_value(value).map_err(|e| bad(e.to_string()))?;
        let k = model.model.n_params();
        if model.covariance.len() != k || model.covariance.iter().any(|r| r.len() != k) {
            return Err(bad(format!(
                "the covariance must be {k}x{k} for {}",
                model.model.label()
            )));
        }
        Ok(model)
    }

    /// The model as pretty JSON.
    ///
    /// # Errors
    /// [`JigError::ModelFile`] when a value cannot be serialised (never for a fitted model).
    pub fn to_json_string(&self) -> Result<String, JigError> {
        serde_json::to_string_pretty(self).map_err(|e| JigError::ModelFile {
            path: Default::default(),
            message: e.to_string(),
        })
    }

    /// The distance at `pixel`, its standard uncertainty, and whether it is extrapolated.
    ///
    /// # Errors
    /// [`JigError::Pixel`] for a non-finite pixel or one where the model has no inverse.
    pub fn distance_at(&self, pixel: f64) -> Result<DistanceEstimate, JigError> {
        let (distance, grad) = self.model.distance_and_gradient(pixel)?;
        let var_param = quadratic_form(&self.covariance, &grad);
        let s = self.statistics.residual_sd;
        Ok(DistanceEstimate {
            pixel,
            distance,
            u: (s * s + var_param.max(0.0)).sqrt(),
            extrapolated: !self.valid_range.contains_pixel(pixel),
        })
    }

    /// [`JigModel::distance_at`] over many pixels on rayon's pool: one result per pixel, in
    /// input order, identical to the sequential calls for any thread count.
    pub fn distances_at(&self, pixels: &[f64]) -> Vec<Result<DistanceEstimate, JigError>> {
        use rayon::prelude::*;
        pixels.par_iter().map(|&p| self.distance_at(p)).collect()
    }

    /// Standard uncertainty of the fitted mean at `pixel` (parameter uncertainty only).
    ///
    /// # Errors
    /// As [`JigModel::distance_at`].
    pub fn mean_uncertainty_at(&self, pixel: f64) -> Result<f64, JigError> {
        let (_, grad) = self.model.distance_and_gradient(pixel)?;
        Ok(quadratic_form(&self.covariance, &grad).max(0.0).sqrt())
    }
}

fn quadratic_form(c: &[Vec<f64>], g: &[f64]) -> f64 {
    c.iter()
        .zip(g)
        .map(|(row, gi)| gi * row.iter().zip(g).map(|(cij, gj)| cij * gj).sum::<f64>())
        .sum()
}

/// A model fitted to calibration data, before it is dressed as a [`JigModel`].
#[derive(Debug, Clone)]
pub struct FittedModel {
    /// Kind and parameters.
    pub params: ModelParams,
    /// Parameter covariance `s^2 (J^T J)^-1`.
    pub covariance: Vec<Vec<f64>>,
    /// Residuals `distance - model(pixel)`, in input order.
    pub residuals: Vec<f64>,
    /// Leave-one-out errors, in input order.
    pub loo_errors: Vec<f64>,
    /// Residual statistics.
    pub statistics: ResidualStats,
    /// Regression table.
    pub regression_table: Vec<CoefficientRow>,
}

/// Fits one model (not `auto`) to `(pixel, distance)` points. `image_width`, when known, fixes
/// the `pinhole1d` distortion centre at the image centre and its scale at the width.
///
/// # Errors
/// [`JigError::TooFewPoints`] when there are not more points than parameters;
/// [`JigError::Fit`] / [`JigError::Stats`] when the fit fails; [`JigError::InvalidArgument`] for
/// [`ModelSpec::Auto`] (use [`crate::calibrate`]).
pub fn fit_model(
    spec: ModelSpec,
    pixels: &[f64],
    distances: &[f64],
    image_width: Option<u32>,
) -> Result<FittedModel, JigError> {
    let centre_scale = image_width.map(|w| (0.5 * (f64::from(w) - 1.0), f64::from(w)));
    if pixels.len() != distances.len() {
        return Err(JigError::InvalidArgument(format!(
            "{} pixels but {} distances",
            pixels.len(),
            distances.len()
        )));
    }
    let (params, covariance_unscaled, residuals) =
        fit_params(spec, pixels, distances, centre_scale)?;
    let n = pixels.len();
    let k = params.n_params();
    // Leave-one-out by refitting without each point: exact for every kind (the polynomial's
    // PRESS identity gives the same numbers; one code path keeps the kinds comparable).
    let mut loo_errors = Vec::with_capacity(n);
    for i in 0..n {
        let px: Vec<f64> = pixels
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(_, v)| *v)
            .collect();
        let ds: Vec<f64> = distances
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(_, v)| *v)
            .collect();
        let err = match fit_params(spec, &px, &ds, centre_scale) {
            Ok((p, _, _)) => p
                .distance_and_gradient(pixels[i])
                .map(|(d, _)| distances[i] - d)
                .unwrap_or(f64::INFINITY),
            Err(_) => f64::INFINITY,
        };
        loo_errors.push(err);
    }
    let ss_residual: f64 = residuals.iter().map(|r| r * r).sum();
    let dof = n - k;
    let residual_var = ss_residual / dof as f64;
    let mean = distances.iter().sum::<f64>() / n as f64;
    let ss_total: f64 = distances.iter().map(|d| (d - mean).powi(2)).sum();
    let nf = n as f64;
    // Gaussian log-likelihood at the ML variance, as laserprof-stats' LinearFit::aic/bic.
    let log_lik = -0.5 * nf * ((2.0 * std::f64::consts::PI).ln() + (ss_residual / nf).ln() + 1.0);
    let statistics = ResidualStats {
        n,
        n_params: k,
        dof,
        ss_residual,
        residual_sd: residual_var.sqrt(),
        seed_average_error: ss_residual.sqrt() / nf,
        rms: (ss_residual / nf).sqrt(),
        max_abs_residual: residuals.iter().fold(0.0, |m, r| m.max(r.abs())),
        r_squared: if ss_total > 0.0 {
            1.0 - ss_residual / ss_total
        } else {
            f64::NAN
        },
        aic: -2.0 * log_lik + 2.0 * k as f64,
        bic: -2.0 * log_lik + k as f64 * nf.ln(),
        loo_rmse: (loo_errors.iter().map(|e| e * e).sum::<f64>() / nf).sqrt(),
        max_abs_loo: loo_errors.iter().fold(0.0, |m, e| m.max(e.abs())),
    };
    let covariance: Vec<Vec<f64>> = covariance_unscaled
        .iter()
        .map(|row| row.iter().map(|c| c * residual_var).collect())
        .collect();
    let regression_table = regression_table(&params, &covariance, pixels, distances, dof)?;
    Ok(FittedModel {
        params,
        covariance,
        residuals,
        loo_errors,
        statistics,
        regression_table,
    })
}

/// Parameters, unscaled covariance `(J^T J)^-1` and residuals of one fit.
type ParamsFit = (ModelParams, Vec<Vec<f64>>, Vec<f64>);

fn fit_params(
    spec: ModelSpec,
    pixels: &[f64],
    distances: &[f64],
    centre_scale: Option<(f64, f64)>,
) -> Result<ParamsFit, JigError> {
    match spec {
        ModelSpec::Auto => Err(JigError::InvalidArgument(
            "auto is a choice among models, not a model to fit".into(),
        )),
        ModelSpec::Pinhole1d(terms) => {
            let (model, sol) = Pinhole1d::fit(pixels, distances, terms, centre_scale)?;
            if pixels.len() <= model.n_params() {
                return Err(JigError::TooFewPoints {
                    model: spec.to_string(),
                    needed: model.n_params() + 1,
                    got: pixels.len(),
                });
            }
            let unscaled = sol.unscaled_covariance();
            let k = sol.params.len();
            let cov = (0..k)
                .map(|a| (0..k).map(|b| unscaled[a * k + b]).collect())
                .collect();
            Ok((ModelParams::Pinhole1d(model), cov, sol.residuals))
        }
        ModelSpec::Poly(degree) => {
            if pixels.len() <= degree + 1 {
                return Err(JigError::TooFewPoints {
                    model: spec.to_string(),
                    needed: degree + 2,
                    got: pixels.len(),
                });
            }
            let (lo, hi) = pixels
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &u| {
                    (l.min(u), h.max(u))
                });
            let offset = 0.5 * (lo + hi);
            let scale = (0.5 * (hi - lo)).max(1.0);
            let t: Vec<f64> = pixels.iter().map(|u| (u - offset) / scale).collect();
            let fit = laserprof_stats::fit_polynomial(&t, distances, degree, true)?;
            let raw = laserprof_stats::fit_polynomial(pixels, distances, degree, true)?;
            let k = degree + 1;
            let unscaled = fit.unscaled_covariance();
            let cov = (0..k)
                .map(|a| (0..k).map(|b| unscaled[a * k + b]).collect())
                .collect();
            Ok((
                ModelParams::Poly(Polynomial {
                    degree,
                    pixel_offset: offset,
                    pixel_scale: scale,
                    coefficients: fit.coefficients().to_vec(),
                    raw_coefficients: raw.coefficients().to_vec(),
                }),
                cov,
                fit.residuals().to_vec(),
            ))
        }
    }
}

fn regression_table(
    params: &ModelParams,
    covariance: &[Vec<f64>],
    pixels: &[f64],
    distances: &[f64],
    dof: usize,
) -> Result<Vec<CoefficientRow>, JigError> {
    let row = |name: String, estimate: f64, se: f64| -> Result<CoefficientRow, JigError> {
        let t_value = estimate / se;
        Ok(CoefficientRow {
            name,
            estimate,
            std_error: se,
            t_value,
            p_value: laserprof_stats::dist::t_two_sided_p(t_value, dof as f64)?,
        })
    };
    match params {
        // The seed's table (Table 7.2) is in the raw pixel: a0 + a1 x + a2 x^2 + a3 x^3.
        ModelParams::Poly(p) => {
            let raw = laserprof_stats::fit_polynomial(pixels, distances, p.degree, true)?;
            raw.coefficients()
                .iter()
                .zip(raw.std_errors())
                .enumerate()
                .map(|(k, (c, se))| row(format!("a{k}"), *c, se))
                .collect()
        }
        _ => params
            .parameter_names()
            .into_iter()
            .zip(params_vector(params))
            .enumerate()
            .map(|(i, (name, v))| row(name, v, covariance[i][i].max(0.0).sqrt()))
            .collect(),
    }
}

fn params_vector(params: &ModelParams) -> Vec<f64> {
    match params {
        ModelParams::Poly(p) => p.coefficients.clone(),
        ModelParams::Pinhole1d(p) => p.parameters(),
        ModelParams::Pinhole(p) => p.parameters(),
    }
}
