//! Model selection across polynomial degrees: leave-one-out (PRESS) RMSE, AIC and BIC.
//!
//! # Method
//! One unpivoted Householder QR of the highest-degree working design `W = [1, t, ..., t^D]`
//! (`t` the centred, scaled x of [`crate::lsq`]) serves every degree: the leading `k` columns
//! of `Q` span the degree-`(k - 1)` model's columns, so its residuals are
//! `y - Q_k Q_k^T y` and its leverages are the row sums of squares of `Q_k` (PRESS without
//! refits). Column pivoting would reorder the columns and break this nesting, so none is
//! used; instead a degree whose residuals may be off by more than about 1e-11 (estimated from
//! the spread of `R`'s diagonal and `|y| / |r|`: ill-conditioned or near-exact fits), or whose
//! data are near the ends of the `f64` range, is fitted on its own by [`fit_polynomial`],
//! exactly as before. Time and memory are
//! `O(n D)` for all degrees together.

use faer::Mat;
use rayon::prelude::*;
use serde::Serialize;

use crate::StatsError;
use crate::json;
use crate::lsq::{
    Basis, Working, adjusted_r_squared, fit_polynomial, gaussian_log_likelihood,
    information_criteria, press_term_sum, total_sum_of_squares,
};

/// Largest estimated relative error of a degree's residuals, `eps * cond * |y| / |r|` (cond
/// estimated by the spread of the diagonal of `R`), for which the degree is taken from the
/// shared factorisation; above it (ill-conditioned or near-exact fits) it is fitted on its
/// own. On the tests the estimate exceeds the actual error about a thousandfold, so this
/// keeps the shared results within 1e-14 of the refined ones.
const NESTED_ERROR_ESTIMATE: f64 = 1e-11;
/// Data magnitudes (|x| and |y|) within which the shared factorisation is used.
const NESTED_RANGE: std::ops::RangeInclusive<f64> = 1e-100..=1e100;

/// One degree's fit statistics, or why it could not be fitted.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DegreeRow {
    /// Polynomial degree.
    pub degree: usize,
    /// Number of coefficients.
    pub parameters: usize,
    /// Residual standard deviation.
    #[serde(serialize_with = "json::num")]
    pub residual_sd: f64,
    /// `R^2`.
    #[serde(serialize_with = "json::num")]
    pub r_squared: f64,
    /// Adjusted `R^2`.
    #[serde(serialize_with = "json::num")]
    pub adj_r_squared: f64,
    /// Leave-one-out (PRESS) RMSE.
    #[serde(serialize_with = "json::num")]
    pub loo_rmse: f64,
    /// Akaike information criterion.
    #[serde(serialize_with = "json::num")]
    pub aic: f64,
    /// Bayesian information criterion.
    #[serde(serialize_with = "json::num")]
    pub bic: f64,
    /// Why the degree could not be fitted (the numbers are then NaN).
    pub error: Option<String>,
}

/// The model-selection table and the degree each criterion prefers.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DegreeSelection {
    /// One row per degree, lowest first.
    pub rows: Vec<DegreeRow>,
    /// Degree with the smallest leave-one-out RMSE.
    pub best_loo: Option<usize>,
    /// Degree with the smallest AIC.
    pub best_aic: Option<usize>,
    /// Degree with the smallest BIC.
    pub best_bic: Option<usize>,
}

fn row(x: &[f64], y: &[f64], degree: usize, intercept: bool) -> DegreeRow {
    let parameters = degree + usize::from(intercept);
    match fit_polynomial(x, y, degree, intercept) {
        Ok(fit) => DegreeRow {
            degree,
            parameters,
            residual_sd: fit.residual_sd(),
            r_squared: fit.r_squared(),
            adj_r_squared: fit.adj_r_squared(),
            loo_rmse: fit.loo_rmse(),
            aic: fit.aic(),
            bic: fit.bic(),
            error: None,
        },
        Err(e) => DegreeRow {
            degree,
            parameters,
            residual_sd: f64::NAN,
            r_squared: f64::NAN,
            adj_r_squared: f64::NAN,
            loo_rmse: f64::NAN,
            aic: f64::NAN,
            bic: f64::NAN,
            error: Some(e.to_string()),
        },
    }
}

fn best(rows: &[DegreeRow], key: impl Fn(&DegreeRow) -> f64) -> Option<usize> {
    rows.iter()
        .filter(|r| r.error.is_none() && !key(r).is_nan())
        .min_by(|a, b| key(a).total_cmp(&key(b)))
        .map(|r| r.degree)
}

fn assemble(rows: Vec<DegreeRow>) -> DegreeSelection {
    DegreeSelection {
        best_loo: best(&rows, |r| r.loo_rmse),
        best_aic: best(&rows, |r| r.aic),
        best_bic: best(&rows, |r| r.bic),
        rows,
    }
}

