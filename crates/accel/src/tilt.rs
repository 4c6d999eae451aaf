//! Pitch and roll from the specific force, with propagated standard uncertainties.
//!
//! Frame and signs: robot x forward, y left, z up; `G` is the specific force in g, `(0, 0, 1)`
//! when the robot is level and upright. For the attitude `Rz(yaw) Ry(pitch) Rx(roll)`,
//! `G = (-sin pitch, cos pitch sin roll, cos pitch cos roll)`, so (NXP AN3461)
//! `pitch = atan2(-Gx, sqrt(Gy^2 + Gz^2))` in [-90, 90] deg, positive nose (+x) down, and
//! `roll = atan2(Gy, Gz)` in (-180, 180] deg, positive left side (+y) up. Both are 0 when level
//! and upright. Within [`ROLL_GUARD_DEG`] of pitch +/-90 deg roll is undefined (no component of
//! gravity in the y-z plane) and is reported as `None`.
//!
//! The dissertation's form (Eq. 6.9/6.10) works on its gravity-direction vector `V' = -G` (a level
//! robot reads `(0, 0, -1)`): `theta_y = acos(V'x / sqrt(V'x^2 + V'z^2))`,
//! `theta_x = acos(V'y / sqrt(V'y^2 + V'z^2))`, both in [0, 180] deg and 90 deg when level;
//! for a pure pitch `theta_y = 90 deg - pitch`, for a pure roll `theta_x = 90 deg + roll`. It
//! cannot tell upright from inverted.

use nalgebra::{DMatrix, Matrix3, RowVector3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::align::Alignment;
use crate::calibrate::Calibration;
use crate::readings::Normalisation;

/// Roll is undefined when pitch is within this many degrees of +/-90.
pub const ROLL_GUARD_DEG: f64 = 0.5;

/// Which angle formulas to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TiltForm {
    /// pitch = atan2(-Gx, sqrt(Gy^2 + Gz^2)), roll = atan2(Gy, Gz).
    #[default]
    Atan2,
    /// The dissertation's Eq. 6.9/6.10 (0 to 180 deg; 90 when level).
    Seed,
}

/// An angle with its standard uncertainty, radians.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Angle {
    /// The angle, rad.
    pub value_rad: f64,
    /// Its standard uncertainty, rad.
    pub u_rad: f64,
}

/// Pitch and roll (for the dissertation's form: theta_y and theta_x); `None` where undefined.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Tilt {
    /// Pitch (the dissertation's form: theta_y).
    pub pitch: Option<Angle>,
    /// Roll (the dissertation's form: theta_x).
    pub roll: Option<Angle>,
}

fn angle(value: f64, grad: RowVector3<f64>, cov: &Matrix3<f64>) -> Angle {
    let var = (grad * cov * grad.transpose())[(0, 0)];
    Angle {
        value_rad: value,
        u_rad: var.max(0.0).sqrt(),
    }
}

/// The atan2 forms with first-order uncertainty from the covariance of `g` (g^2).
pub fn tilt_atan2(g: &Vector3<f64>, cov: &Matrix3<f64>) -> Tilt {
    let n2 = g.norm_squared();
    let h = g.y.hypot(g.z);
    if !(n2.is_finite() && n2 > 0.0) {
        return Tilt {
            pitch: None,
            roll: None,
        };
    }
    let pitch = if h > 0.0 {
        let grad = RowVector3::new(-h / n2, g.x * g.y / (h * n2), g.x * g.z / (h * n2));
        Some(angle((-g.x).atan2(h), grad, cov))
    } else {
        // Exactly vertical: pitch is +/-90 deg, its first-order sensitivity is singular.
        Some(Angle {
            value_rad: (-g.x).signum() * std::f64::consts::FRAC_PI_2,
            u_rad: f64::NAN,
        })
    };
    let roll = (h > n2.sqrt() * ROLL_GUARD_DEG.to_radians().sin()).then(|| {
        let grad = RowVector3::new(0.0, g.z / (h * h), -g.y / (h * h));
        angle(g.y.atan2(g.z), grad, cov)
    });
    Tilt { pitch, roll }
}

