//! Nonlinear least squares: one dense Levenberg–Marquardt with analytic Jacobians, and the
//! parameter covariance from the SVD of the Jacobian at the solution.
//!
//! # Method
//! Minimises `S(p) = sum_i r_i(p)^2` for a caller-supplied closure returning the residuals `r`
//! and their Jacobian `J = dr/dp` (an [`Evaluation`]; `J` row-major, `n x k`).
//! [`levenberg_marquardt`] works on a plain `Vec<f64>` (`p + delta`);
//! [`levenberg_marquardt_on`] on any state with a caller-supplied step (a pose with a rotation
//! stepped by composing a small rotation vector), with the same loop, rules and outputs.
//!
//! - **Marquardt scaling.** Every iteration scales the columns of `J` to unit norm,
//!   `J_s = J D^-1` with `D = diag(|J_:,c|)` (1 for an all-zero or non-finite column), so the
//!   damping, the step test and the rank test do not depend on the parameters' units.
//! - **Step.** The damped step solves `[J_s; sqrt(lambda) I] z = [-r; 0]` in the least-squares
//!   sense, by the thin SVD `J_s = U S V^T`: `z = -sum_i s_i / (s_i^2 + lambda) (u_i . r) v_i`,
//!   then `delta = D^-1 z`. This is the exact solution of the augmented system, and one SVD
//!   serves every `lambda` tried at the same point. A tall `J_s` is first reduced by
//!   Householder QR, `J_s = Q R`, and the SVD taken of the `k x k` triangle `R` (same singular
//!   values and `V`, with `u_i . r` from `Q^T r`), so the tall left factor is never formed; `J^T J` is never formed, so conditioning
//!   is that of `J`, not its square.
//! - **Damping.** Starts at [`NlsOptions::initial_damping`]; an accepted step (cost not
//!   increased, finite) divides it by 10 (floor 1e-12), a rejected one multiplies it by 10, with at
//!   most [`NlsOptions::max_trials_per_iteration`] trials per iteration. A trial point where the
//!   closure fails (for example a point behind a camera) counts as a rejected step.
//!
//! # Stopping rules (checked after each accepted step)
//! - [`Stop::CostDecrease`]: `(S_old - S_new) / S_old < cost_tolerance` (default 1e-15, about
//!   4.5 ulp: below it the change is round-off in the sum of squares, so further iterations
//!   cannot improve the fit). Near the minimum the cost excess is quadratic in the parameter
//!   error, so with noisy data the parameters it leaves are within about `1e-7` standard
//!   errors of the exact minimiser (the linear-model test checks `1e-6`).
//! - [`Stop::StepSize`]: `|D delta| < step_tolerance * (|D p| + step_tolerance)` (default 1e-12:
//!   the scaled parameters move by less than 1e-12 relative, far below any statistical
//!   uncertainty, and near the precision to which noise-free data can be recovered).
//! - [`Stop::NoDecrease`]: no damping in the allowed range lowers the cost: the cost is at its
//!   round-off floor, a minimum (or the residuals are already exactly zero).
//! - [`Stop::MaxIterations`]: the iteration budget ran out; the solution is returned with this
//!   reason so the caller decides whether that is an error ([`NlsSolution::converged`]).
//!
//! # Rank, condition and covariance
//! At the solution the thin SVD of the column-scaled Jacobian is kept ([`JacobianSvd`]). A
//! singular value counts as zero when `s_i <= rank_tolerance * s_max` (default 1e-9: with unit
//! columns, exact gauge freedoms sit at round-off, ~1e-15, while identifiable but correlated
//! directions of calibration problems sit at 1e-4 or above; the gap is wide either way).
//! The unscaled covariance `(J^T J)^+ = D^-1 V S^+^2 V^T D^-1` sums only the non-zero singular
//! values; the covariance is `s^2 (J^T J)^+` with `s^2 = RSS / (n - rank)`.
//!
//! # Example
//! ```
//! use laserprof_stats::nls::{Evaluation, NlsOptions, levenberg_marquardt};
//! // y = a exp(-b x), noise-free, from a poor start.
//! let x: Vec<f64> = (0..20).map(|i| 0.25 * i as f64).collect();
//! let y: Vec<f64> = x.iter().map(|x| 2.5 * (-0.7 * x).exp()).collect();
//! let fit = levenberg_marquardt(&[1.0, 0.1], &NlsOptions::default(), |p| {
//!     let mut e = Evaluation::zeros(x.len(), 2);
//!     for (i, (&xi, &yi)) in x.iter().zip(&y).enumerate() {
//!         let g = (-p[1] * xi).exp();
//!         e.residuals[i] = p[0] * g - yi;
//!         e.jacobian[2 * i] = g;
//!         e.jacobian[2 * i + 1] = -p[0] * xi * g;
//!     }
//!     Ok::<_, laserprof_stats::StatsError>(e)
//! })
//! .unwrap();
//! assert!(fit.converged());
//! assert!((fit.params[0] - 2.5).abs() < 1e-10 && (fit.params[1] - 0.7).abs() < 1e-10);
//! assert_eq!(fit.svd.rank(), 2);
//! ```

use faer::diag::Diag;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::householder::{
    apply_block_householder_sequence_transpose_on_the_left_in_place_scratch,
    apply_block_householder_sequence_transpose_on_the_left_in_place_with_conj,
};
use faer::linalg::qr::no_pivoting::factor::{
    qr_in_place, qr_in_place_scratch, recommended_block_size,
};
use faer::linalg::svd::{ComputeSvdVectors, svd, svd_scratch};
use faer::{Conj, Mat, Par};

