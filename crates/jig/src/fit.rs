//! Fitting one model kind to `(pixel, distance)` points: parameters, covariance, residuals,
//! leave-one-out errors, residual statistics and the regression table.

use crate::JigError;
use crate::model::{ModelParams, ParameterEstimate, Polynomial, ResidualStats};
use crate::model_spec::ModelSpec;
use crate::pinhole1d::Pinhole1d;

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
    pub regression_table: Vec<ParameterEstimate>,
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
) -> Result<Vec<ParameterEstimate>, JigError> {
    let row = |name: String, estimate: f64, se: f64| -> Result<ParameterEstimate, JigError> {
        let t_value = estimate / se;
        Ok(ParameterEstimate {
            name,
            estimate,
            std_error: se,
            t_value,
            p_value: laserprof_stats::dist::t_two_sided_p(t_value, dof as f64)?,
        })
    };
    match params {
        // The dissertation's table (Table 7.2) is in the raw pixel: a0 + a1 x + a2 x^2 + a3 x^3.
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