/// The dissertation's Eq. 6.9/6.10 on `V' = -g`, with first-order uncertainty. `theta = acos(x /
/// r)` is evaluated as `atan2(|z|, x)` (the same angle, better conditioned).
pub fn tilt_seed(g: &Vector3<f64>, cov: &Matrix3<f64>) -> Tilt {
    let vp = -g;
    let one = |x: f64, z: f64, ix: usize| -> Option<Angle> {
        let r2 = x * x + z * z;
        if !(r2.is_finite() && r2 > 1e-18 * vp.norm_squared().max(f64::MIN_POSITIVE)) {
            return None;
        }
        // d/dV' of atan2(|z|, x); V' = -G flips the sign of the gradient by G.
        let mut grad = RowVector3::zeros();
        grad[ix] = z.abs() / r2;
        grad[2] = -z.signum() * x / r2;
        Some(angle(z.abs().atan2(x), grad, cov))
    };
    Tilt {
        pitch: one(vp.x, vp.z, 0),
        roll: one(vp.y, vp.z, 1),
    }
}

/// Everything from a raw reading to pitch and roll: normalisation, the optional calibration,
/// the optional mounting alignment, and the reading noise for the uncertainty.
#[derive(Debug, Clone)]
pub struct TiltPipeline {
    /// The normalisation (Eq. 6.3) applied to raw readings.
    pub normalisation: Normalisation,
    /// The calibration (normalised reading to sensor specific force); `None` uses the
    /// normalised reading as the specific force.
    pub calibration: Option<Calibration>,
    /// The mounting alignment; `None` takes the sensor frame as the robot frame.
    pub alignment: Option<Alignment>,
    /// Standard deviation of one normalised reading per axis (its noise).
    pub noise_sd: Vector3<f64>,
}

impl TiltPipeline {
    /// The robot-frame specific force of a raw reading and its covariance (reading noise plus
    /// calibration covariance, first order).
    pub fn specific_force(&self, raw: &Vector3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
        self.specific_force_with(raw, self.parameter_covariance().as_ref())
    }

    /// The calibration's parameter covariance, built once per call or batch.
    fn parameter_covariance(&self) -> Option<DMatrix<f64>> {
        self.calibration
            .as_ref()
            .map(Calibration::covariance_matrix)
    }

    fn specific_force_with(
        &self,
        raw: &Vector3<f64>,
        cov_p: Option<&DMatrix<f64>>,
    ) -> (Vector3<f64>, Matrix3<f64>) {
        let v = self.normalisation.apply(raw);
        let noise = Matrix3::from_diagonal(&self.noise_sd.component_mul(&self.noise_sd));
        let (s, cov_s) = match (&self.calibration, cov_p) {
            (Some(cal), Some(cov_p)) => {
                let (s, jp) = cal.apply_with_jacobian(&v);
                let m = cal.matrix3();
                let from_params = &jp * cov_p * jp.transpose();
                let from_params = Matrix3::from_fn(|r, c| from_params[(r, c)]);
                (s, m * noise * m.transpose() + from_params)
            }
            _ => (v, noise),
        };
        match &self.alignment {
            Some(a) => {
                let r = a.matrix3();
                (r * s, r * cov_s * r.transpose())
            }
            None => (s, cov_s),
        }
    }

    fn tilt_with(&self, raw: &Vector3<f64>, form: TiltForm, cov_p: Option<&DMatrix<f64>>) -> Tilt {
        let (g, cov) = self.specific_force_with(raw, cov_p);
        match form {
            TiltForm::Atan2 => tilt_atan2(&g, &cov),
            TiltForm::Seed => tilt_seed(&g, &cov),
        }
    }

    /// Pitch and roll of one raw reading.
    pub fn tilt(&self, raw: &Vector3<f64>, form: TiltForm) -> Tilt {
        self.tilt_with(raw, form, self.parameter_covariance().as_ref())
    }