use crate::StatsError;

/// Residuals and their Jacobian at one parameter vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// `r_i(p)`, `n` values.
    pub residuals: Vec<f64>,
    /// `dr_i / dp_c`, row-major `n x k`: element `(i, c)` at `i * k + c`.
    pub jacobian: Vec<f64>,
}

impl Evaluation {
    /// All-zero residuals (`n`) and Jacobian (`n x k`), to be filled in.
    #[must_use]
    pub fn zeros(n: usize, k: usize) -> Self {
        Self {
            residuals: vec![0.0; n],
            jacobian: vec![0.0; n * k],
        }
    }
}

/// Settings of [`levenberg_marquardt`]; see the module docs for why the defaults are what
/// they are.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NlsOptions {
    /// Most iterations (accepted or finally rejected steps). Default 200.
    pub max_iterations: usize,
    /// Stop when the relative cost decrease of an accepted step is below this. Default 1e-15.
    pub cost_tolerance: f64,
    /// Stop when the scaled step is below this relative to the scaled parameters. Default 1e-12.
    pub step_tolerance: f64,
    /// Damping `lambda` at the start (in the column-scaled problem). Default 1e-3.
    pub initial_damping: f64,
    /// Most damped steps tried at one point (each rejection multiplies `lambda` by 10) before
    /// stopping with [`Stop::NoDecrease`]. Default 30.
    pub max_trials_per_iteration: usize,
    /// Relative singular-value threshold for the rank at the solution. Default 1e-9.
    pub rank_tolerance: f64,
}

impl Default for NlsOptions {
    fn default() -> Self {
        Self {
            max_iterations: 200,
            cost_tolerance: 1e-15,
            step_tolerance: 1e-12,
            initial_damping: 1e-3,
            max_trials_per_iteration: 30,
            rank_tolerance: 1e-9,
        }
    }
}

/// Why [`levenberg_marquardt`] stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// The relative cost decrease fell below [`NlsOptions::cost_tolerance`].
    CostDecrease,
    /// The scaled step fell below [`NlsOptions::step_tolerance`].
    StepSize,
    /// No damping lowered the cost: the cost is at its floor.
    NoDecrease,
    /// [`NlsOptions::max_iterations`] were used up before a convergence test passed.
    MaxIterations,
}

/// The thin SVD `J D^-1 = U S V^T` of a column-scaled Jacobian, with its numerical rank; the
/// source of the rank, condition number and covariance.
#[derive(Debug, Clone, PartialEq)]
pub struct JacobianSvd {
    rows: usize,
    /// Column norms `D` (1 for an all-zero or non-finite column).
    scale: Vec<f64>,
    /// Singular values, non-increasing, `min(n, k)` of them.
    singular_values: Vec<f64>,
    /// `V`, row-major `k x min(n, k)`.
    v: Vec<f64>,
    rank: usize,
    rank_tolerance: f64,
}

impl JacobianSvd {
    /// Decomposes the row-major `n x k` Jacobian `jacobian` (`n = jacobian.len() / k`).
    ///
    /// # Errors
    /// [`StatsError::LengthMismatch`] when `jacobian.len()` is not a multiple of `k`;
    /// [`StatsError::NonFinite`] for a NaN or infinite element; [`StatsError::InvalidArgument`]
    /// for `k = 0` or a `rank_tolerance` outside `[0, 1)`; [`StatsError::Nonlinear`] if the SVD
    /// does not converge.
    pub fn new(jacobian: &[f64], k: usize, rank_tolerance: f64) -> Result<Self, StatsError> {
        decompose(jacobian, k, rank_tolerance, &[]).map(|(svd, _)| svd)
    }

    /// Number of rows `n` of the Jacobian.
    #[must_use]
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of parameters `k`.
    #[must_use]
    pub fn columns(&self) -> usize {
        self.scale.len()
    }

    /// Singular values of the column-scaled Jacobian, non-increasing (`min(n, k)` of them).
    #[must_use]
    pub fn singular_values(&self) -> &[f64] {
        &self.singular_values
    }

    /// Column norms `D` used for the scaling.
    #[must_use]
    pub fn column_scale(&self) -> &[f64] {
        &self.scale
    }

    /// Numerical rank: singular values above `rank_tolerance * s_max`.
    #[must_use]
    pub fn rank(&self) -> usize {
        self.rank
    }

    /// The relative tolerance the rank was counted with.
    #[must_use]
    pub fn rank_tolerance(&self) -> f64 {
        self.rank_tolerance
    }

    /// Condition number `s_max / s_min` of the column-scaled Jacobian; infinite when it has
    /// fewer rows than columns or a zero singular value.
    #[must_use]
    pub fn condition(&self) -> f64 {
        let k = self.columns();
        match (self.singular_values.first(), self.singular_values.last()) {
            (Some(&max), Some(&min)) if self.singular_values.len() == k && min > 0.0 => max / min,
            _ => f64::INFINITY,
        }
    }

    /// Residual degrees of freedom `n - rank` (saturating at 0).
    #[must_use]
    pub fn dof(&self) -> usize {
        self.rows.saturating_sub(self.rank)
    }

    /// `(J^T J)^+`, row-major `k x k`, from the SVD over the non-zero singular values only
    /// (the minimum-norm pseudo-inverse in the scaled parameters, mapped back by `D^-1`).
    #[must_use]
    pub fn unscaled_covariance(&self) -> Vec<f64> {
        let k = self.columns();
        let m = self.singular_values.len();
        let mut cov = vec![0.0; k * k];
        for (i, &s) in self.singular_values.iter().enumerate().take(self.rank) {
            let w = 1.0 / (s * s);
            for a in 0..k {
                let va = self.v[a * m + i] / self.scale[a];
                for b in 0..k {
                    cov[a * k + b] += w * va * self.v[b * m + i] / self.scale[b];
                }
            }
        }
        cov
    }

