//! Linear least squares by Householder QR with column pivoting on a centred, column-scaled
//! working design, refined in double-double arithmetic.
//!
//! # Method
//! The model is `y = X b + e` with `X` the *exact* design (columns of the data, or powers of
//! `x` computed in double-double). QR is not taken of `X` itself but of a working design
//! `W = X T` that is far better conditioned:
//! - polynomials with an intercept use powers of `t = (x - m) / 2^e`, where `m` is the middle
//!   of the x range and `2^e` about its half-width, so `t` lies in about `[-1, 1]`;
//!   without an intercept only the scaling is applied (centring needs the constant term);
//! - multi-column models with an intercept centre every column on its mean;
//! - every working column is then scaled by a power of two to unit norm (exact in binary).
//!
//! `T` is upper triangular and known in closed form (binomial expansion of `(x - m)^k`),
//! applied in double-double. The working QR (`faer`'s column-pivoted Householder QR) gives a
//! first solution; then *corrected semi-normal equations* refine it: with
//! `r = y - X b` and `g = X^T r` both accumulated in double-double from the exact design,
//! `db = T R^-1 R^-T T^T g`. The fixed point is `X^T r = 0` to double-double accuracy, i.e.
//! the least-squares solution of the exact problem, not of its rounded copy; each step
//! contracts the error by about `cond(W)^2 * 2^-53`, far below 1 for the working design.
//! The normal equations are never formed or solved: `R` comes from the QR of `W`.
//! The unscaled covariance `(X^T X)^-1 = T R^-1 R^-T T^T` is refined the same way, column by
//! column.
//!
//! # Rank tolerance
//! The design is declared rank deficient when a pivot of the working `R` satisfies
//! `|R_kk| <= max(n, p) * 2^-52 * |R_11|` (the LAPACK / numpy `lstsq` default). Because the
//! working design is centred and scaled, NIST Filip (raw `cond(X) ~ 1.8e15`) keeps all 11
//! terms with a wide margin (its centred, scaled working design has `cond(W) = 1.8e3`; the
//! raw Vandermonde column-scaled would have 5.2e9), while a constant or
//! duplicated column, or more powers than distinct x values, is caught.

use faer::Mat;

use crate::StatsError;
use crate::dd::{self, Dd};

/// Most refinement steps taken; the tests on NIST StRD converge in 2-4.
const MAX_REFINEMENT_STEPS: usize = 12;

/// How the design's columns are made from the raw regressors.
#[derive(Debug, Clone, PartialEq)]
pub enum Basis {
    /// Powers of one variable `x`: `1, x, ..., x^degree` (or `x, ..., x^degree`).
    Polynomial {
        /// Highest power.
        degree: usize,
        /// Whether the constant term is in the model.
        intercept: bool,
    },
    /// Given columns, optionally after a constant column.
    Columns {
        /// Names of the columns, in order.
        names: Vec<String>,
        /// Whether the constant term is in the model.
        intercept: bool,
    },
}

impl Basis {
    /// Number of raw regressor values per observation (1 for a polynomial).
    pub fn regressor_count(&self) -> usize {
        match self {
            Basis::Polynomial { .. } => 1,
            Basis::Columns { names, .. } => names.len(),
        }
    }

    /// Number of coefficients.
    pub fn parameter_count(&self) -> usize {
        match self {
            Basis::Polynomial { degree, intercept } => degree + usize::from(*intercept),
            Basis::Columns { names, intercept } => names.len() + usize::from(*intercept),
        }
    }

    /// Whether the model has a constant term.
    pub fn has_intercept(&self) -> bool {
        match self {
            Basis::Polynomial { intercept, .. } | Basis::Columns { intercept, .. } => *intercept,
        }
    }

    /// Coefficient names: `intercept` first, then `x`, `x^2`, ... or the column names.
    pub fn coefficient_names(&self) -> Vec<String> {
        let mut names = Vec::new();
        if self.has_intercept() {
            names.push("intercept".to_string());
        }
        match self {
            Basis::Polynomial { degree, .. } => {
                for k in 1..=*degree {
                    names.push(if k == 1 {
                        "x".to_string()
                    } else {
                        format!("x^{k}")
                    });
                }
            }
            Basis::Columns { names: cols, .. } => names.extend(cols.iter().cloned()),
        }
        names
    }

    /// The powers of the polynomial design, in coefficient order.
    fn powers(&self) -> Vec<usize> {
        match self {
            Basis::Polynomial { degree, intercept } => {
                (usize::from(!*intercept)..=*degree).collect()
            }
            Basis::Columns { .. } => Vec::new(),
        }
    }

    /// The exact design row of one observation, in double-double.
    fn exact_row(&self, raw: &[f64]) -> Vec<Dd> {
        match self {
            Basis::Polynomial { .. } => {
                let x = Dd::from_f64(raw[0]);
                self.powers().iter().map(|&k| x.powi(k)).collect()
            }
            Basis::Columns { intercept, .. } => {
                let mut row = Vec::with_capacity(raw.len() + 1);
                if *intercept {
                    row.push(Dd::from_f64(1.0));
                }
                row.extend(raw.iter().map(|&v| Dd::from_f64(v)));
                row
            }
        }
    }
}

/// The map between the exact design and the working design: `W = X T` in exact arithmetic.
#[derive(Debug, Clone)]
pub(crate) struct Working {
    /// Centre of x (polynomial) or of each column (`Columns`), 0 where not centred.
    centres: Vec<f64>,
    /// Power-of-two divisor of `x - m` (polynomial only).
    inv_halfwidth: f64,
    /// Power-of-two factor of each working column.
    column_factor: Vec<f64>,
}