    /// [`TiltPipeline::tilt`] over many readings in parallel; the output is in input order
    /// and identical to the sequential map.
    pub fn tilt_batch(&self, raws: &[Vector3<f64>], form: TiltForm) -> Vec<Tilt> {
        let cov_p = self.parameter_covariance();
        raws.par_iter()
            .map(|r| self.tilt_with(r, form, cov_p.as_ref()))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;
    use proptest::prelude::*;

    fn g_of(pitch: f64, roll: f64) -> Vector3<f64> {
        Rotation3::from_euler_angles(roll, pitch, 0.3).inverse() * Vector3::z()
    }

    #[test]
    fn level_is_zero_and_the_seed_form_reads_90() {
        let z = Matrix3::zeros();
        let t = tilt_atan2(&Vector3::z(), &z);
        assert_eq!(t.pitch.unwrap().value_rad, 0.0);
        assert_eq!(t.roll.unwrap().value_rad, 0.0);
        let s = tilt_seed(&Vector3::z(), &z);
        assert!((s.pitch.unwrap().value_rad.to_degrees() - 90.0).abs() < 1e-12);
        assert!((s.roll.unwrap().value_rad.to_degrees() - 90.0).abs() < 1e-12);
        // Upside down: atan2 says roll 180, the dissertation's form still says 90 (it cannot tell).
        let inv = tilt_atan2(&-Vector3::z(), &z);
        assert!((inv.roll.unwrap().value_rad.abs() - std::f64::consts::PI).abs() < 1e-12);
        let sinv = tilt_seed(&-Vector3::z(), &z);
        assert!((sinv.roll.unwrap().value_rad.to_degrees() - 90.0).abs() < 1e-12);
    }

    #[test]
    fn roll_is_undefined_near_vertical() {
        let t = tilt_atan2(&g_of(89.8f64.to_radians(), 0.2), &Matrix3::zeros());
        assert!(t.roll.is_none());
        assert!((t.pitch.unwrap().value_rad.to_degrees() - 89.8).abs() < 1e-9);
    }

    #[test]
    fn uncertainty_matches_monte_carlo_free_finite_differences() {
        // Isotropic noise sigma on G: u_pitch = sigma / |G| and u_roll = sigma / sqrt(Gy^2+Gz^2).
        let g = g_of(0.4, -0.7);
        let sigma = 1e-3;
        let cov = Matrix3::identity() * sigma * sigma;
        let t = tilt_atan2(&g, &cov);
        assert!((t.pitch.unwrap().u_rad - sigma).abs() < 1e-12);
        assert!((t.roll.unwrap().u_rad - sigma / 0.4f64.cos()).abs() < 1e-12);
        let s = tilt_seed(&g, &cov);
        let vp = -g;
        let r = vp.x.hypot(vp.z);
        assert!((s.pitch.unwrap().u_rad - sigma / r).abs() < 1e-12);
        // Gradient direction check by central differences.
        let h = 1e-7;
        for ix in 0..3 {
            let mut cov1 = Matrix3::zeros();
            cov1[(ix, ix)] = 1.0;
            let u = tilt_seed(&g, &cov1).pitch.unwrap().u_rad;
            let mut gp = g;
            gp[ix] += h;
            let mut gm = g;
            gm[ix] -= h;
            let fd = (tilt_seed(&gp, &cov).pitch.unwrap().value_rad
                - tilt_seed(&gm, &cov).pitch.unwrap().value_rad)
                / (2.0 * h);
            assert!((fd.abs() - u).abs() < 1e-6, "axis {ix}: fd {fd} vs {u}");
        }
    }

    proptest! {
        #[test]
        fn atan2_forms_invert_the_attitude(pitch in -1.5f64..1.5, roll in -3.1f64..3.1) {
            let t = tilt_atan2(&g_of(pitch, roll), &Matrix3::zeros());
            prop_assert!((t.pitch.unwrap().value_rad - pitch).abs() < 1e-9);
            prop_assert!((t.roll.unwrap().value_rad - roll).abs() < 1e-9);
        }

        #[test]
        fn seed_form_is_90_minus_pitch_and_90_plus_roll(a in -1.5f64..1.5) {
            let p = tilt_seed(&g_of(a, 0.0), &Matrix3::zeros()).pitch.unwrap().value_rad;
            prop_assert!((p - (std::f64::consts::FRAC_PI_2 - a)).abs() < 1e-9);
            let r = tilt_seed(&g_of(0.0, a), &Matrix3::zeros()).roll.unwrap().value_rad;
            prop_assert!((r - (std::f64::consts::FRAC_PI_2 + a)).abs() < 1e-9);
        }

        #[test]
        fn batch_equals_sequential(xs in proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), 1..40)) {
            let pipeline = TiltPipeline {
                normalisation: Normalisation::default(),
                calibration: None,
                alignment: None,
                noise_sd: Vector3::repeat(1e-3),
            };
            let raws: Vec<Vector3<f64>> = xs.iter().map(|&(a, b, c)| Vector3::new(a, b, c)).collect();
            let seq: Vec<Tilt> = raws.iter().map(|r| pipeline.tilt(r, TiltForm::Atan2)).collect();
            let par = pipeline.tilt_batch(&raws, TiltForm::Atan2);
            // Compare bitwise (NaN-safe) through the Debug form.
            prop_assert_eq!(format!("{seq:?}"), format!("{par:?}"));
        }
    }
}
