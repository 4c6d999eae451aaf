//! Certification of a ring head against a radius tolerance, as the jig models are certified:
//! PASS when (1) the prediction interval's half-width `t_{(1+C)/2, dof} sqrt(s^2 + u^2)` (`s`
//! the radius residuals' standard error, `u` the head's radius uncertainty at the pixel) stays
//! within the tolerance at every calibration point and over the calibrated field (72 angles at
//! 5 radii spanning the calibration points' radii, where they are seen in the image), (2) no
//! residual of a point used exceeds it and (3) no leave-one-view-out (for known rings,
//! leave-one-ring-out) error exceeds it. A figure that is NaN or infinite breaks its rule.

use std::f64::consts::TAU;

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::CameraError;
use crate::ring_head_calibration::{
    RingCalibrationPoint, RingCalibrationSource, RingHeadCalibration,
};

/// Reads a number written as `null` (how JSON writes NaN) back as NaN.
pub(crate) fn null_as_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Option::<f64>::deserialize(d).map(|v| v.unwrap_or(f64::NAN))
}

/// Where a certification figure is worst.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RingWorst {
    /// The figure's value there (absolute), in the head's unit.
    #[serde(deserialize_with = "null_as_nan")]
    pub value: f64,
    /// The view (or known ring), for a calibration point.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub view: Option<String>,
    /// Angle about the head axis, degrees.
    #[serde(deserialize_with = "null_as_nan")]
    pub angle_deg: f64,
    /// Radius there.
    #[serde(deserialize_with = "null_as_nan")]
    pub radius: f64,
}

impl RingWorst {
    fn nowhere() -> Self {
        Self {
            value: f64::NAN,
            view: None,
            angle_deg: f64::NAN,
            radius: f64::NAN,
        }
    }

    fn place(&self, unit: &str, group: &str) -> String {
        let at = format!(
            "angle {:.2} deg, radius {:.4} {unit}",
            self.angle_deg, self.radius
        );
        match &self.view {
            Some(v) => format!("{group} {v} ({at})"),
            None => at,
        }
    }
}

/// `candidate` when it is worse than `worst` (larger, or not finite where `worst` is finite)
/// or nothing was seen yet; `worst` otherwise.
fn keep_worse(worst: Option<RingWorst>, candidate: RingWorst) -> Option<RingWorst> {
    match worst {
        Some(w)
            if !(candidate.value > w.value
                || (!candidate.value.is_finite() && w.value.is_finite())) =>
        {
            Some(w)
        }
        _ => Some(candidate),
    }
}

/// A ring head's certification verdict with the figures it rests on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RingHeadCertification {
    /// PASS (true) or FAIL.
    pub pass: bool,
    /// The tolerance, in the head's unit.
    pub tolerance: f64,
    /// The confidence of the prediction interval.
    pub confidence: f64,
    /// The head's length unit.
    pub unit: String,
    /// The two-sided Student t critical value on the residual degrees of freedom.
    pub t_critical: f64,
    /// Largest prediction-interval half-width.
    pub max_prediction_half_width: RingWorst,
    /// Largest absolute residual of a point used.
    pub max_abs_residual: RingWorst,
    /// Largest absolute leave-one-view-out error.
    pub max_abs_loo: RingWorst,
    /// Standard error of the radius residuals.
    #[serde(deserialize_with = "null_as_nan")]
    pub residual_sd: f64,
    /// Why it failed: one line per rule broken (empty on PASS).
    pub reasons: Vec<String>,
    /// What calibrated the head (its groups of points are views or rings).
    #[serde(default)]
    pub source: RingCalibrationSource,
}

impl RingHeadCertification {
    /// A plain-text summary: verdict, reasons, and the figures.
    pub fn summary(&self) -> String {
        let u = &self.unit;
        let group = self.source.group_word();
        let mut s = format!(
            "{} at tolerance {} {u}, confidence {}\n",
            if self.pass { "PASS" } else { "FAIL" },
            self.tolerance,
            self.confidence
        );
        for r in &self.reasons {
            s.push_str(&format!("  reason: {r}\n"));
        }
        for (what, w) in [
            (
                "prediction interval half-width",
                &self.max_prediction_half_width,
            ),
            ("largest residual", &self.max_abs_residual),
            (
                &format!("largest leave-one-{group}-out error"),
                &self.max_abs_loo,
            ),
        ] {
            s.push_str(&format!(
                "  {what}: {:.6} {u} at {}\n",
                w.value,
                w.place(u, group)
            ));
        }
        s.push_str(&format!(
            "  standard error of the radius residuals: {:.6} {u}\n",
            self.residual_sd
        ));
        s
    }
}

