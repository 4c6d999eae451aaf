//! The consistency checks a model file must pass before anything reads a distance through it:
//! a file with a wrong parameter count, a zero scale, an indefinite covariance or no calibration
//! points would otherwise give NaN distances or a vacuous verdict.

use nalgebra::DMatrix;

use crate::model::{CalibrationPoint, JigModel, ModelParams, Polynomial, ValidRange};
use crate::model_spec::{PINHOLE1D_TERMS, POLY_DEGREES};
use crate::pinhole1d::Pinhole1d;

/// Relative round-off allowed in the covariance's symmetry and smallest eigenvalue: a fitted
/// covariance is symmetric and positive semi-definite to about 1e-15 of its largest entry.
const COVARIANCE_TOLERANCE: f64 = 1e-9;

/// Checks `model` field by field; the message names the field (as a JSON path) and what it
/// must be.
pub(crate) fn check_model(model: &JigModel) -> Result<(), String> {
    match &model.model {
        ModelParams::Poly(p) => check_polynomial(p)?,
        ModelParams::Pinhole1d(p) => check_pinhole1d(p)?,
        ModelParams::Pinhole(p) => {
            finite("model.parameters.row", p.row)?;
            p.head
                .camera
                .validate()
                .map_err(|e| format!("model.parameters.head.camera: {e}"))?;
            let plane = &p.head.plane;
            finite_all("model.parameters.head.plane.normal", plane.normal.iter())?;
            finite("model.parameters.head.plane.distance", plane.distance)?;
            let frame = p.head.frame.as_ref().ok_or(
                "model.parameters.head.frame is missing: a pinhole jig model needs the head frame",
            )?;
            finite_all("model.parameters.head.frame.radial", frame.radial.iter())?;
            finite("model.parameters.head.frame.offset", frame.offset)?;
        }
    }
    let names = model.model.parameter_names();
    if model.parameter_names != names {
        return Err(format!(
            "parameter_names is {:?}, expected {names:?} for {}",
            model.parameter_names,
            model.model.label()
        ));
    }
    check_covariance(&model.covariance, names.len(), &model.model.label())?;
    check_range(&model.valid_range)?;
    check_calibration(&model.calibration)?;
    let s = &model.statistics;
    if s.n != model.calibration.len() {
        return Err(format!(
            "statistics.n is {}, but the calibration list holds {} points",
            s.n,
            model.calibration.len()
        ));
    }
    if !(s.residual_sd.is_finite() && s.residual_sd >= 0.0) {
        return Err(format!(
            "statistics.residual_sd is {}, expected a finite number >= 0",
            s.residual_sd
        ));
    }
    finite("statistics.seed_average_error", s.seed_average_error)
}

fn check_polynomial(p: &Polynomial) -> Result<(), String> {
    if !POLY_DEGREES.contains(&p.degree) {
        return Err(format!(
            "model.parameters.degree is {}, expected {}..={}",
            p.degree,
            POLY_DEGREES.start(),
            POLY_DEGREES.end()
        ));
    }
    for (field, values) in [
        ("coefficients", &p.coefficients),
        ("raw_coefficients", &p.raw_coefficients),
    ] {
        if values.len() != p.degree + 1 {
            return Err(format!(
                "model.parameters.{field} holds {} values, poly:{} needs {}",
                values.len(),
                p.degree,
                p.degree + 1
            ));
        }
        finite_all(&format!("model.parameters.{field}"), values.iter())?;
    }
    finite("model.parameters.pixel_offset", p.pixel_offset)?;
    positive_scale("model.parameters.pixel_scale", p.pixel_scale)
}

fn check_pinhole1d(p: &Pinhole1d) -> Result<(), String> {
    if !PINHOLE1D_TERMS.contains(&p.distortion.len()) {
        return Err(format!(
            "model.parameters.distortion holds {} terms, expected {}..={}",
            p.distortion.len(),
            PINHOLE1D_TERMS.start(),
            PINHOLE1D_TERMS.end()
        ));
    }
    finite_fields(
        "model.parameters",
        &[
            ("a", p.a),
            ("b", p.b),
            ("c", p.c),
            ("pixel_centre", p.pixel_centre),
        ],
    )?;
    finite_all("model.parameters.distortion", p.distortion.iter())?;
    positive_scale("model.parameters.pixel_scale", p.pixel_scale)
}

