//! The regression table of a [`LinearFit`]: coefficients with their tests and intervals,
//! analysis of variance, goodness of fit, residual diagnostics, per-observation influence and
//! predictions. Field names are the JSON keys of `laserprof-stats fit --format json`.

use serde::Serialize;

use crate::StatsError;
use crate::dist;
use crate::json;
use crate::lsq::LinearFit;

/// One coefficient's row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CoefficientRow {
    /// `intercept`, `x`, `x^2`, ... or the column name.
    pub name: String,
    /// The estimate.
    #[serde(serialize_with = "json::num")]
    pub estimate: f64,
    /// Its standard error.
    #[serde(serialize_with = "json::num")]
    pub std_error: f64,
    /// `estimate / std_error` (infinite for an exact fit).
    #[serde(serialize_with = "json::num")]
    pub t: f64,
    /// Two-sided p-value of `t` on the residual degrees of freedom.
    #[serde(serialize_with = "json::num")]
    pub p: f64,
    /// Lower end of the confidence interval.
    #[serde(serialize_with = "json::num")]
    pub ci_low: f64,
    /// Upper end of the confidence interval.
    #[serde(serialize_with = "json::num")]
    pub ci_high: f64,
}

/// One observation's fit and influence.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Observation {
    /// The regressors (a number for a polynomial, a list for several columns).
    #[serde(serialize_with = "json::num_or_list")]
    pub x: Vec<f64>,
    /// The response.
    #[serde(serialize_with = "json::num")]
    pub y: f64,
    /// The fitted value.
    #[serde(serialize_with = "json::num")]
    pub fitted: f64,
    /// `y - fitted`.
    #[serde(serialize_with = "json::num")]
    pub residual: f64,
    /// Diagonal of the hat matrix.
    #[serde(serialize_with = "json::num")]
    pub leverage: f64,
    /// Internally studentized residual `r / (s sqrt(1 - h))`.
    #[serde(serialize_with = "json::num")]
    pub studentized: f64,
    /// Cook's distance `t^2 h / (p (1 - h))` with `t` the studentized residual.
    #[serde(serialize_with = "json::num")]
    pub cooks_d: f64,
}

/// The fitted mean at new regressors with its intervals.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Prediction {
    /// The regressors (a number for a polynomial).
    #[serde(serialize_with = "json::num_or_list")]
    pub x: Vec<f64>,
    /// Fitted mean.
    #[serde(serialize_with = "json::num")]
    pub mean: f64,
    /// Standard error of the fitted mean, `s sqrt(x0^T (X^T X)^-1 x0)`.
    #[serde(serialize_with = "json::num")]
    pub mean_se: f64,
    /// Confidence interval of the mean, low end.
    #[serde(serialize_with = "json::num")]
    pub ci_low: f64,
    /// Confidence interval of the mean, high end.
    #[serde(serialize_with = "json::num")]
    pub ci_high: f64,
    /// Prediction interval of a new observation, low end (`s sqrt(1 + h0)`).
    #[serde(serialize_with = "json::num")]
    pub pi_low: f64,
    /// Prediction interval of a new observation, high end.
    #[serde(serialize_with = "json::num")]
    pub pi_high: f64,
}