fn check(x: &[f64], y: &[f64], max_degree: usize, intercept: bool) -> Result<usize, StatsError> {
    if x.len() != y.len() {
        return Err(StatsError::LengthMismatch {
            what: "x (one value per y)".into(),
            expected: y.len(),
            got: x.len(),
        });
    }
    if max_degree == 0 && !intercept {
        return Err(StatsError::InvalidArgument(
            "the highest degree must be at least 1 without an intercept".into(),
        ));
    }
    Ok(usize::from(!intercept))
}

/// The rows of every degree from the shared QR; `None` for a degree that must be fitted on
/// its own (see the module documentation).
fn nested_rows(
    x: &[f64],
    y: &[f64],
    lowest: usize,
    max_degree: usize,
    intercept: bool,
) -> Vec<Option<DegreeRow>> {
    let n = y.len();
    let columns = max_degree + 1;
    let none = || vec![None; max_degree + 1 - lowest];
    let in_range = |v: &f64| *v == 0.0 || NESTED_RANGE.contains(&v.abs());
    if n <= columns || !x.iter().chain(y).all(in_range) {
        return none();
    }
    // Powers in increasing order (from t^0 with an intercept, from t^1 without): the leading
    // columns are the lower degrees.
    let basis = Basis::Polynomial {
        degree: max_degree,
        intercept,
    };
    let working = Working::new(&basis, x, n);
    let p_max = basis.parameter_count();
    let mut w = Mat::<f64>::zeros(n, p_max);
    for (i, &xi) in x.iter().enumerate() {
        for (k, v) in working.row(&basis, &[xi]).into_iter().enumerate() {
            w[(i, k)] = v;
        }
    }
    let (q, pivots) = {
        let qr = w.qr();
        let r = qr.thin_R();
        let pivots: Vec<f64> = (0..p_max).map(|k| r[(k, k)].abs()).collect();
        (qr.compute_thin_Q(), pivots)
    };
    drop(w);
    let ss_total = total_sum_of_squares(y, intercept);
    let y_norm = y.iter().map(|v| v * v).sum::<f64>().sqrt();
    let mut residuals = y.to_vec();
    let mut leverage = vec![0.0; n];
    let mut largest_pivot = 0.0f64;
    let mut smallest_pivot = f64::INFINITY;
    let mut rows = Vec::with_capacity(max_degree + 1 - lowest);
    for (k, &pivot) in pivots.iter().enumerate() {
        // Take column k of Q out of the residual (projecting the residual, not y, as modified
        // Gram-Schmidt does): the residual of the first k + 1 columns.
        let column = q.col(k);
        let coefficient: f64 = (0..n).map(|i| column[i] * residuals[i]).sum();
        for i in 0..n {
            residuals[i] -= column[i] * coefficient;
            leverage[i] += column[i] * column[i];
        }
        largest_pivot = largest_pivot.max(pivot);
        smallest_pivot = smallest_pivot.min(pivot);
        let p = k + 1;
        let degree = lowest + k;
        // The intercept-only model's residual sum of squares is SS_tot by definition; taken
        // so, its R^2 is exactly 0, as the refined fit gives.
        let ss = if intercept && k == 0 {
            ss_total
        } else {
            residuals.iter().map(|r| r * r).sum::<f64>()
        };
        // Near-exact fits (a tiny |r|) go to the refined fit too, which decides whether the
        // residuals are rounding (and then zero) as it always has.
        let error_estimate = f64::EPSILON * largest_pivot / smallest_pivot * y_norm / ss.sqrt();
        if error_estimate.is_nan() || error_estimate > NESTED_ERROR_ESTIMATE || n <= p {
            rows.push(None);
            continue;
        }
        let r_squared = 1.0 - ss / ss_total;
        let log_likelihood = gaussian_log_likelihood(n, (ss / n as f64).ln());
        let (aic, bic) = information_criteria(log_likelihood, p, n);
        rows.push(Some(DegreeRow {
            degree,
            parameters: p,
            residual_sd: (ss / (n - p) as f64).sqrt(),
            r_squared,
            adj_r_squared: adjusted_r_squared(r_squared, n, p, intercept),
            loo_rmse: (press_term_sum(&residuals, &leverage) / n as f64).sqrt(),
            aic,
            bic,
            error: None,
        }));
    }
    rows
}

/// Every degree's row: from the shared factorisation where it applies, else by its own fit
/// (`parallel`: those fits in parallel).
fn all_rows(
    x: &[f64],
    y: &[f64],
    lowest: usize,
    max_degree: usize,
    intercept: bool,
    parallel: bool,
) -> Vec<DegreeRow> {
    let nested = nested_rows(x, y, lowest, max_degree, intercept);
    let fill = |(i, nested): (usize, Option<DegreeRow>)| {
        nested.unwrap_or_else(|| row(x, y, lowest + i, intercept))
    };
    if parallel {
        nested.into_par_iter().enumerate().map(fill).collect()
    } else {
        nested.into_iter().enumerate().map(fill).collect()
    }
}