    /// `s^2 (J^T J)^+` with `s^2 = rss / (n - rank)`, row-major `k x k`; NaN throughout when
    /// `n = rank` (no degrees of freedom).
    #[must_use]
    pub fn covariance(&self, rss: f64) -> Vec<f64> {
        let dof = self.dof();
        let s2 = if dof > 0 { rss / dof as f64 } else { f64::NAN };
        self.unscaled_covariance()
            .into_iter()
            .map(|x| x * s2)
            .collect()
    }
}

/// The SVD of the column-scaled Jacobian and, when `project` has one value per row, `U^T project`
/// (the residuals' coordinates that the LM step needs, from the same factorisation).
fn decompose(
    jacobian: &[f64],
    k: usize,
    rank_tolerance: f64,
    project: &[f64],
) -> Result<(JacobianSvd, Vec<f64>), StatsError> {
    if k == 0 {
        return Err(StatsError::InvalidArgument(
            "a Jacobian needs at least one column".into(),
        ));
    }
    if !(0.0..1.0).contains(&rank_tolerance) {
        return Err(StatsError::InvalidArgument(format!(
            "rank tolerance must be in [0, 1), got {rank_tolerance}"
        )));
    }
    let rows = jacobian.len() / k;
    if rows == 0 {
        return Err(StatsError::TooFewPoints {
            what: "a Jacobian".into(),
            needed: 1,
            got: 0,
        });
    }
    if rows * k != jacobian.len() {
        return Err(StatsError::LengthMismatch {
            what: format!("Jacobian with {k} columns (row-major)"),
            expected: (rows + 1) * k,
            got: jacobian.len(),
        });
    }
    if let Some((index, &value)) = jacobian.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(StatsError::NonFinite {
            what: "Jacobian (row-major)".into(),
            index,
            value,
        });
    }
    let scale = column_scale(jacobian, k);
    let scaled = Mat::<f64>::from_fn(rows, k, |i, c| jacobian[i * k + c] / scale[c]);
    // On the calling thread: callers parallelise over whole fits (batches, Monte Carlo draws),
    // and faer's own rayon tasks would queue behind theirs in the shared pool.
    let par = Par::Seq;
    // A tall Jacobian is reduced to its k x k triangle first, `J_s = Q R`: `J_s` and `R` have
    // the same singular values and right vectors, and `U^T r = U_R^T (Q^T r)[..k]`, so the
    // tall `n x k` left factor is never formed (it was most of the cost for thousands of rows).
    let (square, projected) = if rows > k {
        triangular_factor(scaled, project, par)
    } else {
        (scaled, project.to_vec())
    };
    let n_square = square.nrows();
    let m = n_square.min(k);
    let (mut u, mut v_mat, mut s) = (Mat::zeros(n_square, m), Mat::zeros(k, m), Diag::zeros(m));
    let thin = ComputeSvdVectors::Thin;
    let mut scratch = MemBuffer::new(svd_scratch::<f64>(
        n_square,
        k,
        thin,
        thin,
        par,
        Default::default(),
    ));
    svd(
        square.as_ref(),
        s.as_mut(),
        Some(u.as_mut()),
        Some(v_mat.as_mut()),
        par,
        MemStack::new(&mut scratch),
        Default::default(),
    )
    .map_err(|e| StatsError::Nonlinear(format!("SVD of the Jacobian failed: {e:?}")))?;
    let s = s.column_vector();
    let singular_values: Vec<f64> = (0..m).map(|i| s[i]).collect();
    let mut v = vec![0.0; k * m];
    for a in 0..k {
        for i in 0..m {
            v[a * m + i] = v_mat[(a, i)];
        }
    }
    let s_max = singular_values.first().copied().unwrap_or(0.0);
    let rank = singular_values
        .iter()
        .filter(|&&x| x > rank_tolerance * s_max)
        .count();
    let utr = if project.len() == rows {
        (0..m)
            .map(|i| (0..n_square).map(|row| u[(row, i)] * projected[row]).sum())
            .collect()
    } else {
        Vec::new()
    };
    let decomposition = JacobianSvd {
        rows,
        scale,
        singular_values,
        v,
        rank,
        rank_tolerance,
    };
    Ok((decomposition, utr))
}

/// Householder QR of the tall `scaled` (`n x k`, `n > k`): the `k x k` upper triangle `R` and,
/// when `project` has one value per row, the first `k` values of `Q^T project` (else empty).
fn triangular_factor(mut scaled: Mat<f64>, project: &[f64], par: Par) -> (Mat<f64>, Vec<f64>) {
    let (rows, k) = (scaled.nrows(), scaled.ncols());
    let block = recommended_block_size::<f64>(rows, k);
    let mut coefficients = Mat::<f64>::zeros(block, k);
    let mut scratch = MemBuffer::new(StackReq::any_of(&[
        qr_in_place_scratch::<f64>(rows, k, block, par, Default::default()),
        apply_block_householder_sequence_transpose_on_the_left_in_place_scratch::<f64>(
            rows, block, 1,
        ),
    ]));
    qr_in_place(
        scaled.as_mut(),
        coefficients.as_mut(),
        par,
        MemStack::new(&mut scratch),
        Default::default(),
    );
    let r = Mat::from_fn(k, k, |i, j| if i <= j { scaled[(i, j)] } else { 0.0 });
    let projected = if project.len() == rows {
        let mut column = Mat::from_fn(rows, 1, |i, _| project[i]);
        apply_block_householder_sequence_transpose_on_the_left_in_place_with_conj(
            scaled.as_ref(),
            coefficients.as_ref(),
            Conj::No,
            column.as_mut(),
            par,
            MemStack::new(&mut scratch),
        );
        (0..k).map(|i| column[(i, 0)]).collect()
    } else {
        Vec::new()
    };
    (r, projected)
}

