//! Levenberg–Marquardt for the small nonlinear least-squares problems of this crate, and the
//! parameter covariance from the Jacobian — both by SVD of the column-scaled Jacobian, never
//! the normal equations.

use nalgebra::{DMatrix, DVector};

use crate::JigError;

/// The converged state of a least-squares fit.
#[derive(Debug, Clone)]
pub(crate) struct LmSolution {
    /// The parameters.
    pub params: Vec<f64>,
    /// Residuals at the solution.
    pub residuals: Vec<f64>,
    /// Jacobian of the residuals at the solution (rows: points, columns: parameters).
    pub jacobian: DMatrix<f64>,
}

/// Residuals and their Jacobian at a parameter vector.
pub(crate) type Evaluation = (DVector<f64>, DMatrix<f64>);

/// Minimises `sum r_i(p)^2` from `start`.
///
/// Each step solves the damped, column-scaled system `[J D^-1; sqrt(lambda) I] z = [-r; 0]` by
/// SVD (Marquardt's scaling: `D` holds the column norms of `J`). It stops when the cost falls by
/// less than 1e-13 relatively, or the step is below 1e-12 of the parameters' size: noise-free
/// data must be recovered to about machine precision (1e-9 in on a 7 in range needs ~1e-10
/// relative). At most 500 iterations.
pub(crate) fn levenberg_marquardt(
    model: &str,
    start: &[f64],
    eval: impl Fn(&[f64]) -> Result<Evaluation, JigError>,
) -> Result<LmSolution, JigError> {
    let fit_error = |message: String| JigError::Fit {
        model: model.to_string(),
        message,
    };
    let mut p = start.to_vec();
    let (mut r, mut j) = eval(&p)?;
    let mut cost = r.norm_squared();
    let mut lambda: f64 = 1e-3;
    let k = p.len();
    for _ in 0..500 {
        let scale: Vec<f64> = (0..k)
            .map(|c| {
                let n = j.column(c).norm();
                if n > 0.0 { n } else { 1.0 }
            })
            .collect();
        let n = r.len();
        let mut improved = false;
        let mut converged = false;
        for _ in 0..30 {
            let mut a = DMatrix::<f64>::zeros(n + k, k);
            let mut b = DVector::<f64>::zeros(n + k);
            for row in 0..n {
                for c in 0..k {
                    a[(row, c)] = j[(row, c)] / scale[c];
                }
                b[row] = -r[row];
            }
            for c in 0..k {
                a[(n + c, c)] = lambda.sqrt();
            }
            let z = a
                .svd(true, true)
                .solve(&b, 1e-14)
                .map_err(|e| fit_error(e.to_string()))?;
            let step: Vec<f64> = (0..k).map(|c| z[c] / scale[c]).collect();
            let trial: Vec<f64> = p.iter().zip(&step).map(|(a, b)| a + b).collect();
            let Ok((rt, jt)) = eval(&trial) else {
                lambda *= 10.0;
                continue;
            };
            let trial_cost = rt.norm_squared();
            if trial_cost.is_finite() && trial_cost <= cost {
                let step_size = step
                    .iter()
                    .zip(&p)
                    .map(|(s, v)| s.abs() / v.abs().max(1e-3))
                    .fold(0.0, f64::max);
                let gain = cost - trial_cost;
                converged = gain <= 1e-13 * cost.max(1e-300) || step_size < 1e-12;
                p = trial;
                r = rt;
                j = jt;
                cost = trial_cost;
                lambda = (lambda / 10.0).max(1e-12);
                improved = true;
                break;
            }
            lambda *= 10.0;
        }
        if !improved || converged {
            // No damping gives a decrease: the cost is at its floor (round-off) — a minimum.
            return Ok(LmSolution {
                params: p,
                residuals: r.iter().copied().collect(),
                jacobian: j,
            });
        }
    }
    Err(fit_error("no convergence in 500 iterations".into()))
}

/// `(J^T J)^-1` by SVD of the column-scaled Jacobian.
///
/// # Errors
/// [`JigError::Fit`] when the scaled Jacobian's condition number exceeds 1e12: the parameters
/// are not identifiable from the data (for example more distortion terms than the data bear).
pub(crate) fn inverse_gram(model: &str, j: &DMatrix<f64>) -> Result<DMatrix<f64>, JigError> {
    let k = j.ncols();
    let scale: Vec<f64> = (0..k)
        .map(|c| {
            let n = j.column(c).norm();
            if n > 0.0 { n } else { 1.0 }
        })
        .collect();
    let mut js = j.clone();
    for c in 0..k {
        for r in 0..js.nrows() {
            js[(r, c)] /= scale[c];
        }
    }
    let svd = js.svd(false, true);
    let vt = svd.v_t.as_ref().ok_or_else(|| JigError::Fit {
        model: model.to_string(),
        message: "SVD failed".into(),
    })?;
    let s = &svd.singular_values;
    let smax = s.max();
    let smin = s.min();
    if smin.is_nan() || smin <= smax * 1e-12 {
        return Err(JigError::Fit {
            model: model.to_string(),
            message: format!(
                "the parameters are not identifiable from these points (scaled condition number {:.1e})",
                smax / smin
            ),
        });
    }
    let mut cov = DMatrix::<f64>::zeros(k, k);
    for a in 0..k {
        for b in 0..k {
            let mut sum = 0.0;
            for (i, sv) in s.iter().enumerate() {
                sum += vt[(i, a)] * vt[(i, b)] / (sv * sv);
            }
            cov[(a, b)] = sum / (scale[a] * scale[b]);
        }
    }
    Ok(cov)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_an_exponential_exactly() {
        // y = 2 exp(-0.7 x) + 0.5
        let xs: Vec<f64> = (0..20).map(|i| f64::from(i) * 0.3).collect();
        let ys: Vec<f64> = xs.iter().map(|x| 2.0 * (-0.7 * x).exp() + 0.5).collect();
        let sol = levenberg_marquardt("exp", &[1.0, -0.1, 0.0], |p| {
            let mut r = DVector::zeros(xs.len());
            let mut j = DMatrix::zeros(xs.len(), 3);
            for (i, (&x, &y)) in xs.iter().zip(&ys).enumerate() {
                let e = (p[1] * x).exp();
                r[i] = p[0] * e + p[2] - y;
                j[(i, 0)] = e;
                j[(i, 1)] = p[0] * x * e;
                j[(i, 2)] = 1.0;
            }
            Ok((r, j))
        })
        .unwrap();
        assert!((sol.params[0] - 2.0).abs() < 1e-10);
        assert!((sol.params[1] + 0.7).abs() < 1e-10);
        assert!((sol.params[2] - 0.5).abs() < 1e-10);
        let cov = inverse_gram("exp", &sol.jacobian).unwrap();
        assert!(cov[(0, 0)] > 0.0 && cov[(1, 1)] > 0.0);
    }

    #[test]
    fn unidentifiable_parameters_are_an_error() {
        let j = DMatrix::from_row_slice(3, 2, &[1.0, 2.0, 2.0, 4.0, 3.0, 6.0]);
        assert!(inverse_gram("dup", &j).is_err());
    }
}