/// The covariance must be `k x k`, finite, symmetric and positive semi-definite (eigenvalues
/// of the symmetric matrix by nalgebra's symmetric QR iteration).
fn check_covariance(c: &[Vec<f64>], k: usize, label: &str) -> Result<(), String> {
    if c.len() != k || c.iter().any(|r| r.len() != k) {
        return Err(format!(
            "covariance must be {k}x{k} for {label}, got {} rows of lengths {:?}",
            c.len(),
            c.iter().map(Vec::len).collect::<Vec<_>>()
        ));
    }
    for (i, row) in c.iter().enumerate() {
        finite_all(&format!("covariance[{i}]"), row.iter())?;
    }
    let m = DMatrix::from_fn(k, k, |i, j| c[i][j]);
    let scale = m.amax();
    for i in 0..k {
        for j in 0..i {
            if (m[(i, j)] - m[(j, i)]).abs() > COVARIANCE_TOLERANCE * scale {
                return Err(format!(
                    "covariance is not symmetric: [{i}][{j}] = {} but [{j}][{i}] = {}",
                    m[(i, j)],
                    m[(j, i)]
                ));
            }
        }
    }
    if k == 0 || scale == 0.0 {
        return Ok(());
    }
    let eigenvalues = m.symmetric_eigenvalues();
    let smallest = eigenvalues.min();
    if smallest < -COVARIANCE_TOLERANCE * eigenvalues.amax() {
        return Err(format!(
            "covariance is not positive semi-definite: its smallest eigenvalue is {smallest:e}"
        ));
    }
    Ok(())
}

fn check_range(r: &ValidRange) -> Result<(), String> {
    finite_fields(
        "valid_range",
        &[
            ("pixel_min", r.pixel_min),
            ("pixel_max", r.pixel_max),
            ("distance_min", r.distance_min),
            ("distance_max", r.distance_max),
        ],
    )?;
    if r.pixel_min >= r.pixel_max {
        return Err(format!(
            "valid_range: pixel_min {} must be below pixel_max {}",
            r.pixel_min, r.pixel_max
        ));
    }
    if r.distance_min > r.distance_max {
        return Err(format!(
            "valid_range: distance_min {} must not exceed distance_max {}",
            r.distance_min, r.distance_max
        ));
    }
    Ok(())
}

fn check_calibration(points: &[CalibrationPoint]) -> Result<(), String> {
    if points.is_empty() {
        return Err(
            "calibration is empty: a model file must hold the points it was fitted to".into(),
        );
    }
    for (i, p) in points.iter().enumerate() {
        finite_fields(
            &format!("calibration[{i}]"),
            &[
                ("pixel", p.pixel),
                ("distance", p.distance),
                ("residual", p.residual),
                ("loo_error", p.loo_error),
            ],
        )?;
    }
    Ok(())
}

fn finite(field: &str, v: f64) -> Result<(), String> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(format!("{field} is {v}, expected a finite number"))
    }
}

/// [`finite`] on each `(name, value)` of the object at `path`.
fn finite_fields(path: &str, fields: &[(&str, f64)]) -> Result<(), String> {
    for (name, v) in fields {
        finite(&format!("{path}.{name}"), *v)?;
    }
    Ok(())
}

fn finite_all<'a>(field: &str, values: impl Iterator<Item = &'a f64>) -> Result<(), String> {
    for (i, &v) in values.enumerate() {
        finite(&format!("{field}[{i}]"), v)?;
    }
    Ok(())
}

fn positive_scale(field: &str, v: f64) -> Result<(), String> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(format!(
            "{field} is {v}, expected a finite positive number of pixels"
        ))
    }
}
