//! The 1-D pinhole model of one raster: `p(d) = (a d + b) / (c d + 1)` with optional radial
//! distortion terms, `u = p + S * sum_j k_j rho^(2j+1)`, `rho = (p - u0) / S`.
//!
//! Why this form: the laser-plane points on one image row lie on a line, and a pinhole camera
//! maps a line to an image line by a 1-D projective transform; the block's position `d` moves
//! the point along that line linearly, so the ideal pixel is exactly `(a d + b)/(c d + 1)`. Lens
//! distortion bends it: on the row through the principal point, Brown–Conrady radial distortion
//! is the odd series `x (1 + k1 x^2 + k2 x^4)` in the normalised coordinate `x = (p - cx)/f`. In
//! 1-D the principal point and focal length are not identifiable, so `u0` and `S` are fixed: the
//! image centre and the image width when the image size is known (then `rho` is about `x` and
//! `k_j` about Brown's `k_j`), otherwise the middle and half-span of the calibration pixels.
//! `N` terms use the powers 3, 5, ..., 2N+1.
//!
//! The fit minimises distance residuals `d_i - D(u_i)` (the same error the polynomial models
//! minimise, so models compare on one scale), where `D` inverts the forward map: exactly,
//! `D = (u - b)/(a - c u)`, for the pure model, by Newton otherwise. Its analytic Jacobian comes
//! from the implicit-function theorem, `dD/dθ = -(∂u/∂θ) / (∂u/∂d)`.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::JigError;
use laserprof_stats::nls::{Evaluation, NlsOptions, NlsSolution, levenberg_marquardt};

/// Parameters of a fitted 1-D pinhole model (see the module doc for the formula).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pinhole1d {
    /// Numerator slope `a` (pixels per distance unit).
    pub a: f64,
    /// Numerator offset `b` (pixels).
    pub b: f64,
    /// Denominator coefficient `c` (per distance unit).
    pub c: f64,
    /// Distortion coefficients `k_1..k_N` (powers 3, 5, ..., 2N+1 of `rho`).
    pub distortion: Vec<f64>,
    /// The fixed centre `u0` of the distortion terms (pixels).
    pub pixel_centre: f64,
    /// The fixed scale `S` of the distortion terms (pixels).
    pub pixel_scale: f64,
}

impl Pinhole1d {
    /// Number of parameters: `a, b, c` and the distortion terms.
    pub fn n_params(&self) -> usize {
        3 + self.distortion.len()
    }

    /// Parameter names in vector order.
    pub fn parameter_names(&self) -> Vec<String> {
        let mut names = vec!["a".to_string(), "b".to_string(), "c".to_string()];
        names.extend((0..self.distortion.len()).map(|j| format!("k{}", j + 1)));
        names
    }

    /// Parameters in vector order.
    pub fn parameters(&self) -> Vec<f64> {
        let mut p = vec![self.a, self.b, self.c];
        p.extend(&self.distortion);
        p
    }

    fn with_parameters(&self, p: &[f64]) -> Self {
        Self {
            a: p[0],
            b: p[1],
            c: p[2],
            distortion: p[3..].to_vec(),
            pixel_centre: self.pixel_centre,
            pixel_scale: self.pixel_scale,
        }
    }

    /// Forward map distance -> pixel with `du/dd` and `du/dθ`.
    fn forward(&self, d: f64) -> (f64, f64, Vec<f64>) {
        let den = self.c * d + 1.0;
        let p = (self.a * d + self.b) / den;
        let dp_dd = (self.a - self.b * self.c) / (den * den);
        let rho = (p - self.pixel_centre) / self.pixel_scale;
        let mut u = p;
        // m = du/dp
        let mut m = 1.0;
        let mut grad_k = Vec::with_capacity(self.distortion.len());
        let rho2 = rho * rho;
        let mut rho_even = 1.0; // rho^(2j) for j = 1..
        for (j, k) in self.distortion.iter().enumerate() {
            let power = 2 * j + 3;
            rho_even *= rho2; // now rho^(power - 1)
            let rho_pow = rho_even * rho;
            u += self.pixel_scale * k * rho_pow;
            m += k * power as f64 * rho_even;
            grad_k.push(self.pixel_scale * rho_pow);
        }
        let mut grad = vec![m * d / den, m / den, -m * p * d / den];
        grad.extend(grad_k);
        (u, m * dp_dd, grad)
    }