impl Working {
    pub(crate) fn new(basis: &Basis, raw: &[f64], n: usize) -> Self {
        let q = basis.regressor_count();
        let p = basis.parameter_count();
        let mut centres = vec![0.0; q];
        let mut inv_halfwidth = 1.0;
        match basis {
            Basis::Polynomial { intercept, .. } => {
                let (lo, hi) = raw
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                        (a.min(v), b.max(v))
                    });
                let halfwidth = if *intercept {
                    centres[0] = 0.5 * lo + 0.5 * hi;
                    0.5 * (hi - lo)
                } else {
                    lo.abs().max(hi.abs())
                };
                inv_halfwidth = power_of_two_inverse(halfwidth);
            }
            Basis::Columns { intercept, .. } => {
                if *intercept {
                    for (j, c) in centres.iter_mut().enumerate() {
                        let sum = (0..n).fold(Dd::ZERO, |acc, i| acc.add_f64(raw[i * q + j]));
                        *c = sum.to_f64() / n as f64;
                    }
                }
            }
        }
        let mut work = Working {
            centres,
            inv_halfwidth,
            column_factor: vec![1.0; p],
        };
        let mut norms = vec![0.0f64; p];
        for i in 0..n {
            for (k, w) in work.row(basis, &raw[i * q..(i + 1) * q]).iter().enumerate() {
                norms[k] += w * w;
            }
        }
        work.column_factor = norms
            .iter()
            .map(|s| power_of_two_inverse(s.sqrt()))
            .collect();
        work
    }

    /// The working design row of one observation (f64).
    pub(crate) fn row(&self, basis: &Basis, raw: &[f64]) -> Vec<f64> {
        let mut row = match basis {
            Basis::Polynomial { .. } => {
                let t = (raw[0] - self.centres[0]) * self.inv_halfwidth;
                basis
                    .powers()
                    .iter()
                    .map(|&k| t.powi(k as i32))
                    .collect::<Vec<_>>()
            }
            Basis::Columns { intercept, .. } => {
                let mut row = Vec::with_capacity(raw.len() + 1);
                if *intercept {
                    row.push(1.0);
                }
                row.extend(raw.iter().zip(&self.centres).map(|(v, c)| v - c));
                row
            }
        };
        for (w, f) in row.iter_mut().zip(&self.column_factor) {
            *w *= f;
        }
        row
    }

    /// `T` (p x p, row-major) with `X T = W`, so `b = T c` maps working to exact coefficients.
    fn transform(&self, basis: &Basis) -> Vec<Dd> {
        let p = basis.parameter_count();
        let mut t = vec![Dd::ZERO; p * p];
        match basis {
            Basis::Polynomial { intercept, .. } => {
                let powers = basis.powers();
                if *intercept {
                    // t^k = g^k (x - m)^k = g^k sum_i C(k, i) x^i (-m)^(k - i).
                    let neg_m = Dd::from_f64(-self.centres[0]);
                    for (col, &k) in powers.iter().enumerate() {
                        let scale = self.inv_halfwidth.powi(k as i32) * self.column_factor[col];
                        let mut binom = 1.0f64;
                        for i in 0..=k {
                            // Row i of T is the coefficient of x^i (powers start at 0 here).
                            t[i * p + col] = neg_m.powi(k - i).mul_f64(binom * scale);
                            binom = binom * (k - i) as f64 / (i + 1) as f64;
                        }
                    }
                } else {
                    for (col, &k) in powers.iter().enumerate() {
                        t[col * p + col] = Dd::from_f64(
                            self.inv_halfwidth.powi(k as i32) * self.column_factor[col],
                        );
                    }
                }
            }
            Basis::Columns { intercept, .. } => {
                let offset = usize::from(*intercept);
                if *intercept {
                    t[0] = Dd::from_f64(self.column_factor[0]);
                }
                for (j, &c) in self.centres.iter().enumerate() {
                    let col = j + offset;
                    let f = self.column_factor[col];
                    t[col * p + col] = Dd::from_f64(f);
                    if *intercept {
                        t[col] = Dd::from_f64(-c * f);
                    }
                }
            }
        }
        t
    }
}

/// `2^-round(log2(v))`, or 1 for zero and non-finite `v`: an exact scale factor. The
/// exponent is clamped to the normal range, so that the factor of a subnormal `v` is finite.
pub(crate) fn power_of_two_inverse(v: f64) -> f64 {
    if v > 0.0 && v.is_finite() {
        2f64.powi((-(v.log2().round() as i32)).clamp(-1022, 1023))
    } else {
        1.0
    }
}

/// A least-squares fit: coefficients, their covariance, residuals and what the regression
/// table and predictions need. Build one with [`fit_polynomial`] or [`fit_linear`].
#[derive(Debug, Clone)]
pub struct LinearFit {
    pub(crate) basis: Basis,
    pub(crate) names: Vec<String>,
    /// Raw regressors, row-major, `n x q`.
    pub(crate) raw: Vec<f64>,
    pub(crate) y: Vec<f64>,
    pub(crate) coefficients: Vec<f64>,
    /// `(X^T X)^-1`, row-major `p x p`.
    pub(crate) unscaled_covariance: Vec<f64>,
    pub(crate) residuals: Vec<f64>,
    pub(crate) fitted: Vec<f64>,
    pub(crate) leverage: Vec<f64>,
    pub(crate) ss_residual: f64,
    pub(crate) ss_total: f64,
    pub(crate) ss_regression: f64,
    pub(crate) condition_number: f64,
    pub(crate) refinement_steps: usize,
    working: Working,
    /// Working `R` (p x p, row-major, upper triangular) in pivoted order.
    r: Vec<f64>,
    /// `pivot[k]` is the working column in position `k` of `R`.
    pivot: Vec<usize>,
    /// The powers of two the data were scaled by, and what the fit in those units gave.
    scaled: Scaled,
}

/// Data near the ends of the `f64` range (y near 1e308, x near 1e-300) are fitted after
/// scaling by powers of two, which is exact: `y' = y / y_scale`, each regressor
/// `x'_j = x_j / regressor_scale[j]`, so coefficient `k` is
/// `b_k = b'_k * coefficient_scale[k] * y_scale`. Sums of squares and covariances are kept in those units, where they cannot
/// overflow or underflow, and the statistics built from them are scaled once at the end.
#[derive(Debug, Clone, Default)]
struct Scaled {
    y_scale: f64,
    /// Per raw regressor; 1 for a regressor whose magnitudes lie within `2^+-64`.
    regressor_scale: Vec<f64>,
    /// Per coefficient (`regressor_scale^k` for the power `k` of a polynomial).
    coefficient_scale: Vec<f64>,
    coefficients: Vec<f64>,
    /// `(X'^T X')^-1` of the scaled design.
    unscaled_covariance: Vec<f64>,
    residuals: Vec<f64>,
    ss_residual: f64,
    ss_total: f64,
    ss_regression: f64,
}

/// Regressors beyond these magnitudes are scaled before fitting; others are fitted as given,
/// so that ordinary data keep the condition number of their own design.
const REGRESSOR_SCALE_FREE: std::ops::RangeInclusive<f64> =
    5.421010862427522e-20..=1.8446744073709552e19;

