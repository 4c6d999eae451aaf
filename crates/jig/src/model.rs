//! Head models (pixel -> distance with a standard uncertainty) and the model file that holds
//! one with its calibration data, statistics and provenance.

use std::path::Path;

use laserprof_camera::PinholeRaster;
use serde::{Deserialize, Serialize};

use crate::JigError;
use crate::model_check::check_model;
use crate::model_spec::ModelSpec;
use crate::pinhole1d::Pinhole1d;
use crate::unit::Unit;

/// The `"format"` field of a model file.
pub const MODEL_FORMAT: &str = "laserprof/jig-model";
/// The `"version"` field of a model file this crate writes and reads.
pub const MODEL_VERSION: u32 = 1;

/// A polynomial in the scaled pixel `t = (pixel - pixel_offset) / pixel_scale`:
/// `distance = sum_k coefficients[k] t^k`. Scaling keeps the covariance well conditioned at
/// degree 5 and beyond; `raw_coefficients` are the same polynomial in the pixel itself (the
/// the dissertation's form, `a0 + a1 x + ...`), for display.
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
    /// ([`PinholeRaster`]).
    Pinhole(Box<PinholeRaster>),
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
            Self::Pinhole(p) => pinhole_distance_and_gradient(p, pixel),
        }
    }
}

/// [`PinholeRaster::distance_and_gradient`] with the camera's reason (no head frame, a ray that
/// misses the plane) as the [`JigError::Pixel`] every other kind gives.
pub(crate) fn pinhole_distance_and_gradient(
    raster: &PinholeRaster,
    pixel: f64,
) -> Result<(f64, Vec<f64>), JigError> {
    raster
        .distance_and_gradient(pixel)
        .map_err(|e| JigError::Pixel {
            pixel,
            message: e.to_string(),
        })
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
    /// The dissertation's "average error" `sqrt(SS_res) / n` (Eq. 7.4).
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

/// One parameter's row of a model file's regression table (`name`, `estimate`, `std_error`,
/// `t_value`, `p_value`). Not `laserprof_stats::CoefficientRow`: that one has confidence limits
/// and other JSON keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParameterEstimate {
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
    #[serde(deserialize_with = "nan_if_null")]
    pub residual_sd: f64,
    /// Leave-one-out RMSE.
    #[serde(deserialize_with = "nan_if_null")]
    pub loo_rmse: f64,
    /// Largest absolute leave-one-out error.
    #[serde(deserialize_with = "nan_if_null")]
    pub max_abs_loo: f64,
    /// BIC.
    #[serde(deserialize_with = "nan_if_null")]
    pub bic: f64,
    /// AIC.
    #[serde(deserialize_with = "nan_if_null")]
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
    /// Regression table of the parameters; for polynomials, in the pixel itself (the dissertation's
    /// form).
    pub regression_table: Vec<ParameterEstimate>,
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
    /// JSON, not a `laserprof/jig-model`, of another version, or inconsistent (the message
    /// names the field): a parameter count that does not match the kind and degree, a scale
    /// that is not finite and positive, a covariance of the wrong size or not symmetric
    /// positive semi-definite, an empty calibration list, a valid range out of order, or a
    /// number that is not finite.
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
        if let Some(field) = first_null_number(&value, "") {
            return Err(bad(format!(
                "{field} is null (NaN or infinity written as JSON), expected a finite number"
            )));
        }
        let model: Self = serde_json::from_value(value).map_err(|e| bad(e.to_string()))?;
        check_model(&model).map_err(bad)?;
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

/// A candidate that could not be fitted has NaN figures, which JSON writes as `null`: read them
/// back as NaN.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(deserializer: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(deserializer)?.unwrap_or(f64::NAN))
}

/// The JSON path of the first `null` where a model file needs a number, if any: serde_json
/// writes NaN and infinity as `null`, and its own error would not say which field it is.
/// Skipped: the optional fields (a point's or candidate's `image`, a head's `frame`, the file's
/// `row` and `selection`, whose failed candidates have null figures) and the free-form
/// `peak_settings`.
fn first_null_number(value: &serde_json::Value, path: &str) -> Option<String> {
    use serde_json::Value;
    match value {
        Value::Null => Some(path.to_string()),
        Value::Array(items) => items
            .iter()
            .enumerate()
            .find_map(|(i, v)| first_null_number(v, &format!("{path}[{i}]"))),
        Value::Object(fields) => fields
            .iter()
            .filter(|(key, _)| {
                let optional_anywhere = matches!(key.as_str(), "image" | "frame");
                let optional_at_top = matches!(key.as_str(), "row" | "selection" | "peak_settings");
                !(optional_anywhere || (path.is_empty() && optional_at_top))
            })
            .find_map(|(key, v)| {
                let field = if path.is_empty() {
                    key.clone()
                } else {
                    format!("{path}.{key}")
                };
                first_null_number(v, &field)
            }),
        _ => None,
    }
}

fn quadratic_form(c: &[Vec<f64>], g: &[f64]) -> f64 {
    c.iter()
        .zip(g)
        .map(|(row, gi)| gi * row.iter().zip(g).map(|(cij, gj)| cij * gj).sum::<f64>())
        .sum()
}