    /// The pixel at which a point at `distance` is seen.
    pub fn pixel_at(&self, distance: f64) -> f64 {
        self.forward(distance).0
    }

    /// The distance seen at `pixel` and its gradient with respect to the parameters.
    ///
    /// # Errors
    /// [`JigError::Pixel`] when the map has no inverse at this pixel (`a = c u` for the pure
    /// model, or Newton does not converge with distortion terms).
    pub fn distance_and_gradient(&self, pixel: f64) -> Result<(f64, Vec<f64>), JigError> {
        let no_inverse = |why: &str| JigError::Pixel {
            pixel,
            message: format!("the pinhole1d model has no inverse here: {why}"),
        };
        // Start from the pure model's exact inverse, after removing the distortion at `pixel`.
        let rho = (pixel - self.pixel_centre) / self.pixel_scale;
        let mut ideal = pixel;
        let mut rho_pow = rho;
        for k in &self.distortion {
            rho_pow *= rho * rho;
            ideal -= self.pixel_scale * k * rho_pow;
        }
        let den = self.a - self.c * ideal;
        if den.abs() < 1e-300 {
            return Err(no_inverse("a - c u = 0"));
        }
        let mut d = (ideal - self.b) / den;
        if !self.distortion.is_empty() {
            let mut done = false;
            for _ in 0..50 {
                let (u, du_dd, _) = self.forward(d);
                if du_dd == 0.0 || !du_dd.is_finite() {
                    return Err(no_inverse("du/dd = 0"));
                }
                let step = (u - pixel) / du_dd;
                d -= step;
                if step.abs() <= 1e-15 * d.abs().max(1.0) {
                    done = true;
                    break;
                }
            }
            if !done {
                return Err(no_inverse("Newton did not converge"));
            }
        }
        if !d.is_finite() {
            return Err(no_inverse("not finite"));
        }
        let (_, du_dd, du_dp) = self.forward(d);
        if du_dd == 0.0 {
            return Err(no_inverse("du/dd = 0"));
        }
        Ok((d, du_dp.iter().map(|g| -g / du_dd).collect()))
    }

    /// Fits the model with `n_terms` distortion terms to `(pixel, distance)` points: a closed-form
    /// start by linear least squares on `u (c d + 1) = a d + b` (SVD), then Levenberg–Marquardt on
    /// the distance residuals, adding the distortion terms from zero. `centre_scale` fixes
    /// `(u0, S)`; `None` takes the middle and half-span of the pixels.
    ///
    /// # Errors
    /// [`JigError::TooFewPoints`] below `n_params + 1` points; [`JigError::Fit`] when the data do
    /// not determine the parameters.
    pub(crate) fn fit(
        pixels: &[f64],
        distances: &[f64],
        n_terms: usize,
        centre_scale: Option<(f64, f64)>,
    ) -> Result<(Self, NlsSolution), JigError> {
        let name = format!("pinhole1d:{n_terms}");
        let n = pixels.len();
        if n < 3 + n_terms + 1 {
            return Err(JigError::TooFewPoints {
                model: name,
                needed: 3 + n_terms + 1,
                got: n,
            });
        }
        // Closed-form start: [d, 1, -u d] . [a, b, c] = u.
        let mut m = DMatrix::<f64>::zeros(n, 3);
        let mut rhs = DVector::<f64>::zeros(n);
        for (i, (&u, &d)) in pixels.iter().zip(distances).enumerate() {
            m[(i, 0)] = d;
            m[(i, 1)] = 1.0;
            m[(i, 2)] = -u * d;
            rhs[i] = u;
        }
        let start = m
            .svd(true, true)
            .solve(&rhs, 1e-14)
            .map_err(|e| JigError::Fit {
                model: name.clone(),
                message: e.to_string(),
            })?;
        let (lo, hi) = pixels
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &u| {
                (l.min(u), h.max(u))
            });
        let base = Self {
            a: start[0],
            b: start[1],
            c: start[2],
            distortion: vec![0.0; n_terms],
            pixel_centre: centre_scale.map_or(0.5 * (lo + hi), |c| c.0),
            pixel_scale: centre_scale.map_or((0.5 * (hi - lo)).max(1.0), |c| c.1.max(1.0)),
        };
        let eval = |p: &[f64]| -> Result<Evaluation, JigError> {
            let model = base.with_parameters(p);
            let k = p.len();
            let mut e = Evaluation::zeros(n, k);
            for (i, (&u, &d)) in pixels.iter().zip(distances).enumerate() {
                let (dhat, grad) = model.distance_and_gradient(u)?;
                e.residuals[i] = d - dhat;
                for (c, g) in grad.iter().enumerate() {
                    e.jacobian[i * k + c] = -g;
                }
            }
            Ok(e)
        };
        // laserprof-stats' LM with its documented defaults (cost 1e-15, step 1e-12 relative:
        // noise-free data must come back to about machine precision), 500 iterations because
        // the distortion terms and `c` are strongly correlated and LM crawls along that valley.
        let options = NlsOptions {
            max_iterations: 500,
            ..NlsOptions::default()
        };
        let sol = levenberg_marquardt(&base.parameters(), &options, eval)?;
        if !sol.converged() {
            return Err(JigError::Fit {
                model: name,
                message: format!("no convergence in {} iterations", sol.iterations),
            });
        }
        if sol.rank() < sol.params.len() {
            return Err(JigError::Fit {
                model: name,
                message: format!(
                    "the parameters are not identifiable from these points (rank {} of {}, condition {:.1e})",
                    sol.rank(),
                    sol.params.len(),
                    sol.condition()
                ),
            });
        }
        Ok((base.with_parameters(&sol.params), sol))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth() -> Pinhole1d {
        Pinhole1d {
            a: 100.0,
            b: -150.0,
            c: -0.03,
            distortion: vec![],
            pixel_centre: 500.0,
            pixel_scale: 300.0,
        }
    }