/// Fits the polynomial `y = b0 + b1 x + ... + b_degree x^degree` (without `b0` when
/// `intercept` is false) by least squares.
///
/// # Errors
/// - [`StatsError::LengthMismatch`] when `x` and `y` differ in length;
/// - [`StatsError::NonFinite`] for NaN or infinite data;
/// - [`StatsError::InvalidArgument`] for a model with no terms (degree 0, no intercept);
/// - [`StatsError::TooFewPoints`] when there are not more points than coefficients;
/// - [`StatsError::RankDeficient`] when the design is singular at the tolerance (for example
///   fewer distinct x values than coefficients, or a constant x).
pub fn fit_polynomial(
    x: &[f64],
    y: &[f64],
    degree: usize,
    intercept: bool,
) -> Result<LinearFit, StatsError> {
    if degree == 0 && !intercept {
        return Err(StatsError::InvalidArgument(
            "a polynomial of degree 0 without intercept has no terms".into(),
        ));
    }
    check_same_length("x", x.len(), y.len())?;
    fit(Basis::Polynomial { degree, intercept }, x.to_vec(), y)
}

/// Fits `y = b0 + b1 x1 + ... + bq xq` (without `b0` when `intercept` is false) for named
/// regressor columns `(name, values)`.
///
/// # Errors
/// As [`fit_polynomial`]; also [`StatsError::InvalidArgument`] for no columns and no
/// intercept.
pub fn fit_linear(
    columns: &[(&str, &[f64])],
    y: &[f64],
    intercept: bool,
) -> Result<LinearFit, StatsError> {
    if columns.is_empty() && !intercept {
        return Err(StatsError::InvalidArgument(
            "a model without columns and without intercept has no terms".into(),
        ));
    }
    let n = y.len();
    for (name, col) in columns {
        check_same_length(&format!("column '{name}'"), col.len(), n)?;
    }
    let q = columns.len();
    let mut raw = vec![0.0; n * q];
    for (j, (_, col)) in columns.iter().enumerate() {
        for (i, &v) in col.iter().enumerate() {
            raw[i * q + j] = v;
        }
    }
    let names = columns.iter().map(|(n, _)| (*n).to_string()).collect();
    fit(Basis::Columns { names, intercept }, raw, y)
}

fn check_same_length(what: &str, got: usize, expected: usize) -> Result<(), StatsError> {
    if got == expected {
        Ok(())
    } else {
        Err(StatsError::LengthMismatch {
            what: format!("{what} (one value per y)"),
            expected,
            got,
        })
    }
}

fn check_finite(what: &str, values: &[f64]) -> Result<(), StatsError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(StatsError::NonFinite {
            what: what.to_string(),
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}

/// The centre of `SS_tot`: the mean of `y` (double-double) with an intercept, 0 without.
fn y_centre(y: &[f64], intercept: bool) -> Dd {
    if intercept {
        y.iter()
            .fold(Dd::ZERO, |acc, &v| acc.add_f64(v))
            .div_f64(y.len() as f64)
    } else {
        Dd::ZERO
    }
}

fn ss_total_about(y: &[f64], centre: Dd) -> f64 {
    y.iter()
        .fold(Dd::ZERO, |acc, &v| {
            let d = Dd::from_f64(v) - centre;
            acc + d * d
        })
        .to_f64()
}

/// The total sum of squares of `y`, about its mean with an intercept, about 0 without.
pub(crate) fn total_sum_of_squares(y: &[f64], intercept: bool) -> f64 {
    ss_total_about(y, y_centre(y, intercept))
}

/// The Gaussian log-likelihood of `n` observations at the maximum-likelihood variance whose
/// logarithm is `ln_mean_square` (`ln(SS_res / n)`).
pub(crate) fn gaussian_log_likelihood(n: usize, ln_mean_square: f64) -> f64 {
    let n = n as f64;
    -0.5 * n * ((2.0 * std::f64::consts::PI).ln() + ln_mean_square + 1.0)
}

/// AIC and BIC (as statsmodels) of a log-likelihood with `p` coefficients and `n` points.
pub(crate) fn information_criteria(log_likelihood: f64, p: usize, n: usize) -> (f64, f64) {
    (
        -2.0 * log_likelihood + 2.0 * p as f64,
        -2.0 * log_likelihood + p as f64 * (n as f64).ln(),
    )
}

/// Adjusted `R^2 = 1 - (1 - R^2) (n - k) / (n - p)`, `k = 1` with an intercept, else 0.
pub(crate) fn adjusted_r_squared(r_squared: f64, n: usize, p: usize, intercept: bool) -> f64 {
    let k = usize::from(intercept);
    1.0 - (1.0 - r_squared) * (n - k) as f64 / (n - p) as f64
}

/// `sum (r_i / (1 - h_i))^2`, infinite when an observation has leverage 1.
pub(crate) fn press_term_sum(residuals: &[f64], leverage: &[f64]) -> f64 {
    residuals
        .iter()
        .zip(leverage)
        .map(|(r, h)| {
            let d = 1.0 - h;
            if d > 0.0 {
                (r / d).powi(2)
            } else {
                f64::INFINITY
            }
        })
        .sum()
}

/// Triangular solves with the working `R` in pivoted order.
struct Factor<'a> {
    r: &'a [f64],
    pivot: &'a [usize],
    t: &'a [Dd],
    p: usize,
}

