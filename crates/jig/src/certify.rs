//! Certification of a head model against a tolerance, and the drift between two calibrations.

use serde::{Deserialize, Serialize};

use crate::JigError;
use crate::model::JigModel;
use crate::unit::Unit;

/// Points on which the prediction interval is evaluated across the valid pixel range (the
/// calibration pixels are added to them): fine enough that the interval, smooth in the pixel,
/// cannot peak unseen between two of them.
const RANGE_SAMPLES: usize = 401;

/// Whether `value` is worse than the worst so far: larger, or not finite where the worst so far
/// is finite (an infinite leave-one-out error, from a refit that failed, or a NaN interval is
/// worse than any finite one), or the first value seen.
fn is_worse(value: f64, worst: Option<&Worst>) -> bool {
    worst.is_none_or(|w| value > w.value || (!value.is_finite() && w.value.is_finite()))
}

/// Where a certification figure is worst.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Worst {
    /// The figure's value there (absolute), in the model's unit.
    pub value: f64,
    /// The pixel.
    pub pixel: f64,
    /// The distance there (the jig's distance for a calibration point, the model's otherwise).
    pub distance: f64,
    /// The image, for a calibration point whose image is known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image: Option<String>,
}

impl Worst {
    fn place(&self, unit: Unit) -> String {
        match &self.image {
            Some(img) => format!(
                "image {img} (pixel {:.3}, distance {:.5} {unit})",
                self.pixel, self.distance
            ),
            None => format!(
                "pixel {:.3} (distance {:.5} {unit})",
                self.pixel, self.distance
            ),
        }
    }
}

/// A certification verdict with the figures it rests on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Certification {
    /// PASS (true) or FAIL.
    pub pass: bool,
    /// The tolerance, in the model's unit.
    pub tolerance: f64,
    /// The confidence of the prediction interval.
    pub confidence: f64,
    /// The model's unit.
    pub unit: Unit,
    /// The two-sided Student t critical value on the residual degrees of freedom.
    pub t_critical: f64,
    /// Largest prediction-interval half-width `t * u` over the valid range.
    pub max_prediction_half_width: Worst,
    /// Largest absolute residual.
    pub max_abs_residual: Worst,
    /// Largest absolute leave-one-out error.
    pub max_abs_loo: Worst,
    /// The dissertation's average error `sqrt(SS_res) / n`.
    pub seed_average_error: f64,
    /// Standard error of regression `sqrt(SS_res / dof)`.
    pub residual_sd: f64,
    /// Why it failed: one line per rule broken (empty on PASS).
    pub reasons: Vec<String>,
}

impl Certification {
    /// A plain-text summary: verdict, reasons, and the figures.
    pub fn summary(&self) -> String {
        let u = self.unit;
        let mut s = format!(
            "{} at tolerance {} {u}, confidence {}\n",
            if self.pass { "PASS" } else { "FAIL" },
            self.tolerance,
            self.confidence
        );
        for r in &self.reasons {
            s.push_str(&format!("  reason: {r}\n"));
        }
        s.push_str(&format!(
            "  prediction interval half-width (max over range): {:.6} {u} at {}\n",
            self.max_prediction_half_width.value,
            self.max_prediction_half_width.place(u)
        ));
        s.push_str(&format!(
            "  largest residual: {:.6} {u} at {}\n",
            self.max_abs_residual.value,
            self.max_abs_residual.place(u)
        ));
        s.push_str(&format!(
            "  largest leave-one-out error: {:.6} {u} at {}\n",
            self.max_abs_loo.value,
            self.max_abs_loo.place(u)
        ));
        s.push_str(&format!(
            "  seed average error sqrt(SS_res)/n: {:.6} {u}; standard error of regression: {:.6} {u}\n",
            self.seed_average_error, self.residual_sd
        ));
        s
    }
}