/// The full regression table (LINEST / statsmodels `OLS.summary()` and more).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RegressionTable {
    /// Observations.
    pub n: usize,
    /// Model degrees of freedom (coefficients less the intercept).
    pub df_model: usize,
    /// Residual degrees of freedom `n - p`.
    pub df_residual: usize,
    /// Coefficients: intercept first, then the powers or columns in order.
    pub coefficients: Vec<CoefficientRow>,
    /// `R^2` (uncentred without intercept).
    #[serde(serialize_with = "json::num")]
    pub r_squared: f64,
    /// Adjusted `R^2`.
    #[serde(serialize_with = "json::num")]
    pub adj_r_squared: f64,
    /// Residual standard deviation (standard error of regression).
    #[serde(serialize_with = "json::num")]
    pub residual_sd: f64,
    /// Regression sum of squares.
    #[serde(serialize_with = "json::num")]
    pub ss_regression: f64,
    /// Residual sum of squares.
    #[serde(serialize_with = "json::num")]
    pub ss_residual: f64,
    /// Total sum of squares (uncentred without intercept).
    #[serde(serialize_with = "json::num")]
    pub ss_total: f64,
    /// F statistic of the regression (infinite for an exact fit).
    #[serde(serialize_with = "json::num")]
    pub f: f64,
    /// p-value of F.
    #[serde(serialize_with = "json::num")]
    pub f_p: f64,
    /// Two-sided critical t at `confidence` on the residual dof.
    #[serde(serialize_with = "json::num")]
    pub t_crit: f64,
    /// Critical F at `confidence` on (df_model, df_residual).
    #[serde(serialize_with = "json::num")]
    pub f_crit: f64,
    /// Gaussian log-likelihood.
    #[serde(serialize_with = "json::num")]
    pub log_likelihood: f64,
    /// Akaike information criterion.
    #[serde(serialize_with = "json::num")]
    pub aic: f64,
    /// Bayesian information criterion.
    #[serde(serialize_with = "json::num")]
    pub bic: f64,
    /// 2-norm condition number of the raw design.
    #[serde(serialize_with = "json::num")]
    pub condition_number: f64,
    /// Durbin-Watson statistic of the residuals in input order.
    #[serde(serialize_with = "json::num")]
    pub durbin_watson: f64,
    /// Jarque-Bera normality statistic of the residuals.
    #[serde(serialize_with = "json::num")]
    pub jarque_bera: f64,
    /// Its p-value (chi-square, 2 dof).
    #[serde(serialize_with = "json::num")]
    pub jarque_bera_p: f64,
    /// Skewness of the residuals (biased moment estimate, as statsmodels).
    #[serde(serialize_with = "json::num")]
    pub skew: f64,
    /// Kurtosis of the residuals (Pearson, 3 for a normal; biased, as statsmodels).
    #[serde(serialize_with = "json::num")]
    pub kurtosis: f64,
    /// The dissertation's "average error" `sqrt(SS_res) / n` (Eq. 7.4).
    #[serde(serialize_with = "json::num")]
    pub seed_average_error: f64,
    /// Confidence level of the intervals and critical values.
    #[serde(serialize_with = "json::num")]
    pub confidence: f64,
    /// Whether the model has an intercept.
    pub intercept: bool,
    /// True when the residuals are all exactly zero (F infinite, `residual_sd` 0).
    pub exact_fit: bool,
    /// Leave-one-out (PRESS) root-mean-square prediction error.
    #[serde(serialize_with = "json::num")]
    pub loo_rmse: f64,
    /// Per observation, in input order.
    pub observations: Vec<Observation>,
    /// At the requested new regressors, in order.
    pub predictions: Vec<Prediction>,
}

impl LinearFit {
    /// The two-sided critical t at `confidence` on the residual degrees of freedom.
    ///
    /// # Errors
    /// [`StatsError::InvalidArgument`] when `confidence` is not in (0, 1).
    pub fn t_crit(&self, confidence: f64) -> Result<f64, StatsError> {
        dist::t_two_sided_critical(confidence, self.df_residual() as f64)
    }

    /// The regression F statistic `(SS_reg / df_model) / (SS_res / df_residual)`.
    pub fn f_statistic(&self) -> f64 {
        // An exact fit divides by zero: F is +inf, as NIST certifies for Wampler1/2.
        // The ratio in the fit's scaled units: finite where the sums of squares overflow.
        self.ss_ratio() * self.df_residual() as f64 / self.df_model() as f64
    }

    /// True when every residual is exactly zero.
    pub fn is_exact(&self) -> bool {
        self.residuals().iter().all(|&r| r == 0.0)
    }

    /// The fitted mean at new regressors (one value for a polynomial) with its standard
    /// error, confidence interval and the prediction interval of a new observation.
    ///
    /// # Errors
    /// [`StatsError::InvalidArgument`] for a confidence outside (0, 1); the errors of
    /// [`LinearFit::mean_at`].
    pub fn predict(&self, regressors: &[f64], confidence: f64) -> Result<Prediction, StatsError> {
        let t = self.t_crit(confidence)?;
        let (mean, h0) = self.mean_at(regressors)?;
        let s = self.residual_sd();
        let mean_se = s * h0.sqrt();
        let pi = t * s * (1.0 + h0).sqrt();
        Ok(Prediction {
            x: regressors.to_vec(),
            mean,
            mean_se,
            ci_low: mean - t * mean_se,
            ci_high: mean + t * mean_se,
            pi_low: mean - pi,
            pi_high: mean + pi,
        })
    }

