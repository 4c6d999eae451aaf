//! From jig points (pixel, distance) to a [`JigModel`]: checks, the fit, `auto` selection.

use serde::{Deserialize, Serialize};

use crate::JigError;
use crate::fit::{FittedModel, fit_model};
use crate::model::{
    CalibrationPoint, CandidateSummary, JigModel, MODEL_FORMAT, MODEL_VERSION, ModelSelection,
    ValidRange,
};
use crate::model_spec::ModelSpec;
use crate::unit::Unit;

/// One jig observation: the peak pixel of an image and the jig's distance for it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JigPoint {
    /// The image, when known (named in warnings and reports).
    pub image: Option<String>,
    /// The peak pixel on the calibrated row.
    pub pixel: f64,
    /// The jig distance, in the input's unit.
    pub distance: f64,
}

/// What a calibration needs besides the points: names and provenance for the model file.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationInput {
    /// The head's name.
    pub head: String,
    /// Unit of the distances.
    pub unit: Unit,
    /// The points, in image order.
    pub points: Vec<JigPoint>,
    /// The image row the peaks were taken on, when known.
    pub row: Option<f64>,
    /// The image width in pixels, when known (fixes the pinhole1d distortion centre).
    pub image_width: Option<u32>,
    /// The peak settings, recorded verbatim in the model file.
    pub peak_settings: serde_json::Value,
    /// Creation time (RFC 3339) for the model file.
    pub created: String,
    /// Version of the tool writing the model.
    pub tool_version: String,
}

/// A finished calibration: the model, the comparison of every candidate model on the same
/// points, and warnings about the data (repeats, ...).
#[derive(Debug, Clone)]
pub struct JigCalibration {
    /// The model file's content.
    pub model: JigModel,
    /// Every candidate of `auto` fitted to the same points (for the report), chosen or not.
    pub comparison: Vec<CandidateSummary>,
    /// Warnings about the data; the calibration went on.
    pub warnings: Vec<String>,
}