/// Fits every degree from 0 (1 without intercept) to `max_degree` and tabulates them.
/// A degree that cannot be fitted (too few points, rank deficient) gets a row with its error.
///
/// # Errors
/// [`StatsError::LengthMismatch`] when `x` and `y` differ in length;
/// [`StatsError::InvalidArgument`] for `max_degree = 0` without intercept.
pub fn select_degree(
    x: &[f64],
    y: &[f64],
    max_degree: usize,
    intercept: bool,
) -> Result<DegreeSelection, StatsError> {
    let lowest = check(x, y, max_degree, intercept)?;
    Ok(assemble(all_rows(
        x, y, lowest, max_degree, intercept, false,
    )))
}

/// [`select_degree`] with the degrees that need their own fit fitted in parallel (rayon);
/// identical output.
///
/// # Errors
/// As [`select_degree`].
pub fn select_degree_par(
    x: &[f64],
    y: &[f64],
    max_degree: usize,
    intercept: bool,
) -> Result<DegreeSelection, StatsError> {
    let lowest = check(x, y, max_degree, intercept)?;
    Ok(assemble(all_rows(
        x, y, lowest, max_degree, intercept, true,
    )))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The dissertation's cubic (Table 7.2) over 31 points with seeded Gaussian noise of its
    /// residual SD 0.0075: LOO and BIC must pick degree 3.
    fn cubic_data() -> (Vec<f64>, Vec<f64>) {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let noise = Normal::new(0.0, 0.0075).unwrap();
        let x: Vec<f64> = (0..31).map(|i| 100.0 + 20.0 * i as f64).collect();
        let y = x
            .iter()
            .map(|&v| {
                3.096 + 6.148e-3 * v - 7.254e-6 * v * v
                    + 1.696e-8 * v * v * v
                    + noise.sample(&mut rng)
            })
            .collect();
        (x, y)
    }

    #[test]
    fn picks_the_true_degree_and_reports_unfittable_degrees() {
        let (x, y) = cubic_data();
        let sel = select_degree(&x, &y, 6, true).unwrap();
        assert_eq!(sel.rows.len(), 7);
        assert_eq!(sel.best_bic, Some(3));
        assert_eq!(sel.best_loo, Some(3));
        let small = select_degree(&x[..4], &y[..4], 4, true).unwrap();
        assert!(small.rows[3].error.is_some() && small.rows[4].error.is_some());
        assert!(small.rows[2].error.is_none());
    }

    /// The shared factorisation gives each degree's statistics as its own refined fit does,
    /// to 1e-10 relative (and the same errors where a degree cannot be fitted).
    #[test]
    fn nested_factorisation_equals_separate_fits() {
        let (x, y) = cubic_data();
        let shifted: Vec<f64> = x.iter().map(|v| v * 1e-3 - 40.0).collect();
        let exact: Vec<f64> = x.iter().map(|v| 2.0 + 0.5 * v).collect();
        let (few_x, few_y) = (x[..5].to_vec(), y[..5].to_vec());
        // (x, y, whether every degree with an intercept comes from the shared factorisation):
        // the noisy data do; the exact line and the 5 points (too few for degree 4 up) not.
        let cases = [
            (&x, &y, true),
            (&shifted, &y, true),
            (&x, &exact, false),
            (&few_x, &few_y, false),
        ];
        for (x, y, all_nested) in cases {
            for intercept in [true, false] {
                let lowest = usize::from(!intercept);
                let nested = nested_rows(x, y, lowest, 6, intercept);
                let selection = select_degree(x, y, 6, intercept).unwrap();
                if intercept {
                    assert_eq!(nested.iter().all(Option::is_some), all_nested);
                }
                for (i, got) in selection.rows.iter().enumerate() {
                    let want = row(x, y, lowest + i, intercept);
                    assert_eq!(got.error, want.error);
                    assert_eq!((got.degree, got.parameters), (want.degree, want.parameters));
                    let pairs = [
                        (got.residual_sd, want.residual_sd),
                        (got.r_squared, want.r_squared),
                        (got.adj_r_squared, want.adj_r_squared),
                        (got.loo_rmse, want.loo_rmse),
                        (got.aic, want.aic),
                        (got.bic, want.bic),
                    ];
                    for (a, b) in pairs {
                        // Absolute 1e-14 for an R^2 of 0 (degree 0), where relative is void.
                        let same = a == b
                            || (a.is_nan() && b.is_nan())
                            || ((a - b) / b).abs() <= 1e-10
                            || (a - b).abs() <= 1e-14;
                        assert!(same, "degree {}: {a} vs {b}", got.degree);
                    }
                }
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(16))]
        #[test]
        fn parallel_equals_sequential(seed in 0u64..1000, max in 1usize..6, intercept: bool) {
            let (x, mut y) = cubic_data();
            for (i, v) in y.iter_mut().enumerate() {
                *v += 1e-3 * (((seed as usize + i) * 31) % 17) as f64;
            }
            let a = select_degree(&x, &y, max, intercept).unwrap();
            let b = select_degree_par(&x, &y, max, intercept).unwrap();
            prop_assert_eq!(
                serde_json::to_string(&a).unwrap(),
                serde_json::to_string(&b).unwrap()
            );
        }
    }
}
