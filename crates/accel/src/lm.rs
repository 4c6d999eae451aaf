//! Levenberg–Marquardt with analytic Jacobians, each step solved from the SVD of the
//! column-scaled Jacobian (never the normal equations), and the parameter covariance from the
//! same SVD at the solution.

use nalgebra::{DMatrix, DVector};

use crate::error::{AccelError, Result};

/// The outcome of a least-squares fit.
#[derive(Debug, Clone)]
pub(crate) struct Fit {
    /// Parameters at the solution.
    pub params: DVector<f64>,
    /// Residuals at the solution.
    pub residuals: DVector<f64>,
    /// Covariance of the parameters, `s^2 V S^-2 V^T` over the numerically non-zero singular
    /// values, with `s^2 = RSS / (n - rank)`.
    pub covariance: DMatrix<f64>,
    /// Numerical rank of the Jacobian at the solution.
    pub rank: usize,
    /// Ratio of the largest to the smallest singular value of the column-scaled Jacobian.
    pub condition: f64,
    /// Iterations taken.
    pub iterations: usize,
}

/// Singular values below this fraction of the largest are treated as zero when counting the
/// rank and forming the covariance (the column scaling makes 1e-9 a safe gap: identifiable
/// directions here sit at 1e-3 or above, gauge directions at round-off).
const RANK_TOL: f64 = 1e-9;

/// Minimises `|r(p)|^2` from `p0`; `model(p)` returns the residuals and their Jacobian.
///
/// Stops when the relative decrease of the cost over an accepted step is below 1e-15 or the
/// scaled step is below 1e-12 relative to the scaled parameters (both near round-off for
/// residuals of order 1e-4 g), or after `max_iter` iterations.
pub(crate) fn levenberg_marquardt(
    p0: DVector<f64>,
    max_iter: usize,
    model: impl Fn(&DVector<f64>) -> (DVector<f64>, DMatrix<f64>),
) -> Result<Fit> {
    let mut p = p0;
    let (mut r, mut jac) = model(&p);
    let mut cost = r.norm_squared();
    if !cost.is_finite() {
        return Err(AccelError::NoConvergence(
            "the residuals at the starting point are not finite".into(),
        ));
    }
    let mut lambda = 1e-3;
    let mut iterations = 0;
    for _ in 0..max_iter {
        iterations += 1;
        let scale = column_scale(&jac);
        let js = scaled(&jac, &scale);
        let svd = js.svd(true, true);
        let (Some(u), Some(vt)) = (svd.u.as_ref(), svd.v_t.as_ref()) else {
            return Err(AccelError::NoConvergence(
                "SVD of the Jacobian failed".into(),
            ));
        };
        let utr = u.transpose() * &r;
        let mut accepted = false;
        let mut converged = false;
        for _ in 0..30 {
            // Damped step in scaled variables: delta_s = -sum s_i/(s_i^2 + lambda) (u_i.r) v_i.
            let mut coeff = DVector::zeros(svd.singular_values.len());
            for (i, s) in svd.singular_values.iter().enumerate() {
                coeff[i] = -s / (s * s + lambda) * utr[i];
            }
            let step_scaled = vt.transpose() * coeff;
            let step = step_scaled.component_div(&scale);
            let trial = &p + &step;
            let (r_trial, j_trial) = model(&trial);
            let c_trial = r_trial.norm_squared();
            if c_trial.is_finite() && c_trial <= cost {
                let rel_decrease = (cost - c_trial) / cost.max(f64::MIN_POSITIVE);
                let p_scaled_norm = p.component_mul(&scale).norm();
                converged =
                    rel_decrease < 1e-15 || step_scaled.norm() < 1e-12 * (p_scaled_norm + 1e-12);
                p = trial;
                r = r_trial;
                jac = j_trial;
                cost = c_trial;
                lambda = (lambda / 10.0).max(1e-12);
                accepted = true;
                break;
            }
            lambda *= 10.0;
        }
        if !accepted || converged {
            break;
        }
    }
    if p.iter().any(|x| !x.is_finite()) {
        return Err(AccelError::NoConvergence(
            "parameters became non-finite".into(),
        ));
    }
    let (covariance, rank, condition) = covariance_from_jacobian(&jac, cost)?;
    Ok(Fit {
        params: p,
        residuals: r,
        covariance,
        rank,
        condition,
        iterations,
    })
}