impl Factor<'_> {
    /// `R^-1 v` (back substitution), in pivoted order.
    fn solve_r(&self, v: &mut [f64]) {
        let p = self.p;
        for k in (0..p).rev() {
            let row = &self.r[k * p..(k + 1) * p];
            let s = v[k]
                - row[k + 1..]
                    .iter()
                    .zip(&v[k + 1..])
                    .map(|(r, x)| r * x)
                    .sum::<f64>();
            v[k] = s / row[k];
        }
    }

    /// `R^-T v` (forward substitution), in pivoted order.
    fn solve_rt(&self, v: &mut [f64]) {
        let p = self.p;
        for k in 0..p {
            let s = v[k]
                - v[..k]
                    .iter()
                    .enumerate()
                    .map(|(j, x)| self.r[j * p + k] * x)
                    .sum::<f64>();
            v[k] = s / self.r[k * p + k];
        }
    }

    /// `T c` in double-double for working coefficients `c` (natural order).
    fn to_exact(&self, c: &[f64]) -> Vec<Dd> {
        let p = self.p;
        (0..p)
            .map(|i| (0..p).fold(Dd::ZERO, |acc, k| acc + self.t[i * p + k].mul_f64(c[k])))
            .collect()
    }

    /// The preconditioned correction `T R^-1 R^-T T^T g` for a gradient `g` in exact
    /// coordinates.
    fn correction(&self, g: &[Dd]) -> Vec<Dd> {
        let p = self.p;
        let h: Vec<f64> = (0..p)
            .map(|k| {
                (0..p)
                    .fold(Dd::ZERO, |acc, i| acc + self.t[i * p + k] * g[i])
                    .to_f64()
            })
            .collect();
        let mut v: Vec<f64> = self.pivot.iter().map(|&j| h[j]).collect();
        self.solve_rt(&mut v);
        self.solve_r(&mut v);
        let mut c = vec![0.0; p];
        for (k, &j) in self.pivot.iter().enumerate() {
            c[j] = v[k];
        }
        self.to_exact(&c)
    }
}

/// `X^T (X z)` in double-double, with `X` row-major `n x p`.
fn gram_apply(x: &[Dd], n: usize, p: usize, z: &[Dd]) -> Vec<Dd> {
    let mut out = vec![Dd::ZERO; p];
    for i in 0..n {
        let row = &x[i * p..(i + 1) * p];
        let xz = dd::dot(row, z);
        for (o, &xij) in out.iter_mut().zip(row) {
            *o = *o + xij * xz;
        }
    }
    out
}

/// Largest `|d_k| / |b_k|` (absolute where `b_k = 0`).
fn relative_size(d: &[Dd], b: &[Dd]) -> f64 {
    d.iter()
        .zip(b)
        .map(|(d, b)| {
            let bb = b.to_f64().abs();
            let dd = d.to_f64().abs();
            if bb > 0.0 { dd / bb } else { dd }
        })
        .fold(0.0, f64::max)
}

/// Least squares after scaling the data by powers of two (see [`Scaled`]); the fit in
/// scaled units is exact to rescale, so ordinary data give bit-identical results.
fn fit(basis: Basis, raw: Vec<f64>, y: &[f64]) -> Result<LinearFit, StatsError> {
    // Non-finite data keep their value through the scaling; `fit_scaled` reports them.
    let q = basis.regressor_count();
    let largest = |values: &mut dyn Iterator<Item = &f64>| {
        values.fold(
            0.0f64,
            |m, v| if v.is_finite() { m.max(v.abs()) } else { m },
        )
    };
    let y_scale = 1.0 / power_of_two_inverse(largest(&mut y.iter()));
    let regressor_scale: Vec<f64> = (0..q)
        .map(|j| {
            let m = largest(&mut raw.iter().skip(j).step_by(q));
            if m == 0.0 || REGRESSOR_SCALE_FREE.contains(&m) {
                1.0
            } else {
                1.0 / power_of_two_inverse(m)
            }
        })
        .collect();
    let coefficient_scale: Vec<f64> = match &basis {
        Basis::Polynomial { .. } => basis
            .powers()
            .iter()
            .map(|&k| 1.0 / regressor_scale[0].powi(k as i32))
            .collect(),
        Basis::Columns { intercept, .. } => {
            let mut scale = Vec::with_capacity(basis.parameter_count());
            if *intercept {
                scale.push(1.0);
            }
            scale.extend(regressor_scale.iter().map(|s| 1.0 / s));
            scale
        }
    };
    let raw_scaled: Vec<f64> = raw
        .iter()
        .enumerate()
        .map(|(i, v)| v / regressor_scale[i % q.max(1)])
        .collect();
    let y_scaled: Vec<f64> = y.iter().map(|v| v / y_scale).collect();
    let mut fit = fit_scaled(basis, raw_scaled, &y_scaled)?;
    let p = fit.coefficients.len();
    let scaled = Scaled {
        y_scale,
        regressor_scale,
        coefficients: fit.coefficients.clone(),
        unscaled_covariance: fit.unscaled_covariance.clone(),
        residuals: fit.residuals.clone(),
        ss_residual: fit.ss_residual,
        ss_total: fit.ss_total,
        ss_regression: fit.ss_regression,
        coefficient_scale,
    };
    for (k, b) in fit.coefficients.iter_mut().enumerate() {
        *b *= scaled.coefficient_scale[k] * y_scale;
        if !b.is_finite() {
            return Err(StatsError::InvalidArgument(format!(
                "coefficient '{}' is beyond the f64 range (about 1.8e308) for x and y of these \
                 magnitudes; rescale x or y",
                fit.names[k]
            )));
        }
    }
    for j in 0..p {
        for k in 0..p {
            fit.unscaled_covariance[j * p + k] *=
                scaled.coefficient_scale[j] * scaled.coefficient_scale[k];
        }
    }
    for v in fit.residuals.iter_mut().chain(fit.fitted.iter_mut()) {
        *v *= y_scale;
    }
    fit.ss_residual = scaled.ss_residual * y_scale * y_scale;
    fit.ss_total = scaled.ss_total * y_scale * y_scale;
    fit.ss_regression = scaled.ss_regression * y_scale * y_scale;
    fit.raw = raw;
    fit.y = y.to_vec();
    fit.scaled = scaled;
    Ok(fit)
}