/// A converged (or budget-exhausted, see [`NlsSolution::stop`]) Levenberg–Marquardt fit.
///
/// `P` is the parameter state: `Vec<f64>` from [`levenberg_marquardt`], the caller's own type
/// from [`levenberg_marquardt_on`].
#[derive(Debug, Clone, PartialEq)]
pub struct NlsSolution<P = Vec<f64>> {
    /// Parameters at the solution.
    pub params: P,
    /// Residuals at the solution.
    pub residuals: Vec<f64>,
    /// Jacobian at the solution, row-major `n x k`.
    pub jacobian: Vec<f64>,
    /// Outer iterations taken.
    pub iterations: usize,
    /// Why the iteration stopped.
    pub stop: Stop,
    /// SVD of the column-scaled Jacobian at the solution: rank, condition, covariance.
    pub svd: JacobianSvd,
}

impl<P> NlsSolution<P> {
    /// Whether a convergence test passed (anything but [`Stop::MaxIterations`]).
    #[must_use]
    pub fn converged(&self) -> bool {
        self.stop != Stop::MaxIterations
    }

    /// Residual sum of squares.
    #[must_use]
    pub fn rss(&self) -> f64 {
        sum_of_squares(&self.residuals)
    }

    /// Numerical rank of the Jacobian at the solution ([`JacobianSvd::rank`]).
    #[must_use]
    pub fn rank(&self) -> usize {
        self.svd.rank()
    }

    /// Condition number of the column-scaled Jacobian at the solution.
    #[must_use]
    pub fn condition(&self) -> f64 {
        self.svd.condition()
    }

    /// `s^2 = RSS / (n - rank)`; NaN with no degrees of freedom.
    #[must_use]
    pub fn residual_variance(&self) -> f64 {
        let dof = self.svd.dof();
        if dof > 0 {
            self.rss() / dof as f64
        } else {
            f64::NAN
        }
    }

    /// Parameter covariance `s^2 (J^T J)^+`, row-major `k x k`.
    #[must_use]
    pub fn covariance(&self) -> Vec<f64> {
        self.svd.covariance(self.rss())
    }

    /// `(J^T J)^+`, row-major `k x k`, for callers with a known residual variance.
    #[must_use]
    pub fn unscaled_covariance(&self) -> Vec<f64> {
        self.svd.unscaled_covariance()
    }

    /// Standard errors, the square roots of the covariance diagonal.
    #[must_use]
    pub fn std_errors(&self) -> Vec<f64> {
        let k = self.svd.columns();
        let cov = self.covariance();
        (0..k).map(|c| cov[c * k + c].sqrt()).collect()
    }
}

/// Minimises `sum r_i(p)^2` from `start` by Levenberg–Marquardt (see the module docs).
///
/// `eval(p)` returns the residuals and row-major Jacobian at `p`. The caller's error type `E`
/// passes through unchanged; the solver's own failures are [`StatsError`]s converted by
/// `From`.
///
/// # Errors
/// The closure's error at the starting point, or at a trial point when every damping tried
/// there failed; [`StatsError::NonFinite`] for a non-finite start, or non-finite residuals or
/// Jacobian at the start; [`StatsError::LengthMismatch`] when an evaluation has the wrong
/// shape; [`StatsError::InvalidArgument`] for an empty `start` or invalid options;
/// [`StatsError::Nonlinear`] when an SVD fails.
pub fn levenberg_marquardt<E, F>(
    start: &[f64],
    options: &NlsOptions,
    mut eval: F,
) -> Result<NlsSolution, E>
where
    E: From<StatsError>,
    F: FnMut(&[f64]) -> Result<Evaluation, E>,
{
    check_options(options)?;
    let k = start.len();
    if k == 0 {
        return Err(StatsError::InvalidArgument("no parameters to fit".into()).into());
    }
    if let Some((index, &value)) = start.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(StatsError::NonFinite {
            what: "starting parameter".into(),
            index,
            value,
        }
        .into());
    }
    let scaled_norm = |p: &Vec<f64>, scale: &[f64]| {
        p.iter()
            .zip(scale)
            .map(|(x, d)| (x * d) * (x * d))
            .sum::<f64>()
            .sqrt()
    };
    let add = |p: &Vec<f64>, delta: &[f64]| {
        let trial: Vec<f64> = p.iter().zip(delta).map(|(x, d)| x + d).collect();
        trial.iter().all(|x| x.is_finite()).then_some(trial)
    };
    minimise(start.to_vec(), k, options, add, scaled_norm, |p| eval(p))
}

