//! Least-squares fit of a pixel-integrated Gaussian stripe profile (the `gauss-fit` method).
//!
//! Model of sample `i` (pixel `i` covers `[i - 0.5, i + 0.5]`):
//! `m(i) = b + h G(i)`, `G(i) = ∫ exp(-(x - x0)^2 / (2 s^2)) dx` over the pixel
//! `= s sqrt(pi/2) [erf(z+ / sqrt 2) - erf(z- / sqrt 2)]`, `z± = (i ± 0.5 - x0) / s`.
//! Parameters `(b, h, x0, s)`: background, peak height of the continuous beam, centre, width.
//! Levenberg–Marquardt with the analytic Jacobian; each step solves the damped problem
//! `[J; sqrt(lambda) D] delta = [-r; 0]` by QR (never the normal equations), `D` the running
//! maximum of the column norms of `J` (Moré's scaling).
//!
//! # Why not `laserprof_stats::nls`
//!
//! The workspace's general solver fits the same model from the same start to the same minimum
//! (within 1e-6 px), but this one runs once per candidate peak on every analysed row of every
//! image, and the general solver costs about twice as much per row: it takes the Jacobian as a
//! row-major `Vec` per evaluation, solves by an SVD (to serve every damping at a point), and
//! ends with the SVD-based covariance that a peak location does not need. Measured by
//! `cargo bench -p laserprof-peak --bench gauss_fit` (64 noisy rows, sigma 2 px, the same window
//! and start for both): 99 us per row here against 189 us with `nls` (x1.9). The bias and
//! accuracy tables of `gauss-fit` were also made with this exact numerical path.

use nalgebra::{DMatrix, DVector};
use statrs::function::erf::erf;

use crate::Peak;

/// Iterations before giving up; noise-free data converges in well under 20.
const MAX_ITERATIONS: usize = 60;
/// Convergence: the step in `x0` and `s` is below this many pixels. 1e-10 px is far below any
/// bias that matters (0.01 px) and far above the rounding noise of the cost.
const STEP_TOLERANCE: f64 = 1e-10;
/// Fewest unclipped samples for a fit of 4 parameters with 2 degrees of freedom left.
const MIN_SAMPLES: usize = 6;

/// Value of the beam integrated over pixel `i` and its derivatives in `x0` and `s`
/// (per unit height).
fn pixel_integral(i: f64, x0: f64, s: f64) -> (f64, f64, f64) {
    let zp = (i + 0.5 - x0) / s;
    let zm = (i - 0.5 - x0) / s;
    let g = s
        * (std::f64::consts::PI / 2.0).sqrt()
        * (erf(zp / std::f64::consts::SQRT_2) - erf(zm / std::f64::consts::SQRT_2));
    let ep = (-0.5 * zp * zp).exp();
    let em = (-0.5 * zm * zm).exp();
    let d_x0 = em - ep;
    let d_s = zm * em - zp * ep + g / s;
    (g, d_x0, d_s)
}

/// Fits the model around candidate maximum `c`, leaving out samples at or above
/// `saturation`. `None` when there are too few samples or the fit fails to converge to a
/// peak inside its window.
pub(crate) fn gauss_fit_at(y: &[f64], c: usize, saturation: Option<f64>) -> Option<Peak> {
    let n = y.len();
    // Initial width from the half-maximum crossings around the candidate.
    let reach = 64.min(n);
    let lo = c.saturating_sub(reach);
    let hi = (c + reach).min(n - 1);
    let floor = y[lo..=hi].iter().copied().fold(f64::INFINITY, f64::min);
    let top = y[c];
    let half = 0.5 * (top + floor);
    let mut left = c;
    while left > lo && y[left - 1] > half {
        left -= 1;
    }
    let mut right = c;
    while right < hi && y[right + 1] > half {
        right += 1;
    }
    let s0 = ((right - left + 1) as f64 / 2.3548).clamp(0.5, 30.0);
    let half_window = (4.0 * s0).ceil() as usize + 1;
    let start = c.saturating_sub(half_window);
    let end = (c + half_window).min(n - 1);
    let clipped = |v: f64| saturation.is_some_and(|level| v >= level);
    let xs: Vec<f64> = (start..=end)
        .filter(|&i| !clipped(y[i]))
        .map(|i| i as f64)
        .collect();
    if xs.len() < MIN_SAMPLES {
        return None;
    }
    let ys: Vec<f64> = xs.iter().map(|&x| y[x as usize]).collect();
    let b0 = ys.iter().copied().fold(f64::INFINITY, f64::min);
    let x0_init = 0.5 * (left + right) as f64;
    let h0 = (top - b0).max(f64::MIN_POSITIVE);
    let p = levenberg_marquardt(&xs, &ys, [b0, h0, x0_init, s0])?;
    let [b, h, x0, s] = p;
    if !(h > 0.0 && s > 0.0 && x0 >= start as f64 - 0.5 && x0 <= end as f64 + 0.5) {
        return None;
    }
    Some(Peak {
        location: x0,
        amplitude: b + h,
        second_derivative: -h / (s * s),
    })
}