/// Column norms of the Jacobian (1 for an all-zero column), used to make the damping and the
/// rank test invariant to the parameters' units.
fn column_scale(jac: &DMatrix<f64>) -> DVector<f64> {
    DVector::from_iterator(
        jac.ncols(),
        jac.column_iter().map(|c| {
            let n = c.norm();
            if n > 0.0 && n.is_finite() { n } else { 1.0 }
        }),
    )
}

fn scaled(jac: &DMatrix<f64>, scale: &DVector<f64>) -> DMatrix<f64> {
    let mut js = jac.clone();
    for (j, mut col) in js.column_iter_mut().enumerate() {
        col /= scale[j];
    }
    js
}

/// Covariance `s^2 (J^T J)^+` from the SVD of the column-scaled Jacobian, its rank and
/// condition number; `s^2 = rss / (n - rank)` (the n - k correction).
pub(crate) fn covariance_from_jacobian(
    jac: &DMatrix<f64>,
    rss: f64,
) -> Result<(DMatrix<f64>, usize, f64)> {
    let k = jac.ncols();
    let n = jac.nrows();
    let scale = column_scale(jac);
    let js = scaled(jac, &scale);
    let svd = js.svd(false, true);
    let Some(vt) = svd.v_t.as_ref() else {
        return Err(AccelError::NoConvergence(
            "SVD of the Jacobian failed".into(),
        ));
    };
    let s = &svd.singular_values;
    let s_max = s.max();
    let s_min = s.min();
    let rank = s.iter().filter(|&&x| x > RANK_TOL * s_max).count();
    let dof = n.saturating_sub(rank);
    let s2 = if dof > 0 { rss / dof as f64 } else { f64::NAN };
    let mut cov = DMatrix::zeros(k, k);
    for (i, &si) in s.iter().enumerate() {
        if si > RANK_TOL * s_max {
            let v = vt.row(i).transpose().component_div(&scale);
            cov += (&v * v.transpose()) * (s2 / (si * si));
        }
    }
    let condition = if s_min > 0.0 {
        s_max / s_min
    } else {
        f64::INFINITY
    };
    Ok((cov, rank, condition))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exponential decay y = a exp(-b x) fitted to exact data recovers (a, b) from a poor start.
    #[test]
    fn recovers_an_exact_nonlinear_model() {
        let xs: Vec<f64> = (0..20).map(|i| i as f64 * 0.25).collect();
        let (a, b) = (2.5, 0.7);
        let ys: Vec<f64> = xs.iter().map(|x| a * (-b * x).exp()).collect();
        let fit = levenberg_marquardt(DVector::from_vec(vec![1.0, 0.1]), 200, |p| {
            let mut r = DVector::zeros(xs.len());
            let mut j = DMatrix::zeros(xs.len(), 2);
            for (i, (&x, &y)) in xs.iter().zip(&ys).enumerate() {
                let e = (-p[1] * x).exp();
                r[i] = p[0] * e - y;
                j[(i, 0)] = e;
                j[(i, 1)] = -p[0] * x * e;
            }
            (r, j)
        })
        .unwrap();
        assert!((fit.params[0] - a).abs() < 1e-10 && (fit.params[1] - b).abs() < 1e-10);
        assert_eq!(fit.rank, 2);
    }

    /// Linear data: the covariance equals s^2 (X^T X)^-1 with s^2 = RSS/(n - 2).
    #[test]
    fn covariance_matches_the_textbook_straight_line() {
        let xs = [0.0, 1.0, 2.0, 3.0, 4.0];
        let ys = [0.1, 0.9, 2.2, 2.8, 4.1];
        let fit = levenberg_marquardt(DVector::from_vec(vec![0.0, 0.0]), 50, |p| {
            let r = DVector::from_iterator(5, xs.iter().zip(&ys).map(|(x, y)| p[0] + p[1] * x - y));
            let j = DMatrix::from_fn(5, 2, |i, c| if c == 0 { 1.0 } else { xs[i] });
            (r, j)
        })
        .unwrap();
        let rss = fit.residuals.norm_squared();
        let sxx: f64 = xs.iter().map(|x| (x - 2.0f64).powi(2)).sum();
        let var_slope = rss / 3.0 / sxx;
        assert!((fit.covariance[(1, 1)] - var_slope).abs() < 1e-12 * var_slope.max(1.0));
        assert!((fit.params[1] - 0.99).abs() < 1e-10);
    }
}