/// Certifies `model` against `tolerance` (in the model's unit) at `confidence`.
///
/// PASS when (1) the prediction interval's half-width `t_{(1+C)/2, dof} * u(pixel)` stays within
/// the tolerance over the whole valid pixel range, (2) no calibration residual exceeds it, and
/// (3) no leave-one-out error exceeds it. Otherwise FAIL, with one reason per broken rule naming
/// the worst place. A model with no calibration points, or any figure that is NaN or infinite
/// (an interval, a residual, a leave-one-out error, the t value, the residual statistics), is
/// FAIL.
///
/// # Errors
/// [`JigError::InvalidArgument`] for a tolerance that is not positive; [`JigError::Stats`] for a
/// confidence outside (0, 1); [`JigError::Pixel`] when the model cannot be evaluated over its
/// own range.
pub fn certify(
    model: &JigModel,
    tolerance: f64,
    confidence: f64,
) -> Result<Certification, JigError> {
    if !(tolerance > 0.0 && tolerance.is_finite()) {
        return Err(JigError::InvalidArgument(format!(
            "the tolerance must be a positive length, got {tolerance}"
        )));
    }
    let dof = model.statistics.dof.max(1) as f64;
    let t_critical = laserprof_stats::dist::t_two_sided_critical(confidence, dof)?;
    let r = model.valid_range;
    let mut pixels: Vec<f64> = (0..RANGE_SAMPLES)
        .map(|i| r.pixel_min + (r.pixel_max - r.pixel_min) * i as f64 / (RANGE_SAMPLES - 1) as f64)
        .collect();
    pixels.extend(model.calibration.iter().map(|p| p.pixel));
    let mut band: Option<Worst> = None;
    for &p in &pixels {
        let est = model.distance_at(p)?;
        // A distance that is not finite makes the interval there meaningless: the worst case.
        let half = if est.distance.is_finite() {
            t_critical * est.u
        } else {
            f64::NAN
        };
        if is_worse(half, band.as_ref()) {
            band = Some(Worst {
                value: half,
                pixel: p,
                distance: est.distance,
                image: None,
            });
        }
    }
    let worst_point = |value: &dyn Fn(&crate::CalibrationPoint) -> f64| -> Option<Worst> {
        let mut w: Option<Worst> = None;
        for p in &model.calibration {
            let v = value(p).abs();
            if is_worse(v, w.as_ref()) {
                w = Some(Worst {
                    value: v,
                    pixel: p.pixel,
                    distance: p.distance,
                    image: p.image.clone(),
                });
            }
        }
        w
    };
    let unit = model.unit;
    let mut reasons = Vec::new();
    if model.calibration.is_empty() {
        reasons.push("the model holds no calibration points".to_string());
    }
    let nowhere = || Worst {
        value: f64::NAN,
        pixel: f64::NAN,
        distance: f64::NAN,
        image: None,
    };
    let band = band.unwrap_or_else(nowhere);
    let residual = worst_point(&|p| p.residual).unwrap_or_else(nowhere);
    let loo = worst_point(&|p| p.loo_error).unwrap_or_else(nowhere);
    // Every comparison below is written so that NaN or infinity breaks the rule: a verdict
    // resting on a figure that is not finite is FAIL, never PASS.
    if !(band.value.is_finite() && band.value <= tolerance) {
        reasons.push(format!(
            "the {:.0} % prediction interval's half-width reaches {:.6} {unit} > tolerance {tolerance} {unit}, worst at {}",
            confidence * 100.0,
            band.value,
            band.place(unit)
        ));
    }
    if !(residual.value.is_finite() && residual.value <= tolerance) {
        reasons.push(format!(
            "residual {:.6} {unit} exceeds the tolerance {tolerance} {unit} at {}",
            residual.value,
            residual.place(unit)
        ));
    }
    if !(loo.value.is_finite() && loo.value <= tolerance) {
        reasons.push(format!(
            "leave-one-out error {:.6} {unit} exceeds the tolerance {tolerance} {unit} at {}",
            loo.value,
            loo.place(unit)
        ));
    }
    let s = &model.statistics;
    for (name, v) in [
        ("t critical value", t_critical),
        ("seed average error", s.seed_average_error),
        ("standard error of regression", s.residual_sd),
    ] {
        if !v.is_finite() {
            reasons.push(format!("the {name} is {v}, not a finite number"));
        }
    }
    Ok(Certification {
        pass: reasons.is_empty(),
        tolerance,
        confidence,
        unit,
        t_critical,
        max_prediction_half_width: band,
        max_abs_residual: residual,
        max_abs_loo: loo,
        seed_average_error: model.statistics.seed_average_error,
        residual_sd: model.statistics.residual_sd,
        reasons,
    })
}

/// The drift of one head between two calibrations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// The old model's head.
    pub head_old: String,
    /// The new model's head.
    pub head_new: String,
    /// Unit of the differences (the old model's).
    pub unit: Unit,
    /// Common pixel range compared, low end.
    pub pixel_min: f64,
    /// Common pixel range compared, high end.
    pub pixel_max: f64,
    /// Largest `|new - old|` over the common range, where, and the old model's distance there.
    pub max_abs_difference: Worst,
    /// RMS of `new - old` over the common range (uniform in pixel).
    pub rms_difference: f64,
    /// Whether the largest difference is within the tolerance, when one was given.
    pub within_tolerance: Option<bool>,
    /// The tolerance, when given, in `unit`.
    pub tolerance: Option<f64>,
}

/// Compares two models of one head over their common pixel range (401 evenly spaced pixels).
///
/// # Errors
/// [`JigError::InvalidArgument`] when the ranges do not overlap; [`JigError::Pixel`] when a model
/// cannot be evaluated there.
pub fn compare(
    old: &JigModel,
    new: &JigModel,
    tolerance: Option<f64>,
) -> Result<Comparison, JigError> {
    let lo = old.valid_range.pixel_min.max(new.valid_range.pixel_min);
    let hi = old.valid_range.pixel_max.min(new.valid_range.pixel_max);
    if hi.is_nan() || lo.is_nan() || hi <= lo {
        return Err(JigError::InvalidArgument(format!(
            "the models' pixel ranges do not overlap ({:.2}..{:.2} and {:.2}..{:.2})",
            old.valid_range.pixel_min,
            old.valid_range.pixel_max,
            new.valid_range.pixel_min,
            new.valid_range.pixel_max
        )));
    }
    // Express the new model's distances in the old model's unit.
    let factor = old.unit.per_inch() / new.unit.per_inch();
    let mut worst = Worst {
        value: f64::NEG_INFINITY,
        pixel: f64::NAN,
        distance: f64::NAN,
        image: None,
    };
    let mut ss = 0.0;
    for i in 0..RANGE_SAMPLES {
        let p = lo + (hi - lo) * i as f64 / (RANGE_SAMPLES - 1) as f64;
        let a = old.distance_at(p)?.distance;
        let b = new.distance_at(p)?.distance * factor;
        let diff = b - a;
        ss += diff * diff;
        if diff.abs() > worst.value {
            worst = Worst {
                value: diff.abs(),
                pixel: p,
                distance: a,
                image: None,
            };
        }
    }
    Ok(Comparison {
        head_old: old.head.clone(),
        head_new: new.head.clone(),
        unit: old.unit,
        pixel_min: lo,
        pixel_max: hi,
        within_tolerance: tolerance.map(|t| worst.value <= t),
        max_abs_difference: worst,
        rms_difference: (ss / RANGE_SAMPLES as f64).sqrt(),
        tolerance,
    })
}