fn fit_scaled(basis: Basis, raw: Vec<f64>, y: &[f64]) -> Result<LinearFit, StatsError> {
    let n = y.len();
    let q = basis.regressor_count();
    let p = basis.parameter_count();
    check_finite("y", y)?;
    check_finite("x", &raw)?;
    if n <= p {
        return Err(StatsError::TooFewPoints {
            what: format!(
                "a fit with {p} coefficients (one more point than coefficients, to estimate \
                 the residual variance)"
            ),
            needed: p + 1,
            got: n,
        });
    }
    let names = basis.coefficient_names();
    let working = Working::new(&basis, &raw, n);
    let t = working.transform(&basis);

    let mut x_exact = Vec::with_capacity(n * p);
    let mut w = Mat::<f64>::zeros(n, p);
    for i in 0..n {
        let r = &raw[i * q..(i + 1) * q];
        x_exact.extend(basis.exact_row(r));
        for (k, v) in working.row(&basis, r).into_iter().enumerate() {
            w[(i, k)] = v;
        }
    }

    let qr = w.col_piv_qr();
    let pivot: Vec<usize> = qr.P().arrays().0.to_vec();
    let r_full = qr.thin_R();
    let mut r = vec![0.0; p * p];
    for k in 0..p {
        for j in k..p {
            r[k * p + j] = r_full[(k, j)];
        }
    }
    let tolerance = n.max(p) as f64 * f64::EPSILON;
    let r11 = r[0].abs();
    for k in 0..p {
        let ratio = if r11 > 0.0 {
            r[k * p + k].abs() / r11
        } else {
            0.0
        };
        if ratio.is_nan() || ratio <= tolerance {
            return Err(StatsError::RankDeficient {
                column: names[pivot[k]].clone(),
                ratio,
                tolerance,
            });
        }
    }
    let q_thin = qr.compute_thin_Q();
    let factor = Factor {
        r: &r,
        pivot: &pivot,
        t: &t,
        p,
    };

    // First solution from the working QR: c = P R^-1 Q^T y.
    let mut qty: Vec<f64> = (0..p)
        .map(|k| (0..n).map(|i| q_thin[(i, k)] * y[i]).sum())
        .collect();
    factor.solve_r(&mut qty);
    let mut c = vec![0.0; p];
    for (k, &j) in pivot.iter().enumerate() {
        c[j] = qty[k];
    }
    let mut b = factor.to_exact(&c);

    // Corrected semi-normal equations in double-double.
    let residual_of = |b: &[Dd]| -> Vec<Dd> {
        (0..n)
            .map(|i| Dd::from_f64(y[i]) - dd::dot(&x_exact[i * p..(i + 1) * p], b))
            .collect()
    };
    let mut steps = 0;
    let mut previous = f64::INFINITY;
    for _ in 0..MAX_REFINEMENT_STEPS {
        let res = residual_of(&b);
        let mut g = vec![Dd::ZERO; p];
        for i in 0..n {
            for (gk, &xik) in g.iter_mut().zip(&x_exact[i * p..(i + 1) * p]) {
                *gk = *gk + xik * res[i];
            }
        }
        let db = factor.correction(&g);
        let size = relative_size(&db, &b);
        if steps > 0 && (size.is_nan() || size >= previous) {
            break; // stagnated at rounding level, or would diverge: keep the best iterate
        }
        for (bk, d) in b.iter_mut().zip(&db) {
            *bk = *bk + *d;
        }
        steps += 1;
        previous = size;
        if size < 1e-20 {
            break;
        }
    }

    // (X^T X)^-1, column by column: z = M e_j refined with z += M (e_j - X^T X z).
    let mut cov = vec![0.0; p * p];
    for j in 0..p {
        let mut e = vec![Dd::ZERO; p];
        e[j] = Dd::from_f64(1.0);
        let mut z = factor.correction(&e);
        for _ in 0..3 {
            let gz = gram_apply(&x_exact, n, p, &z);
            let miss: Vec<Dd> = e.iter().zip(&gz).map(|(&a, &b)| a - b).collect();
            let dz = factor.correction(&miss);
            let size = relative_size(&dz, &z);
            for (zk, d) in z.iter_mut().zip(&dz) {
                *zk = *zk + *d;
            }
            // The covariance is kept in f64: a correction below 2^-56 no longer shows.
            if size < 1.4e-17 {
                break;
            }
        }
        for (i, zi) in z.iter().enumerate() {
            cov[i * p + j] = zi.to_f64();
        }
    }
    // Symmetrise: the two triangles differ only by rounding.
    for i in 0..p {
        for j in i + 1..p {
            let m = 0.5 * (cov[i * p + j] + cov[j * p + i]);
            cov[i * p + j] = m;
            cov[j * p + i] = m;
        }
    }

    // Exact fit (NIST Wampler1/2): when every residual is within the rounding of the data,
    // |r_i| <= 4 eps max(|y_i|, sqrt(eps) max|y|), the data cannot tell the model from an
    // exact one (Wampler2's decimal y, rounded to binary, leave residuals of up to 1.6 ulp);
    // they are set to zero, so SS_res = 0 and F = inf as NIST certifies. The floor is for a
    // y_i of 0 (or near it), whose residual is the double-double solve's own rounding, about
    // cond(X) eps^2 max|y|: an integer quintic through a zero of its own left 3e-27 against
    // a floor of 4 eps^2 max|y| = 1e-28; this floor covers a condition number to 1/sqrt(eps).
    let mut res = residual_of(&b);
    let y_scale = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let floor = f64::EPSILON.sqrt() * y_scale;
    let exact = res
        .iter()
        .zip(y)
        .all(|(r, yi)| r.to_f64().abs() <= 4.0 * f64::EPSILON * yi.abs().max(floor));
    if exact {
        res = vec![Dd::ZERO; n];
    }
    let fitted: Vec<f64> = res
        .iter()
        .zip(y)
        .map(|(r, &yi)| (Dd::from_f64(yi) - *r).to_f64())
        .collect();
    let residuals: Vec<f64> = res.iter().map(|r| r.to_f64()).collect();
    let ss_residual = res.iter().fold(Dd::ZERO, |acc, &r| acc + r * r).to_f64();
    let y_mean = y_centre(y, basis.has_intercept());
    let ss_total = ss_total_about(y, y_mean);
    let ss_regression = res
        .iter()
        .zip(y)
        .fold(Dd::ZERO, |acc, (&r, &v)| {
            let d = Dd::from_f64(v) - r - y_mean;
            acc + d * d
        })
        .to_f64();
    let leverage: Vec<f64> = (0..n)
        .map(|i| (0..p).map(|k| q_thin[(i, k)] * q_thin[(i, k)]).sum())
        .collect();
    let raw_design = Mat::<f64>::from_fn(n, p, |i, k| x_exact[i * p + k].to_f64());
    let condition_number = match raw_design.singular_values() {
        Ok(s) if !s.is_empty() => s[0] / s[s.len() - 1],
        _ => f64::NAN,
    };

    Ok(LinearFit {
        names,
        raw,
        y: y.to_vec(),
        coefficients: b.iter().map(|v| v.to_f64()).collect(),
        unscaled_covariance: cov,
        residuals,
        fitted,
        leverage,
        ss_residual,
        ss_total,
        ss_regression,
        condition_number,
        refinement_steps: steps,
        r,
        pivot,
        working,
        basis,
        // Filled in by `fit`, which knows the scales.
        scaled: Scaled::default(),
    })
}

