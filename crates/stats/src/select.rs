//! Model selection across polynomial degrees: leave-one-out (PRESS) RMSE, AIC and BIC.

use rayon::prelude::*;
use serde::Serialize;

use crate::StatsError;
use crate::json;
use crate::lsq::fit_polynomial;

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
    Ok(assemble(
        (lowest..=max_degree)
            .map(|d| row(x, y, d, intercept))
            .collect(),
    ))
}

/// [`select_degree`] with the degrees fitted in parallel (rayon); identical output.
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
    Ok(assemble(
        (lowest..=max_degree)
            .into_par_iter()
            .map(|d| row(x, y, d, intercept))
            .collect(),
    ))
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