    /// The regression table at `confidence` (the dissertation used 0.99), with predictions at each
    /// of `predict_at` (each a slice of regressors; one value for a polynomial).
    ///
    /// # Errors
    /// [`StatsError::InvalidArgument`] for a confidence outside (0, 1); the errors of
    /// [`LinearFit::predict`].
    pub fn table(
        &self,
        confidence: f64,
        predict_at: &[Vec<f64>],
    ) -> Result<RegressionTable, StatsError> {
        let t_crit = self.t_crit(confidence)?;
        if !self.sums_of_squares_representable() {
            let largest = self.y().iter().fold(0.0f64, |m, v| m.max(v.abs()));
            return Err(StatsError::InvalidArgument(format!(
                "the sums of squares of y (largest |y| = {largest:e}) overflow or underflow \
                 f64; the coefficients and their standard errors are fine, but a full \
                 regression table needs y rescaled to within about 1e-150..1e150"
            )));
        }
        let df_res = self.df_residual() as f64;
        let df_model = self.df_model();
        let se = self.std_errors();
        let mut coefficients = Vec::with_capacity(se.len());
        for ((name, &estimate), &std_error) in self.names().iter().zip(self.coefficients()).zip(&se)
        {
            let t = estimate / std_error;
            coefficients.push(CoefficientRow {
                name: name.clone(),
                estimate,
                std_error,
                t,
                p: dist::t_two_sided_p(t, df_res)?,
                ci_low: estimate - t_crit * std_error,
                ci_high: estimate + t_crit * std_error,
            });
        }
        let (f, f_p, f_crit) = if df_model > 0 {
            let f = self.f_statistic();
            (
                f,
                dist::f_sf(f, df_model as f64, df_res)?,
                dist::f_quantile(confidence, df_model as f64, df_res)?,
            )
        } else {
            (f64::NAN, f64::NAN, f64::NAN)
        };

        // Scale-free statistics from the residuals in the fit's scaled units.
        let r = self.scaled_residuals();
        let n = r.len() as f64;
        let ss: f64 = r.iter().map(|v| v * v).sum();
        let durbin_watson = r.windows(2).map(|w| (w[1] - w[0]).powi(2)).sum::<f64>() / ss;
        let mean_r = r.iter().sum::<f64>() / n;
        let m2 = r.iter().map(|v| (v - mean_r).powi(2)).sum::<f64>() / n;
        let m3 = r.iter().map(|v| (v - mean_r).powi(3)).sum::<f64>() / n;
        let m4 = r.iter().map(|v| (v - mean_r).powi(4)).sum::<f64>() / n;
        let skew = m3 / m2.powf(1.5);
        let kurtosis = m4 / (m2 * m2);
        let jarque_bera = n / 6.0 * (skew * skew + 0.25 * (kurtosis - 3.0).powi(2));
        let jarque_bera_p = dist::chi2_sf(jarque_bera, 2.0)?;

        let s = self.residual_sd();
        let p = self.parameter_count() as f64;
        let observations = (0..self.n())
            .map(|i| {
                let h = self.leverage()[i];
                let residual = self.residuals()[i];
                let studentized = residual / (s * (1.0 - h).sqrt());
                Observation {
                    x: self.regressors(i).to_vec(),
                    y: self.y()[i],
                    fitted: self.fitted()[i],
                    residual,
                    leverage: h,
                    studentized,
                    cooks_d: studentized * studentized * h / (p * (1.0 - h)),
                }
            })
            .collect();
        let predictions = predict_at
            .iter()
            .map(|x0| self.predict(x0, confidence))
            .collect::<Result<Vec<_>, _>>()?;

        Ok(RegressionTable {
            n: self.n(),
            df_model,
            df_residual: self.df_residual(),
            coefficients,
            r_squared: self.r_squared(),
            adj_r_squared: self.adj_r_squared(),
            residual_sd: s,
            ss_regression: self.ss_regression(),
            ss_residual: self.ss_residual(),
            ss_total: self.ss_total(),
            f,
            f_p,
            t_crit,
            f_crit,
            log_likelihood: self.log_likelihood(),
            aic: self.aic(),
            bic: self.bic(),
            condition_number: self.condition_number(),
            durbin_watson,
            jarque_bera,
            jarque_bera_p,
            skew,
            kurtosis,
            seed_average_error: self.seed_average_error(),
            confidence,
            intercept: self.basis().has_intercept(),
            exact_fit: self.is_exact(),
            loo_rmse: self.loo_rmse(),
            observations,
            predictions,
        })
    }
}