/// Levenberg–Marquardt over a parameter state `P` that is not a plain vector (poses with
/// rotations, for example): `retract(p, delta)` applies a step `delta` of the `k` local
/// coordinates the Jacobian is taken in (for a rotation, a small rotation vector composed with
/// it), and `eval(p)` returns residuals and the `n x k` Jacobian in those coordinates.
///
/// Everything else is as in [`levenberg_marquardt`], except the step rule, which has no
/// parameter vector to be relative to and is absolute: `|D delta| < step_tolerance`, where
/// `D delta` is in residual units (it bounds the first-order change of the residuals).
///
/// # Errors
/// As [`levenberg_marquardt`]; [`StatsError::InvalidArgument`] for `k = 0`.
pub fn levenberg_marquardt_on<P, E, F, A>(
    start: P,
    k: usize,
    options: &NlsOptions,
    mut retract: A,
    eval: F,
) -> Result<NlsSolution<P>, E>
where
    E: From<StatsError>,
    F: FnMut(&P) -> Result<Evaluation, E>,
    A: FnMut(&P, &[f64]) -> P,
{
    check_options(options)?;
    if k == 0 {
        return Err(StatsError::InvalidArgument("no parameters to fit".into()).into());
    }
    minimise(
        start,
        k,
        options,
        |p: &P, delta: &[f64]| Some(retract(p, delta)),
        |_: &P, _: &[f64]| 1.0 - options.step_tolerance,
        eval,
    )
}

/// The LM loop shared by both entry points. `step` returns the trial state (`None` when it is
/// not finite); `scaled_size` gives `|D p|` for the step rule.
fn minimise<P, E, F, S, N>(
    start: P,
    k: usize,
    options: &NlsOptions,
    mut step: S,
    scaled_size: N,
    mut eval: F,
) -> Result<NlsSolution<P>, E>
where
    E: From<StatsError>,
    F: FnMut(&P) -> Result<Evaluation, E>,
    S: FnMut(&P, &[f64]) -> Option<P>,
    N: Fn(&P, &[f64]) -> f64,
{
    let mut p = start;
    let mut at = eval(&p)?;
    let n = at.residuals.len();
    check_shape(&at, n, k)?;
    if let Some((index, &value)) = at
        .residuals
        .iter()
        .enumerate()
        .find(|(_, v)| !v.is_finite())
    {
        return Err(StatsError::NonFinite {
            what: "residual at the starting point".into(),
            index,
            value,
        }
        .into());
    }
    let mut cost = sum_of_squares(&at.residuals);
    let mut lambda = options.initial_damping;
    let mut iterations = 0;
    let mut stop = Stop::MaxIterations;
    while iterations < options.max_iterations {
        iterations += 1;
        // Non-finite Jacobians are rejected here (at the start) and never accepted later.
        let (svd, utr) = decompose(&at.jacobian, k, options.rank_tolerance, &at.residuals)?;
        let m = svd.singular_values.len();
        let scaled_p_norm = scaled_size(&p, &svd.scale);
        let mut accepted = None;
        let mut last_error = None;
        for _ in 0..options.max_trials_per_iteration {
            let coeff: Vec<f64> = svd
                .singular_values
                .iter()
                .zip(&utr)
                .map(|(&s, &ur)| -s / (s * s + lambda) * ur)
                .collect();
            let z: Vec<f64> = (0..k)
                .map(|a| (0..m).map(|i| svd.v[a * m + i] * coeff[i]).sum())
                .collect();
            let delta: Vec<f64> = z.iter().zip(&svd.scale).map(|(zi, d)| zi / d).collect();
            if let Some(trial) = step(&p, &delta) {
                match eval(&trial) {
                    Ok(e) => {
                        check_shape(&e, n, k)?;
                        let trial_cost = sum_of_squares(&e.residuals);
                        let finite_jacobian = e.jacobian.iter().all(|x| x.is_finite());
                        if trial_cost.is_finite() && finite_jacobian && trial_cost <= cost {
                            let z_norm = sum_of_squares(&z).sqrt();
                            accepted = Some((trial, e, trial_cost, z_norm));
                            last_error = None;
                            break;
                        }
                        last_error = None;
                    }
                    Err(err) => last_error = Some(err),
                }
            }
            lambda *= 10.0;
        }
        let Some((trial, e, trial_cost, z_norm)) = accepted else {
            if let Some(err) = last_error {
                return Err(err);
            }
            stop = Stop::NoDecrease;
            break;
        };
        let rel_decrease = (cost - trial_cost) / cost.max(f64::MIN_POSITIVE);
        p = trial;
        at = e;
        cost = trial_cost;
        lambda = (lambda / 10.0).max(1e-12);
        if rel_decrease < options.cost_tolerance {
            stop = Stop::CostDecrease;
            break;
        }
        if z_norm < options.step_tolerance * (scaled_p_norm + options.step_tolerance) {
            stop = Stop::StepSize;
            break;
        }
    }
    let svd = JacobianSvd::new(&at.jacobian, k, options.rank_tolerance)?;
    Ok(NlsSolution {
        params: p,
        residuals: at.residuals,
        jacobian: at.jacobian,
        iterations,
        stop,
        svd,
    })
}

fn check_options(o: &NlsOptions) -> Result<(), StatsError> {
    let non_negative = |x: f64| x.is_finite() && x >= 0.0;
    let valid = non_negative(o.cost_tolerance)
        && non_negative(o.step_tolerance)
        && o.initial_damping.is_finite()
        && o.initial_damping > 0.0
        && (0.0..1.0).contains(&o.rank_tolerance);
    if !valid {
        return Err(StatsError::InvalidArgument(format!(
            "NLS options need finite non-negative tolerances, a positive initial damping and a rank tolerance in [0, 1); got {o:?}"
        )));
    }
    Ok(())
}

fn check_shape(e: &Evaluation, n: usize, k: usize) -> Result<(), StatsError> {
    if e.residuals.len() != n {
        return Err(StatsError::LengthMismatch {
            what: "residuals (the count must not change between evaluations)".into(),
            expected: n,
            got: e.residuals.len(),
        });
    }
    if e.jacobian.len() != n * k {
        return Err(StatsError::LengthMismatch {
            what: format!("Jacobian ({n} residuals x {k} parameters, row-major)"),
            expected: n * k,
            got: e.jacobian.len(),
        });
    }
    Ok(())
}