impl LinearFit {
    /// The design: polynomial or named columns, with or without intercept.
    pub fn basis(&self) -> &Basis {
        &self.basis
    }

    /// Coefficient names, in the order of [`LinearFit::coefficients`].
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Estimated coefficients: intercept first (if any), then the powers or columns in order.
    pub fn coefficients(&self) -> &[f64] {
        &self.coefficients
    }

    /// Number of observations.
    pub fn n(&self) -> usize {
        self.y.len()
    }

    /// Number of coefficients.
    pub fn parameter_count(&self) -> usize {
        self.coefficients.len()
    }

    /// Model degrees of freedom: coefficients less the intercept.
    pub fn df_model(&self) -> usize {
        self.parameter_count() - usize::from(self.basis.has_intercept())
    }

    /// Residual degrees of freedom `n - p`.
    pub fn df_residual(&self) -> usize {
        self.n() - self.parameter_count()
    }

    /// The observed responses.
    pub fn y(&self) -> &[f64] {
        &self.y
    }

    /// The raw regressors of observation `i` (one value for a polynomial).
    pub fn regressors(&self, i: usize) -> &[f64] {
        let q = self.basis.regressor_count();
        &self.raw[i * q..(i + 1) * q]
    }

    /// Residuals `y - fitted`, computed in double-double.
    pub fn residuals(&self) -> &[f64] {
        &self.residuals
    }

    /// Fitted values.
    pub fn fitted(&self) -> &[f64] {
        &self.fitted
    }

    /// Leverages: the diagonal of the hat matrix.
    pub fn leverage(&self) -> &[f64] {
        &self.leverage
    }

    /// Residual sum of squares.
    pub fn ss_residual(&self) -> f64 {
        self.ss_residual
    }

    /// Total sum of squares, about the mean with an intercept, about 0 (uncentred) without.
    pub fn ss_total(&self) -> f64 {
        self.ss_total
    }

    /// Regression sum of squares (about the mean with an intercept, about 0 without).
    pub fn ss_regression(&self) -> f64 {
        self.ss_regression
    }

    /// Residual variance `SS_res / (n - p)`.
    pub fn residual_variance(&self) -> f64 {
        self.scaled_residual_variance() * self.scaled.y_scale * self.scaled.y_scale
    }

    /// The residual variance in the scaled units of the fit (never overflows).
    fn scaled_residual_variance(&self) -> f64 {
        self.scaled.ss_residual / self.df_residual() as f64
    }

    /// Residual standard deviation (standard error of regression) `sqrt(SS_res / (n - p))`.
    pub fn residual_sd(&self) -> f64 {
        self.scaled_residual_variance().sqrt() * self.scaled.y_scale
    }

    /// The dissertation's "average error" `sqrt(SS_res) / n` (its Eq. 7.4), reported under that
    /// name because it is not a standard statistic: it shrinks like `1/sqrt(n)` even when the
    /// residual standard deviation does not.
    pub fn seed_average_error(&self) -> f64 {
        self.scaled.ss_residual.sqrt() * self.scaled.y_scale / self.n() as f64
    }

    /// `R^2 = 1 - SS_res / SS_tot` (uncentred without an intercept, as NIST and statsmodels).
    pub fn r_squared(&self) -> f64 {
        1.0 - self.scaled.ss_residual / self.scaled.ss_total
    }

    /// Adjusted `R^2 = 1 - (1 - R^2) (n - k) / (n - p)`, `k = 1` with an intercept, else 0.
    pub fn adj_r_squared(&self) -> f64 {
        adjusted_r_squared(
            self.r_squared(),
            self.n(),
            self.parameter_count(),
            self.basis.has_intercept(),
        )
    }

    /// `(X^T X)^-1`, row-major `p x p`.
    pub fn unscaled_covariance(&self) -> &[f64] {
        &self.unscaled_covariance
    }

    /// Coefficient covariance `s^2 (X^T X)^-1`, row-major `p x p`.
    pub fn covariance(&self) -> Vec<f64> {
        let p = self.parameter_count();
        let s2 = self.scaled_residual_variance();
        let factor: Vec<f64> = (0..p).map(|k| self.coefficient_factor(k)).collect();
        (0..p * p)
            .map(|i| self.scaled.unscaled_covariance[i] * s2 * factor[i / p] * factor[i % p])
            .collect()
    }

    /// Standard errors of the coefficients.
    pub fn std_errors(&self) -> Vec<f64> {
        let p = self.parameter_count();
        let s2 = self.scaled_residual_variance();
        (0..p)
            .map(|k| {
                (self.scaled.unscaled_covariance[k * p + k] * s2).sqrt()
                    * self.coefficient_factor(k)
            })
            .collect()
    }

    /// The power of two from coefficient `k` in scaled units to its value.
    fn coefficient_factor(&self, k: usize) -> f64 {
        self.scaled.coefficient_scale[k] * self.scaled.y_scale
    }

    /// The residuals in the scaled units of the fit, where their squares and higher powers
    /// cannot overflow; statistics that do not depend on the scale use these.
    pub(crate) fn scaled_residuals(&self) -> &[f64] {
        &self.scaled.residuals
    }

    /// `SS_reg / SS_res` in scaled units (finite where the sums themselves overflow).
    pub(crate) fn ss_ratio(&self) -> f64 {
        self.scaled.ss_regression / self.scaled.ss_residual
    }

    /// Whether the sums of squares are representable in `f64`: false for y near 1e308, where
    /// they overflow, or near 1e-300, where they underflow to 0.
    pub(crate) fn sums_of_squares_representable(&self) -> bool {
        [
            (self.ss_residual, self.scaled.ss_residual),
            (self.ss_total, self.scaled.ss_total),
            (self.ss_regression, self.scaled.ss_regression),
        ]
        .iter()
        .all(|&(ss, scaled)| ss.is_finite() && (ss > 0.0 || scaled == 0.0))
    }

    /// 2-norm condition number of the raw design `X` (largest over smallest singular value,
    /// as statsmodels' `condition_number`); for ill-conditioned designs it is only an
    /// estimate, being computed in f64 from `X` itself.
    pub fn condition_number(&self) -> f64 {
        self.condition_number
    }