/// Checks the points: finite, at least two distinct distances, and pixel monotonic in distance
/// (the mean pixel of each distinct distance strictly increasing or strictly decreasing).
/// Returns warnings (repeats at one distance are allowed and noted).
///
/// # Errors
/// [`JigError::Data`] naming the offending points.
pub fn check_points(points: &[JigPoint]) -> Result<Vec<String>, JigError> {
    let name = |p: &JigPoint| {
        p.image
            .clone()
            .unwrap_or_else(|| format!("pixel {}", p.pixel))
    };
    for p in points {
        if !p.pixel.is_finite() || !p.distance.is_finite() {
            return Err(JigError::Data(format!(
                "{}: pixel {} / distance {} is not finite",
                name(p),
                p.pixel,
                p.distance
            )));
        }
    }
    let mut sorted: Vec<&JigPoint> = points.iter().collect();
    sorted.sort_by(|a, b| a.distance.total_cmp(&b.distance));
    // Groups of equal distance: (distance, mean pixel, members).
    let mut groups: Vec<(f64, f64, Vec<&JigPoint>)> = Vec::new();
    for p in sorted {
        match groups.last_mut() {
            Some((d, _, members)) if *d == p.distance => members.push(p),
            _ => groups.push((p.distance, 0.0, vec![p])),
        }
    }
    let mut warnings = Vec::new();
    for (d, mean, members) in &mut groups {
        *mean = members.iter().map(|p| p.pixel).sum::<f64>() / members.len() as f64;
        if members.len() > 1 {
            warnings.push(format!(
                "{} images at distance {d} ({}): used as repeats",
                members.len(),
                members
                    .iter()
                    .map(|p| name(p))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
    }
    if groups.len() < 2 {
        return Err(JigError::Data(
            "all points are at one distance: a calibration needs at least two".into(),
        ));
    }
    let rising = groups[1].1 > groups[0].1;
    for w in groups.windows(2) {
        let ok = if rising {
            w[1].1 > w[0].1
        } else {
            w[1].1 < w[0].1
        };
        if !ok {
            return Err(JigError::Data(format!(
                "the pixel is not monotonic in distance: distance {} gives pixel {:.3} ({}) but \
                 distance {} gives pixel {:.3} ({}); a wrong distance, a swapped image or a \
                 false peak",
                w[0].0,
                w[0].1,
                w[0].2
                    .iter()
                    .map(|p| name(p))
                    .collect::<Vec<_>>()
                    .join(", "),
                w[1].0,
                w[1].1,
                w[1].2
                    .iter()
                    .map(|p| name(p))
                    .collect::<Vec<_>>()
                    .join(", "),
            )));
        }
    }
    Ok(warnings)
}

/// Fits `spec` (or chooses by `auto`) and builds the model file's content.
///
/// `auto` fits `poly:1..=5` and `pinhole1d:0..=2`; among the candidates whose leave-one-out RMSE
/// is within 10 % of the best, it takes the one with the lowest BIC (LOO guards against
/// over-fitting the range, BIC against needless parameters when LOO cannot tell them apart).
///
/// # Errors
/// [`JigError::Data`] from [`check_points`]; the fit's errors for a named model;
/// [`JigError::Fit`] when no `auto` candidate can be fitted.
pub fn calibrate(input: &CalibrationInput, spec: ModelSpec) -> Result<JigCalibration, JigError> {
    let warnings = check_points(&input.points)?;
    let pixels: Vec<f64> = input.points.iter().map(|p| p.pixel).collect();
    let distances: Vec<f64> = input.points.iter().map(|p| p.distance).collect();
    let mut fits: Vec<(ModelSpec, Result<FittedModel, JigError>)> = ModelSpec::auto_candidates()
        .into_iter()
        .map(|s| (s, fit_model(s, &pixels, &distances, input.image_width)))
        .collect();
    let comparison: Vec<CandidateSummary> = fits.iter().map(|(s, f)| summary(*s, f)).collect();
    let (fitted, selection) = match spec {
        ModelSpec::Auto => {
            let (chosen, reason) = choose(&comparison)?;
            let idx = fits
                .iter()
                .position(|(s, _)| s.to_string() == chosen)
                .ok_or_else(|| JigError::Fit {
                    model: "auto".into(),
                    message: "chosen candidate missing".into(),
                })?;
            let fitted = fits.swap_remove(idx).1?;
            (
                fitted,
                Some(ModelSelection {
                    chosen,
                    reason,
                    candidates: comparison.clone(),
                }),
            )
        }
        s => match fits.iter().position(|(c, _)| *c == s) {
            Some(idx) => (fits.swap_remove(idx).1?, None),
            None => (fit_model(s, &pixels, &distances, input.image_width)?, None),
        },
    };
    let range = valid_range(&pixels, &distances);
    let calibration = input
        .points
        .iter()
        .zip(fitted.residuals.iter().zip(&fitted.loo_errors))
        .map(|(p, (r, l))| CalibrationPoint {
            image: p.image.clone(),
            pixel: p.pixel,
            distance: p.distance,
            residual: *r,
            loo_error: *l,
        })
        .collect();
    let model = JigModel {
        format: MODEL_FORMAT.to_string(),
        version: MODEL_VERSION,
        head: input.head.clone(),
        unit: input.unit,
        parameter_names: fitted.params.parameter_names(),
        model: fitted.params,
        covariance: fitted.covariance,
        valid_range: range,
        calibration,
        statistics: fitted.statistics,
        regression_table: fitted.regression_table,
        selection,
        row: input.row,
        peak_settings: input.peak_settings.clone(),
        created: input.created.clone(),
        tool_version: input.tool_version.clone(),
    };
    Ok(JigCalibration {
        model,
        comparison,
        warnings,
    })
}

fn valid_range(pixels: &[f64], distances: &[f64]) -> ValidRange {
    let minmax = |v: &[f64]| {
        v.iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
                (l.min(x), h.max(x))
            })
    };
    let (pixel_min, pixel_max) = minmax(pixels);
    let (distance_min, distance_max) = minmax(distances);
    ValidRange {
        pixel_min,
        pixel_max,
        distance_min,
        distance_max,
    }
}

fn summary(spec: ModelSpec, fit: &Result<FittedModel, JigError>) -> CandidateSummary {
    match fit {
        Ok(f) => CandidateSummary {
            model: spec.to_string(),
            n_params: f.statistics.n_params,
            residual_sd: f.statistics.residual_sd,
            loo_rmse: f.statistics.loo_rmse,
            max_abs_loo: f.statistics.max_abs_loo,
            bic: f.statistics.bic,
            aic: f.statistics.aic,
            error: None,
        },
        Err(e) => CandidateSummary {
            model: spec.to_string(),
            n_params: 0,
            residual_sd: f64::NAN,
            loo_rmse: f64::NAN,
            max_abs_loo: f64::NAN,
            bic: f64::NAN,
            aic: f64::NAN,
            error: Some(e.to_string()),
        },
    }
}

/// The `auto` rule: lowest BIC among candidates with LOO RMSE within 10 % of the best.
fn choose(candidates: &[CandidateSummary]) -> Result<(String, String), JigError> {
    let ok: Vec<&CandidateSummary> = candidates
        .iter()
        .filter(|c| c.error.is_none() && c.loo_rmse.is_finite())
        .collect();
    let best = ok
        .iter()
        .min_by(|a, b| a.loo_rmse.total_cmp(&b.loo_rmse))
        .ok_or_else(|| JigError::Fit {
            model: "auto".into(),
            message: "no candidate model could be fitted".into(),
        })?;
    let limit = best.loo_rmse * 1.1;
    let eligible: Vec<&&CandidateSummary> = ok.iter().filter(|c| c.loo_rmse <= limit).collect();
    let chosen = eligible
        .iter()
        .min_by(|a, b| a.bic.total_cmp(&b.bic))
        .copied()
        .unwrap_or(best);
    let reason = format!(
        "{} has the lowest BIC ({:.2}) among the models whose leave-one-out RMSE is within 10 % \
         of the best ({} at {:.3e}): {}",
        chosen.model,
        chosen.bic,
        best.model,
        best.loo_rmse,
        eligible
            .iter()
            .map(|c| format!("{} (LOO {:.3e}, BIC {:.2})", c.model, c.loo_rmse, c.bic))
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok((chosen.model.clone(), reason))
}