/// Residuals `m - y` and the Jacobian at `p`.
fn residuals(
    xs: &[f64],
    ys: &[f64],
    p: &[f64; 4],
    jacobian: Option<&mut DMatrix<f64>>,
) -> DVector<f64> {
    let [b, h, x0, s] = *p;
    let mut r = DVector::zeros(xs.len());
    match jacobian {
        Some(j) => {
            for (k, (&x, &y)) in xs.iter().zip(ys).enumerate() {
                let (g, d_x0, d_s) = pixel_integral(x, x0, s);
                r[k] = b + h * g - y;
                j[(k, 0)] = 1.0;
                j[(k, 1)] = g;
                j[(k, 2)] = h * d_x0;
                j[(k, 3)] = h * d_s;
            }
        }
        None => {
            for (k, (&x, &y)) in xs.iter().zip(ys).enumerate() {
                r[k] = b + h * pixel_integral(x, x0, s).0 - y;
            }
        }
    }
    r
}

fn levenberg_marquardt(xs: &[f64], ys: &[f64], mut p: [f64; 4]) -> Option<[f64; 4]> {
    let m = xs.len();
    let mut jac = DMatrix::zeros(m, 4);
    let mut r = residuals(xs, ys, &p, Some(&mut jac));
    let mut cost = r.norm_squared();
    let mut lambda: f64 = 1e-3;
    let mut scale = [0.0f64; 4];
    for _ in 0..MAX_ITERATIONS {
        for (col, d) in scale.iter_mut().enumerate() {
            *d = d.max(jac.column(col).norm());
        }
        if scale.contains(&0.0) {
            return None;
        }
        let mut improved = false;
        // Raise the damping until a step lowers the cost (or the step becomes negligible).
        for _ in 0..30 {
            let mut a = DMatrix::zeros(m + 4, 4);
            a.view_mut((0, 0), (m, 4)).copy_from(&jac);
            for col in 0..4 {
                a[(m + col, col)] = lambda.sqrt() * scale[col];
            }
            let mut rhs = DVector::zeros(m + 4);
            rhs.rows_mut(0, m).copy_from(&(-&r));
            let qr = a.qr();
            let qtb = qr.q().transpose() * rhs;
            let delta = qr.r().solve_upper_triangular(&qtb)?;
            let trial = [
                p[0] + delta[0],
                p[1] + delta[1],
                p[2] + delta[2],
                p[3] + delta[3],
            ];
            let small_step = delta[2].abs() < STEP_TOLERANCE && delta[3].abs() < STEP_TOLERANCE;
            if trial[3] > 0.0 {
                let trial_r = residuals(xs, ys, &trial, None);
                let trial_cost = trial_r.norm_squared();
                if trial_cost <= cost {
                    p = trial;
                    r = residuals(xs, ys, &p, Some(&mut jac));
                    cost = trial_cost;
                    lambda = (lambda / 3.0).max(1e-12);
                    improved = true;
                    if small_step {
                        return Some(p);
                    }
                    break;
                }
            }
            if small_step {
                // No step of negligible size lowers the cost: at the minimum.
                return Some(p);
            }
            lambda *= 4.0;
        }
        if !improved {
            return Some(p);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn integrated(n: usize, x0: f64, s: f64, h: f64, b: f64) -> Vec<f64> {
        (0..n)
            .map(|i| b + h * pixel_integral(i as f64, x0, s).0)
            .collect()
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        for (x0, s) in [(3.3, 1.2), (2.0, 2.5), (4.9, 0.7)] {
            for i in 0..8 {
                let i = i as f64;
                let (_, d_x0, d_s) = pixel_integral(i, x0, s);
                let e = 1e-6;
                let fd_x0 =
                    (pixel_integral(i, x0 + e, s).0 - pixel_integral(i, x0 - e, s).0) / (2.0 * e);
                let fd_s =
                    (pixel_integral(i, x0, s + e).0 - pixel_integral(i, x0, s - e).0) / (2.0 * e);
                assert!((d_x0 - fd_x0).abs() < 1e-7, "{d_x0} {fd_x0}");
                assert!((d_s - fd_s).abs() < 1e-7, "{d_s} {fd_s}");
            }
        }
    }

    #[test]
    fn fit_is_exact_on_integrated_gaussians() {
        for s in [0.8, 1.0, 2.0, 3.0] {
            for x0 in [20.0, 20.13, 20.5, 20.77] {
                let y = integrated(41, x0, s, 150.0, 12.0);
                let c = (0..41).max_by(|&a, &b| y[a].total_cmp(&y[b])).unwrap();
                let p = gauss_fit_at(&y, c, None).unwrap();
                assert!(
                    (p.location - x0).abs() < 1e-8,
                    "s {s} x0 {x0}: {}",
                    p.location
                );
                assert!((p.amplitude - 162.0).abs() < 1e-6);
                assert!((p.second_derivative + 150.0 / (s * s)).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn fit_is_exact_on_clipped_stripes() {
        for x0 in [20.0, 20.31, 20.5] {
            let y: Vec<f64> = integrated(41, x0, 2.5, 600.0, 5.0)
                .into_iter()
                .map(|v| v.min(255.0))
                .collect();
            assert!(y.iter().filter(|v| **v == 255.0).count() >= 3);
            let c = (0..41).max_by(|&a, &b| y[a].total_cmp(&y[b])).unwrap();
            let p = gauss_fit_at(&y, c, Some(255.0)).unwrap();
            assert!((p.location - x0).abs() < 1e-8, "x0 {x0}: {}", p.location);
        }
    }
}