    /// Refinement steps that improved the solution.
    pub fn refinement_steps(&self) -> usize {
        self.refinement_steps
    }

    /// PRESS: the sum of squared leave-one-out prediction errors `(r_i / (1 - h_i))^2`
    /// (infinite when an observation has leverage 1).
    pub fn press(&self) -> f64 {
        self.scaled_press() * self.scaled.y_scale * self.scaled.y_scale
    }

    fn scaled_press(&self) -> f64 {
        press_term_sum(&self.scaled.residuals, &self.leverage)
    }

    /// Leave-one-out root-mean-square prediction error `sqrt(PRESS / n)`.
    pub fn loo_rmse(&self) -> f64 {
        (self.scaled_press() / self.n() as f64).sqrt() * self.scaled.y_scale
    }

    /// Gaussian log-likelihood at the maximum-likelihood variance `SS_res / n`
    /// (`+inf` for an exact fit).
    pub fn log_likelihood(&self) -> f64 {
        let scaled_ms = self.scaled.ss_residual / self.n() as f64;
        let ms = scaled_ms * self.scaled.y_scale * self.scaled.y_scale;
        let ln_ms = if ms.is_normal() || ms == 0.0 && scaled_ms == 0.0 {
            ms.ln()
        } else {
            scaled_ms.ln() + 2.0 * self.scaled.y_scale.ln()
        };
        gaussian_log_likelihood(self.n(), ln_ms)
    }

    /// Akaike information criterion `-2 ln L + 2 p`, as statsmodels.
    pub fn aic(&self) -> f64 {
        information_criteria(self.log_likelihood(), self.parameter_count(), self.n()).0
    }

    /// Bayesian information criterion `-2 ln L + p ln n`, as statsmodels.
    pub fn bic(&self) -> f64 {
        information_criteria(self.log_likelihood(), self.parameter_count(), self.n()).1
    }

    /// The fitted mean at new regressors (one value for a polynomial), and the leverage-like
    /// factor `x0^T (X^T X)^-1 x0`, computed stably from the working `R`.
    ///
    /// # Errors
    /// [`StatsError::LengthMismatch`] for the wrong number of regressors,
    /// [`StatsError::NonFinite`] for NaN or infinite ones.
    pub fn mean_at(&self, regressors: &[f64]) -> Result<(f64, f64), StatsError> {
        let q = self.basis.regressor_count();
        if regressors.len() != q {
            return Err(StatsError::LengthMismatch {
                what: "regressors of a prediction".into(),
                expected: q,
                got: regressors.len(),
            });
        }
        check_finite("regressors of a prediction", regressors)?;
        let regressors: Vec<f64> = regressors
            .iter()
            .zip(&self.scaled.regressor_scale)
            .map(|(v, s)| v / s)
            .collect();
        let row = self.basis.exact_row(&regressors);
        let b: Vec<Dd> = self
            .scaled
            .coefficients
            .iter()
            .map(|&v| Dd::from_f64(v))
            .collect();
        let mean = dd::dot(&row, &b).to_f64() * self.scaled.y_scale;
        let w = self.working.row(&self.basis, &regressors);
        let mut v: Vec<f64> = self.pivot.iter().map(|&j| w[j]).collect();
        let factor = Factor {
            r: &self.r,
            pivot: &self.pivot,
            t: &[],
            p: self.parameter_count(),
        };
        factor.solve_rt(&mut v);
        Ok((mean, v.iter().map(|e| e * e).sum()))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn exact_cubic_is_recovered() {
        let x: Vec<f64> = (0..20).map(|i| 100.0 + 7.0 * i as f64).collect();
        let y: Vec<f64> = x
            .iter()
            .enumerate()
            .map(|(i, &v)| {
                3.0 - 0.5 * v + 2e-3 * v * v - 1e-6 * v * v * v
                    + if i % 2 == 0 { 1e-3 } else { -1e-3 }
            })
            .collect();
        let fit = fit_polynomial(&x, &y, 3, true).unwrap();
        // Independent check: the residual is orthogonal to every column of X.
        for k in 0..4 {
            let g: f64 = x
                .iter()
                .zip(fit.residuals())
                .map(|(v, r)| v.powi(k) * r)
                .sum();
            let scale: f64 = x.iter().map(|v| v.powi(k).abs()).sum::<f64>() * 1e-3;
            assert!(g.abs() < 1e-12 * scale, "k={k} g={g}");
        }
        assert_eq!(fit.names(), ["intercept", "x", "x^2", "x^3"]);
        assert_eq!(fit.df_residual(), 16);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]
        /// Integer data on an integer polynomial are exact in f64: the fit must recover the
        /// coefficients and report an exact fit.
        #[test]
        fn exact_integer_polynomials_are_recovered(
            coefs in proptest::collection::vec(-20i32..=20, 2..=6),
            n_extra in 1usize..20,
            offset in -15i32..15,
        ) {
            let degree = coefs.len() - 1;
            let x: Vec<f64> = (0..degree + 1 + n_extra).map(|i| f64::from(offset) + i as f64).collect();
            let y: Vec<f64> = x
                .iter()
                .map(|&v| coefs.iter().rev().fold(0.0, |acc, &c| acc * v + f64::from(c)))
                .collect();
            let fit = fit_polynomial(&x, &y, degree, true).unwrap();
            for (b, &c) in fit.coefficients().iter().zip(&coefs) {
                proptest::prop_assert!((b - f64::from(c)).abs() < 1e-9, "{b} vs {c}");
            }
            proptest::prop_assert_eq!(fit.ss_residual(), 0.0);
        }
    }

    #[test]
    fn constant_column_is_rank_deficient() {
        let x = [1.0, 2.0, 3.0, 4.0, 5.0];
        let c = [2.0; 5];
        let y = [1.0, 3.0, 2.0, 5.0, 4.0];
        let err = fit_linear(&[("x", &x), ("c", &c)], &y, true).unwrap_err();
        assert!(matches!(err, StatsError::RankDeficient { .. }), "{err}");
        let err = fit_polynomial(&[2.0; 5], &y, 1, true).unwrap_err();
        assert!(matches!(err, StatsError::RankDeficient { .. }), "{err}");
        let err = fit_polynomial(&x[..3], &y[..3], 2, true).unwrap_err();
        assert!(
            matches!(
                err,
                StatsError::TooFewPoints {
                    needed: 4,
                    got: 3,
                    ..
                }
            ),
            "{err}"
        );
        let err = fit_polynomial(&x, &[1.0, f64::NAN, 1.0, 1.0, 1.0], 1, true).unwrap_err();
        assert!(
            matches!(err, StatsError::NonFinite { index: 1, .. }),
            "{err}"
        );
    }