/// Certifies a calibrated ring head against `tolerance` (in `unit`, the head's) at
/// `confidence` (module documentation).
///
/// # Errors
/// [`CameraError::InvalidArgument`] for a tolerance that is not positive;
/// [`CameraError::Stats`] for a confidence outside (0, 1).
pub fn certify_ring_head(
    cal: &RingHeadCalibration,
    unit: &str,
    tolerance: f64,
    confidence: f64,
) -> Result<RingHeadCertification, CameraError> {
    if !(tolerance > 0.0 && tolerance.is_finite()) {
        return Err(CameraError::InvalidArgument(format!(
            "the tolerance must be a positive length, got {tolerance}"
        )));
    }
    let group = cal.source.group_word();
    let t = laserprof_stats::dist::t_two_sided_critical(confidence, cal.dof.max(1) as f64)?;
    let s = cal.residual_sd;
    let head = &cal.head;
    let half_width_at = |px: &Vector2<f64>| {
        head.sample_at(px)
            .map_or(f64::NAN, |e| t * (s * s + e.u * e.u).sqrt())
    };
    let used: Vec<&RingCalibrationPoint> = cal.points.iter().filter(|p| p.used).collect();
    let at_point = |p: &RingCalibrationPoint, value: f64| RingWorst {
        value,
        view: Some(p.view.clone()),
        angle_deg: p.angle_deg,
        radius: p.radius,
    };
    let mut band = None;
    for p in &used {
        band = keep_worse(band, at_point(p, half_width_at(&Vector2::new(p.u, p.v))));
    }
    let (r_lo, r_hi) = used
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.radius), b.max(p.radius))
        });
    if r_lo.is_finite() && r_hi.is_finite() {
        let (w, h) = (f64::from(head.camera.width), f64::from(head.camera.height));
        for i in 0..5 {
            let radius = r_lo + (r_hi - r_lo) * f64::from(i) / 4.0;
            for k in 0..72 {
                let angle = TAU * f64::from(k) / 72.0;
                let Some(px) = head.pixel_of(angle, radius) else {
                    continue;
                };
                if px.x < -0.5 || px.y < -0.5 || px.x > w - 0.5 || px.y > h - 0.5 {
                    continue;
                }
                band = keep_worse(
                    band,
                    RingWorst {
                        value: half_width_at(&px),
                        view: None,
                        angle_deg: angle.to_degrees(),
                        radius,
                    },
                );
            }
        }
    }
    let (mut residual, mut loo) = (None, None);
    for p in &used {
        residual = keep_worse(residual, at_point(p, p.residual.abs()));
        loo = keep_worse(loo, at_point(p, p.loo_error.abs()));
    }
    let band = band.unwrap_or_else(RingWorst::nowhere);
    let residual = residual.unwrap_or_else(RingWorst::nowhere);
    let loo = loo.unwrap_or_else(RingWorst::nowhere);
    let mut reasons = Vec::new();
    if used.is_empty() {
        reasons.push("the calibration holds no ring points".to_string());
    }
    for (what, w) in [
        (
            format!(
                "the {:.0} % prediction interval's half-width",
                confidence * 100.0
            ),
            &band,
        ),
        ("a residual".to_string(), &residual),
        (format!("a leave-one-{group}-out error"), &loo),
    ] {
        // Written so that NaN or infinity breaks the rule.
        if !(w.value.is_finite() && w.value <= tolerance) {
            reasons.push(format!(
                "{what} reaches {:.6} {unit} > tolerance {tolerance} {unit}, worst at {}",
                w.value,
                w.place(unit, group)
            ));
        }
    }
    if !(t.is_finite() && s.is_finite()) {
        reasons.push(format!(
            "the t value ({t}) or the residual standard error ({s}) is not a finite number"
        ));
    }
    Ok(RingHeadCertification {
        pass: reasons.is_empty(),
        tolerance,
        confidence,
        unit: unit.to_string(),
        t_critical: t,
        max_prediction_half_width: band,
        max_abs_residual: residual,
        max_abs_loo: loo,
        residual_sd: s,
        reasons,
        source: cal.source,
    })
}