    #[test]
    fn exact_data_is_recovered_to_round_off() {
        let t = truth();
        let ds: Vec<f64> = (0..12).map(|i| 4.5 + 0.25 * f64::from(i)).collect();
        let us: Vec<f64> = ds.iter().map(|&d| t.pixel_at(d)).collect();
        let (fit, sol) = Pinhole1d::fit(&us, &ds, 0, None).unwrap();
        assert!(sol.residuals.iter().all(|r| r.abs() < 1e-12));
        for u in [us[0] - 50.0, us[5], us[11] + 50.0] {
            let (d_fit, _) = fit.distance_and_gradient(u).unwrap();
            let (d_true, _) = t.distance_and_gradient(u).unwrap();
            assert!((d_fit - d_true).abs() < 1e-11, "{d_fit} {d_true}");
        }
    }

    #[test]
    fn distortion_terms_invert_and_their_gradient_is_right() {
        let mut t = truth();
        t.distortion = vec![-0.08, 0.02];
        for d in [4.5, 6.0, 7.3] {
            let u = t.pixel_at(d);
            let (back, grad) = t.distance_and_gradient(u).unwrap();
            assert!((back - d).abs() < 1e-12);
            // Finite-difference check of dD/dθ.
            let p = t.parameters();
            for c in 0..p.len() {
                let h = 1e-6 * p[c].abs().max(1.0);
                let mut hi = p.clone();
                hi[c] += h;
                let mut lo = p.clone();
                lo[c] -= h;
                let dh = t.with_parameters(&hi).distance_and_gradient(u).unwrap().0;
                let dl = t.with_parameters(&lo).distance_and_gradient(u).unwrap().0;
                let fd = (dh - dl) / (2.0 * h);
                assert!(
                    (fd - grad[c]).abs() < 1e-5 * fd.abs().max(1e-6),
                    "{c}: {fd} {}",
                    grad[c]
                );
            }
        }
        let ds: Vec<f64> = (0..20).map(|i| 4.5 + 0.15 * f64::from(i)).collect();
        let us: Vec<f64> = ds.iter().map(|&d| t.pixel_at(d)).collect();
        // With the truth's centre and scale the fit is in the model family: exact recovery.
        let (fit, _) = Pinhole1d::fit(&us, &ds, 2, Some((500.0, 300.0))).unwrap();
        for (got, want) in fit.parameters().iter().zip(t.parameters()) {
            assert!(
                (got - want).abs() < 1e-7 * want.abs().max(1.0),
                "{got} {want}"
            );
        }
    }

    #[test]
    fn too_few_points_is_an_error() {
        let err = Pinhole1d::fit(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0], 0, None).unwrap_err();
        assert!(matches!(
            err,
            JigError::TooFewPoints {
                needed: 4,
                got: 3,
                ..
            }
        ));
    }
}