    #[test]
    fn pivot_order_reconstructs_the_working_design() {
        let x: Vec<f64> = (0..12).map(|i| (i as f64).sin() * 3.0).collect();
        let z: Vec<f64> = (0..12).map(|i| (i as f64 * 0.7).cos()).collect();
        let y: Vec<f64> = (0..12).map(|i| i as f64).collect();
        let fit = fit_linear(&[("x", &x), ("z", &z)], &y, true).unwrap();
        // mean_at at an observation reproduces the fitted value and the leverage.
        for i in 0..12 {
            let (m, h) = fit.mean_at(&[x[i], z[i]]).unwrap();
            assert!((m - fit.fitted()[i]).abs() < 1e-12);
            assert!(
                (h - fit.leverage()[i]).abs() < 1e-12,
                "{h} {}",
                fit.leverage()[i]
            );
        }
    }

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    /// A quadratic on [0, 2] with alternating noise, at unit scale.
    fn unit_quadratic() -> (Vec<f64>, Vec<f64>) {
        let x: Vec<f64> = (0..21).map(|i| f64::from(i) / 10.0).collect();
        let y = x
            .iter()
            .enumerate()
            .map(|(i, &v)| 3.0 - 2.0 * v + 0.5 * v * v + if i % 2 == 0 { 1e-3 } else { -1e-3 })
            .collect();
        (x, y)
    }

    /// y near 1e307, where sums of y and of squares overflow: the coefficients, their
    /// standard errors, the residual SD and R^2 are those of the unit-scale fit, scaled.
    #[test]
    fn y_near_the_top_of_the_range_fits_like_unit_y_scaled() {
        let (x, y) = unit_quadratic();
        let unit = fit_polynomial(&x, &y, 2, true).unwrap();
        let big: Vec<f64> = y.iter().map(|v| v * 1e307).collect();
        let fit = fit_polynomial(&x, &big, 2, true).unwrap();
        for (k, (b, se)) in fit.coefficients().iter().zip(fit.std_errors()).enumerate() {
            assert!(
                rel(*b, unit.coefficients()[k] * 1e307) < 1e-12,
                "b{k} = {b:e}"
            );
            assert!(
                rel(se, unit.std_errors()[k] * 1e307) < 1e-9,
                "se{k} = {se:e}"
            );
        }
        assert!(rel(fit.residual_sd(), unit.residual_sd() * 1e307) < 1e-9);
        assert!(rel(fit.loo_rmse(), unit.loo_rmse() * 1e307) < 1e-9);
        assert!((fit.r_squared() - unit.r_squared()).abs() < 1e-12);
        assert!(rel(fit.aic(), unit.aic() + 2.0 * 21.0 * 1e307f64.ln()) < 1e-12);
        let (mean, h) = fit.mean_at(&[1.5]).unwrap();
        let (unit_mean, unit_h) = unit.mean_at(&[1.5]).unwrap();
        assert!(rel(mean, unit_mean * 1e307) < 1e-12 && rel(h, unit_h) < 1e-12);
        // An exact polynomial times 1e307: the exact coefficients, scaled.
        let exact: Vec<f64> = x
            .iter()
            .map(|v| 1e307 * (3.0 - 2.0 * v + 0.5 * v * v))
            .collect();
        let fit = fit_polynomial(&x, &exact, 2, true).unwrap();
        for (b, want) in fit.coefficients().iter().zip([3.0, -2.0, 0.5]) {
            assert!(rel(*b, want * 1e307) < 1e-12, "{b:e}");
        }
        // The sums of squares (about 1e615) have no f64 value: the table says so.
        let err = fit.table(0.95, &[]).unwrap_err();
        assert!(err.to_string().contains("sums of squares"), "{err}");
    }

    /// x near 1e-300: a straight line's slope near 1e300 is representable and fitted like
    /// the unit-scale one; a quadratic's x^2 coefficient (about 1e600) is an error.
    #[test]
    fn x_near_the_bottom_of_the_range_fits_like_unit_x_scaled() {
        let (x, y) = unit_quadratic();
        let unit = fit_polynomial(&x, &y, 1, true).unwrap();
        let tiny: Vec<f64> = x.iter().map(|v| v * 1e-300).collect();
        let fit = fit_polynomial(&tiny, &y, 1, true).unwrap();
        assert!(rel(fit.coefficients()[0], unit.coefficients()[0]) < 1e-12);
        assert!(rel(fit.coefficients()[1], unit.coefficients()[1] * 1e300) < 1e-12);
        assert!(rel(fit.std_errors()[1], unit.std_errors()[1] * 1e300) < 1e-9);
        assert!(rel(fit.residual_sd(), unit.residual_sd()) < 1e-12);
        let (mean, _) = fit.mean_at(&[1.5e-300]).unwrap();
        assert!(rel(mean, unit.mean_at(&[1.5]).unwrap().0) < 1e-12);
        let table = fit.table(0.95, &[vec![1.5e-300]]).unwrap();
        assert!(
            table
                .coefficients
                .iter()
                .all(|c| c.std_error.is_finite() && c.p.is_finite())
        );
        assert!(table.f.is_finite() && table.condition_number.is_finite());
        let err = fit_polynomial(&tiny, &y, 2, true).unwrap_err();
        assert!(err.to_string().contains("'x^2'"), "{err}");
        // Several columns, one of them tiny, one huge.
        let huge: Vec<f64> = x.iter().map(|v| (v * 7.0).sin() * 1e300).collect();
        let fit = fit_linear(&[("tiny", &tiny), ("huge", &huge)], &y, true).unwrap();
        let unit_huge: Vec<f64> = huge.iter().map(|v| v * 1e-300).collect();
        let unit = fit_linear(&[("tiny", &x), ("huge", &unit_huge)], &y, true).unwrap();
        let scale = [1.0, 1e300, 1e-300];
        for (k, s) in scale.iter().enumerate() {
            assert!(rel(fit.coefficients()[k], unit.coefficients()[k] * s) < 1e-12);
            assert!(rel(fit.std_errors()[k], unit.std_errors()[k] * s) < 1e-9);
        }
    }
}