fn sum_of_squares(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum()
}

/// Column norms of a row-major `n x k` matrix, 1 where a column is all zero or not finite.
fn column_scale(jacobian: &[f64], k: usize) -> Vec<f64> {
    (0..k)
        .map(|c| {
            let norm = jacobian
                .iter()
                .skip(c)
                .step_by(k)
                .map(|x| x * x)
                .sum::<f64>()
                .sqrt();
            if norm > 0.0 && norm.is_finite() {
                norm
            } else {
                1.0
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit_linear;

    fn fit<F>(start: &[f64], model: F) -> NlsSolution
    where
        F: FnMut(&[f64]) -> Result<Evaluation, StatsError>,
    {
        levenberg_marquardt(start, &NlsOptions::default(), model).unwrap()
    }

    /// `y = a exp(-b x) + c`, noise-free, recovered from a start far off in `b`.
    #[test]
    fn recovers_an_exponential_decay_exactly() {
        let x: Vec<f64> = (0..20).map(|i| 0.3 * f64::from(i)).collect();
        let y: Vec<f64> = x.iter().map(|x| 2.0 * (-0.7 * x).exp() + 0.5).collect();
        let sol = fit(&[1.0, 0.1, 0.0], |p| {
            let mut e = Evaluation::zeros(x.len(), 3);
            for (i, (&xi, &yi)) in x.iter().zip(&y).enumerate() {
                let g = (-p[1] * xi).exp();
                e.residuals[i] = p[0] * g + p[2] - yi;
                e.jacobian[3 * i..3 * i + 3].copy_from_slice(&[g, -p[0] * xi * g, 1.0]);
            }
            Ok(e)
        });
        assert!(sol.converged(), "{:?}", sol.stop);
        for (got, want) in sol.params.iter().zip([2.0, 0.7, 0.5]) {
            assert!((got - want).abs() < 1e-10, "{:?}", sol.params);
        }
        assert_eq!(sol.rank(), 3);
        assert!(sol.rss() < 1e-24);
        assert!(sol.condition().is_finite() && sol.condition() > 1.0);
    }

    /// A rational function `y = (b1 + b2 x) / (1 + b3 x)` (the Thurber/MGH09 family), with
    /// parameters of very different sizes so the column scaling matters.
    #[test]
    fn recovers_a_rational_function_exactly() {
        let truth = [1.2e3, 3.5e2, 0.04];
        let x: Vec<f64> = (0..25).map(|i| 0.5 + 2.0 * f64::from(i)).collect();
        let model = |p: &[f64], x: f64| (p[0] + p[1] * x) / (1.0 + p[2] * x);
        let y: Vec<f64> = x.iter().map(|&x| model(&truth, x)).collect();
        let sol = fit(&[1.0e3, 1.0e2, 0.1], |p| {
            let mut e = Evaluation::zeros(x.len(), 3);
            for (i, (&xi, &yi)) in x.iter().zip(&y).enumerate() {
                let den = 1.0 + p[2] * xi;
                let f = model(p, xi);
                e.residuals[i] = f - yi;
                e.jacobian[3 * i..3 * i + 3].copy_from_slice(&[1.0 / den, xi / den, -xi * f / den]);
            }
            Ok(e)
        });
        assert!(sol.converged(), "{:?}", sol.stop);
        for (got, want) in sol.params.iter().zip(truth) {
            assert!(((got - want) / want).abs() < 1e-10, "{:?}", sol.params);
        }
    }

    /// On a linear model the LM covariance must equal the QR fit's `s^2 (X^T X)^-1`.
    #[test]
    fn covariance_matches_the_qr_linear_fit() {
        let x: Vec<f64> = (0..15).map(|i| 10.0 + f64::from(i)).collect();
        let x2: Vec<f64> = x.iter().map(|v| v * v).collect();
        // Deterministic "noise" so s^2 > 0.
        let y: Vec<f64> = x
            .iter()
            .enumerate()
            .map(|(i, v)| 3.0 - 0.2 * v + 0.01 * v * v + 0.05 * ((i * 7 % 5) as f64 - 2.0))
            .collect();
        let qr = fit_linear(&[("x", &x), ("x2", &x2)], &y, true).unwrap();
        let sol = fit(&[0.0, 0.0, 0.0], |p| {
            let mut e = Evaluation::zeros(x.len(), 3);
            for i in 0..x.len() {
                e.residuals[i] = p[0] + p[1] * x[i] + p[2] * x2[i] - y[i];
                e.jacobian[3 * i..3 * i + 3].copy_from_slice(&[1.0, x[i], x2[i]]);
            }
            Ok(e)
        });
        // The cost rule stops once a step lowers the cost by < 1e-15 relatively, which leaves a
        // parameter error far below one standard error (the cost excess is quadratic in it).
        let se_qr = qr.std_errors();
        for ((a, b), se) in sol.params.iter().zip(qr.coefficients()).zip(&se_qr) {
            assert!((a - b).abs() <= 1e-6 * se, "{a} vs {b} (SE {se})");
        }
        let cov_qr = qr.covariance();
        // Relative to each element's natural scale sqrt(C_aa C_bb).
        let cov_nls = sol.covariance();
        for a in 0..3 {
            for b in 0..3 {
                let nat = (cov_qr[a * 3 + a] * cov_qr[b * 3 + b]).sqrt();
                let d = (cov_nls[a * 3 + b] - cov_qr[a * 3 + b]).abs() / nat;
                assert!(d < 1e-10, "({a},{b}): {d:e}");
            }
        }
        assert_eq!(sol.svd.dof(), 12);
        let se = sol.std_errors();
        assert!((se[1] - cov_qr[4].sqrt()).abs() < 1e-10 * se[1]);
    }

    /// `y = (a + b) x`: only `a + b` is identifiable. The rank is 1 and the covariance is the
    /// minimum-norm one: `Var(a) = Var(b) = Cov(a, b) = Var(a + b) / 4`.
    #[test]
    fn a_gauge_freedom_lowers_the_rank() {
        let x = [1.0, 2.0, 3.0, 4.0, 5.0];
        let y = [2.1, 3.9, 6.2, 7.8, 10.1];
        let sol = fit(&[0.0, 0.0], |p| {
            let mut e = Evaluation::zeros(x.len(), 2);
            for i in 0..x.len() {
                e.residuals[i] = (p[0] + p[1]) * x[i] - y[i];
                e.jacobian[2 * i..2 * i + 2].copy_from_slice(&[x[i], x[i]]);
            }
            Ok(e)
        });
        assert_eq!(sol.rank(), 1);
        assert!(sol.rank() < sol.params.len());
        assert!(sol.condition() > 1e12);
        assert_eq!(sol.svd.dof(), 4);
        let slope = qr_slope_through_origin(&x, &y);
        assert!((sol.params[0] + sol.params[1] - slope).abs() < 1e-12);
        let sxx: f64 = x.iter().map(|v| v * v).sum();
        let var_sum = sol.rss() / 4.0 / sxx;
        let cov = sol.covariance();
        for c in cov {
            assert!(
                (c - var_sum / 4.0).abs() < 1e-10 * var_sum,
                "{c} vs {}",
                var_sum / 4.0
            );
        }
    }

    fn qr_slope_through_origin(x: &[f64], y: &[f64]) -> f64 {
        fit_linear(&[("x", x)], y, false).unwrap().coefficients()[0]
    }

    #[derive(Debug, PartialEq)]
    enum CallerError {
        Sensor(String),
        Stats(StatsError),
    }

    impl From<StatsError> for CallerError {
        fn from(e: StatsError) -> Self {
            Self::Stats(e)
        }
    }

    #[test]
    fn a_failing_closure_returns_its_own_error() {
        let err = levenberg_marquardt(&[1.0], &NlsOptions::default(), |_p: &[f64]| {
            Err::<Evaluation, _>(CallerError::Sensor("no data".into()))
        })
        .unwrap_err();
        assert_eq!(err, CallerError::Sensor("no data".into()));
        // Failing everywhere except the start: the error of the last trial comes back.
        let mut calls = 0;
        let err = levenberg_marquardt(&[1.0], &NlsOptions::default(), |p: &[f64]| {
            calls += 1;
            if calls == 1 {
                Ok(Evaluation {
                    residuals: vec![p[0] - 3.0],
                    jacobian: vec![1.0],
                })
            } else {
                Err(CallerError::Sensor(format!("call {calls}")))
            }
        })
        .unwrap_err();
        assert_eq!(err, CallerError::Sensor("call 31".into()));
    }

    /// A closure that fails on part of the domain (here `p < -1`, like a point behind a camera)
    /// makes those trials rejected steps, not a failed fit. Gauss-Newton on `atan(p)` from 2
    /// overshoots to -3.5, so the first trials do fail.
    #[test]
    fn trial_failures_are_rejected_steps() {
        let mut failures = 0;
        let sol = levenberg_marquardt(&[2.0], &NlsOptions::default(), |p: &[f64]| {
            if p[0] < -1.0 {
                failures += 1;
                return Err(CallerError::Sensor("behind the camera".into()));
            }
            Ok(Evaluation {
                residuals: vec![p[0].atan()],
                jacobian: vec![1.0 / (1.0 + p[0] * p[0])],
            })
        })
        .unwrap();
        assert!(failures > 0);
        assert!(sol.params[0].abs() < 1e-12, "{:?}", sol.params);
    }

    #[test]
    fn non_finite_input_is_a_clean_error() {
        let ok = |p: &[f64]| {
            Ok::<_, StatsError>(Evaluation {
                residuals: vec![p[0] - 1.0, p[0] - 2.0],
                jacobian: vec![1.0, 1.0],
            })
        };
        let opts = NlsOptions::default();
        assert!(matches!(
            levenberg_marquardt(&[f64::NAN], &opts, ok),
            Err(StatsError::NonFinite { index: 0, .. })
        ));
        let nan_residual = |_p: &[f64]| {
            Ok::<_, StatsError>(Evaluation {
                residuals: vec![0.0, f64::NAN],
                jacobian: vec![1.0, 1.0],
            })
        };
        let err = levenberg_marquardt(&[0.0], &opts, nan_residual).unwrap_err();
        assert!(
            matches!(err, StatsError::NonFinite { index: 1, .. }),
            "{err}"
        );
        assert!(err.to_string().contains("residual at the starting point"));
        let nan_jacobian = |p: &[f64]| {
            Ok::<_, StatsError>(Evaluation {
                residuals: vec![p[0], p[0]],
                jacobian: vec![1.0, f64::INFINITY],
            })
        };
        assert!(matches!(
            levenberg_marquardt(&[0.0], &opts, nan_jacobian),
            Err(StatsError::NonFinite { index: 1, .. })
        ));
    }

    #[test]
    fn bad_shapes_and_options_are_errors() {
        let wrong = |_p: &[f64]| {
            Ok::<_, StatsError>(Evaluation {
                residuals: vec![0.0, 1.0],
                jacobian: vec![1.0, 1.0, 1.0],
            })
        };
        assert!(matches!(
            levenberg_marquardt(&[0.0, 0.0], &NlsOptions::default(), wrong),
            Err(StatsError::LengthMismatch {
                expected: 4,
                got: 3,
                ..
            })
        ));
        let ok = |p: &[f64]| {
            Ok::<_, StatsError>(Evaluation {
                residuals: vec![p[0]],
                jacobian: vec![1.0],
            })
        };
        let bad = NlsOptions {
            rank_tolerance: 1.5,
            ..NlsOptions::default()
        };
        assert!(matches!(
            levenberg_marquardt(&[0.0], &bad, ok),
            Err(StatsError::InvalidArgument(_))
        ));
        assert!(matches!(
            levenberg_marquardt(&[], &NlsOptions::default(), ok),
            Err(StatsError::InvalidArgument(_))
        ));
        assert!(JacobianSvd::new(&[1.0, 2.0, 3.0], 2, 1e-9).is_err());
    }

    /// One iteration on a problem that needs several reports the budget, not convergence.
    #[test]
    fn the_iteration_budget_is_reported() {
        let opts = NlsOptions {
            max_iterations: 1,
            ..NlsOptions::default()
        };
        let sol = levenberg_marquardt(&[10.0], &opts, |p: &[f64]| {
            Ok::<_, StatsError>(Evaluation {
                residuals: vec![p[0].exp() - 2.0],
                jacobian: vec![p[0].exp()],
            })
        })
        .unwrap();
        assert_eq!(sol.stop, Stop::MaxIterations);
        assert!(!sol.converged());
        assert_eq!(sol.iterations, 1);
    }

    /// Covariance from the SVD agrees with the explicit inverse on a well-conditioned Jacobian
    /// whose columns differ in scale by 1e6.
    #[test]
    fn jacobian_svd_inverts_the_gram_matrix() {
        let j = [1.0, 2.0e6, 0.5, -1.0e6, 2.0, 3.0e6];
        let svd = JacobianSvd::new(&j, 2, 1e-9).unwrap();
        assert_eq!((svd.rows(), svd.columns(), svd.rank()), (3, 2, 2));
        let g = [
            1.0 + 0.25 + 4.0,
            2.0e6 - 0.5e6 + 6.0e6,
            2.0e6 - 0.5e6 + 6.0e6,
            4.0e12 + 1.0e12 + 9.0e12,
        ];
        let det = g[0] * g[3] - g[1] * g[2];
        let inv = [g[3] / det, -g[1] / det, -g[2] / det, g[0] / det];
        for (a, b) in svd.unscaled_covariance().iter().zip(inv) {
            assert!((a - b).abs() <= 1e-12 * b.abs(), "{a} vs {b}");
        }
    }

    /// A 2-D rigid motion kept as a unit complex number and a translation, stepped by composing
    /// a small rotation: the state never leaves the rotation group, and the motion comes back
    /// exactly from a start 1.5 rad off.
    #[test]
    fn fits_over_a_non_vector_state() {
        #[derive(Debug, Clone, PartialEq)]
        struct Motion {
            cos_sin: (f64, f64),
            shift: (f64, f64),
        }
        let rotate = |(c, s): (f64, f64), (x, y): (f64, f64)| (c * x - s * y, s * x + c * y);
        let (angle, shift) = (2.0_f64, (0.3, -1.2));
        let pts: Vec<(f64, f64)> = (0..8)
            .map(|i| (f64::from(i).cos() * 2.0, f64::from(i * i % 5) - 1.0))
            .collect();
        let obs: Vec<(f64, f64)> = pts
            .iter()
            .map(|&q| {
                let (x, y) = rotate((angle.cos(), angle.sin()), q);
                (x + shift.0, y + shift.1)
            })
            .collect();
        let start = Motion {
            cos_sin: (0.5_f64.cos(), 0.5_f64.sin()),
            shift: (0.0, 0.0),
        };
        let retract = |m: &Motion, d: &[f64]| Motion {
            cos_sin: rotate((d[0].cos(), d[0].sin()), m.cos_sin),
            shift: (m.shift.0 + d[1], m.shift.1 + d[2]),
        };
        let sol = levenberg_marquardt_on(start, 3, &NlsOptions::default(), retract, |m| {
            let mut e = Evaluation::zeros(2 * pts.len(), 3);
            for (i, (&q, &o)) in pts.iter().zip(&obs).enumerate() {
                let (x, y) = rotate(m.cos_sin, q);
                e.residuals[2 * i] = x + m.shift.0 - o.0;
                e.residuals[2 * i + 1] = y + m.shift.1 - o.1;
                // d/d(delta) of R(delta) R q at delta = 0 is the perpendicular (-y, x).
                e.jacobian[6 * i..6 * i + 3].copy_from_slice(&[-y, 1.0, 0.0]);
                e.jacobian[6 * i + 3..6 * i + 6].copy_from_slice(&[x, 0.0, 1.0]);
            }
            Ok::<_, StatsError>(e)
        })
        .unwrap();
        assert!(sol.converged());
        let (c, s) = sol.params.cos_sin;
        assert!((s.atan2(c) - angle).abs() < 1e-10, "{:?}", sol.params);
        assert!((c.hypot(s) - 1.0).abs() < 1e-12);
        assert!((sol.params.shift.0 - 0.3).abs() < 1e-10);
        assert!((sol.params.shift.1 + 1.2).abs() < 1e-10);
        assert_eq!(sol.rank(), 3);
        assert_eq!(sol.std_errors().len(), 3);
    }
}
