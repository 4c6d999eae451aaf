//! Least-squares fit of a pixel-integrated Gaussian stripe on a local polynomial background
//! (the `gauss-fit` method).
//!
//! # Model
//!
//! Sample `i` (pixel `i` covers `[i - 0.5, i + 0.5]`) is
//! `m(i) = h G(i) + b0 + b1 u + b2 u^2`, `u = (i - c) / half_window`, `c` the candidate sample,
//! `G(i) = ∫ exp(-(x - x0)^2 / (2 s^2)) dx` over the pixel
//! `= s sqrt(pi/2) [erf(z+ / sqrt 2) - erf(z- / sqrt 2)]`, `z± = (i ± 0.5 - x0) / s`.
//! Parameters `(x0, s, h, b0[, b1[, b2]])`: centre, width, peak height of the continuous beam,
//! and the background across the fit window. A peak's amplitude is the model over a pixel
//! centred on `x0`, `h G + b(x0)`, the profile's value at the peak: 0.99 `h` + `b` for a beam of
//! sigma 2 px, 0.49 `h` + `b` for one of 0.2 px (whose `h` no sample comes near), so that a
//! one-pixel spike does not outrank a stripe by a height no pixel shows.
//!
//! # Window and background order
//!
//! - **Start** (closed form): the half-maximum crossings around the candidate, interpolated
//!   linearly between samples, give the centre (their midpoint) and the width
//!   (`s0 = sqrt((FWHM / 2.3548)^2 - 1/12)`, the pixel's box removed, clamped to 0.5..30 px).
//! - **Window**: the samples within `WINDOW_SIGMAS` (5) `s0` of the candidate (cut at the row's
//!   ends). A linear background term is odd, like the centre's derivative, so the two trade
//!   against each other: in a window of `±W s` the centre's variance grows by
//!   `1 / (1 - rho^2)`, `rho^2 ~ 10.6 / W^3` (1.28x in the RMS at `W = 3`, 1.05x at `W = 5`).
//!   `±5 s` keeps the RMS within 1.1x of the bound while the background stays local.
//! - **Background order** (a window-width rule): quadratic when the window holds at least
//!   `QUADRATIC_MIN_SAMPLES` (12) unclipped samples, linear from `LINEAR_MIN_SAMPLES` (7),
//!   constant below that (with at least `MIN_SAMPLES` (6)). A curvature term is even, so by
//!   symmetry it costs the centre almost no variance (it trades with the height and width), and
//!   leaving a real curvature out would bias the width and, through an asymmetric window, the
//!   centre; the rule therefore keeps it whenever the degrees of freedom allow.
//!
//! # Clipped samples (censored fit)
//!
//! A sample at or above the saturation level `L` says only "the light here is at least `L`".
//! Clipped samples are not fitted as values: each contributes the censored term
//! `-2 sigma_n^2 log Phi((m(i) - L) / sigma_n)` (the Tobit likelihood under Gaussian noise of
//! standard deviation `sigma_n`), which is negligible where the model is above `L` and pulls the
//! model up where it falls below. The fit runs twice: first in the limit `sigma_n -> 0` (a
//! one-sided residual `min(m(i) - L, 0)`), then with `sigma_n` estimated from the unclipped
//! residuals. The unclipped flanks locate the stripe; the clipped run's width and the known
//! level fix its height. The limit: the window is `±5 s0` with `s0` from the half-maximum
//! width of the clipped profile (wider than the beam), so some flank always lies inside it,
//! but the fit returns `None` when fewer than `MIN_SAMPLES` unclipped samples remain, and as
//! the clipped run widens (amplitude many times the headroom `L - b`) only the beam's tails
//! are left to locate it and the error grows. Measured (sigma 2, read noise 3 DN, 8-bit):
//! 0.016 px RMS at amplitude 400 over a headroom of 225 DN (about five samples clipped).
//!
//! # Solver
//!
//! Levenberg–Marquardt with the analytic Jacobian. Each evaluation writes the Jacobian and the
//! residuals of the window column by column into one buffer (allocated once per fit) and
//! reduces them to a `p x p` triangle by Householder reflections (QR of the Jacobian, never the
//! normal equations): each reflection is a few dot products over the window's samples, which
//! run independently, where rotating one sample at a time into the triangle made every sample
//! wait on a square root and two divisions per column. A damped step adds the rows
//! `sqrt(lambda) D` to a copy of that triangle by Givens rotations, `D` the running maximum of
//! the column norms (Moré's scaling). The erf and exp of each pixel edge are computed once and
//! shared by the two pixels that meet there; the erf from a table of Taylor expansions
//! (`erf_table`), within 1.2e-16 of `libm`'s and without branches on the argument's range.
//!
//! The fit ends on a step of the centre and the width below 1e-5 px, taken without evaluating
//! it, or on a step after which the next, at the rate of this one over the last, would be (see
//! `STEP_TOLERANCE`).
//!
//! A fit still running after its 40 iterations fails, with one exception on rows: a stripe
//! narrower than the model allows (one or two bright samples) draws the width toward zero
//! ever more slowly while the centre stays put, and such a fit is taken once its width is
//! below 0.5 px and its centre moved by less than 0.001 px in its last step (see
//! `FitRules::Row`). On exact beams of sigma 0.1 to 0.5 px every fit then gives a centre, within
//! 0.063 px of the truth at sigma 0.1 and 0.0062 px at 0.15 (the fits from 0.2 px converge).
//!
//! # Why not `laserprof_stats::nls`
//!
//! The workspace's general solver fits the same model from the same start to the same minimum,
//! but this one runs once per candidate peak on every analysed row of every image: the general
//! solver takes the Jacobian as a row-major `Vec` per evaluation, solves by an SVD and ends with
//! a covariance a peak location does not need. `cargo bench -p laserprof-peak --bench
//! gauss_fit` compares the two on the same rows.

use crate::erf_table::erf;

use crate::Peak;

/// Most parameters: centre, width, height and a quadratic background.
const MAX_PARAMS: usize = 6;
/// Iterations before giving up; from the closed-form start a clean stripe converges in 3 to 6.
const MAX_ITERATIONS: usize = 40;
/// Damping increases tried within one iteration before the fit is declared stuck.
const MAX_DAMPING_TRIALS: usize = 16;
/// Convergence: the step in `x0` and `s` is below this many pixels, far below any bias that
/// matters (0.001 px). The step that falls below it is taken, and near the minimum each step
/// is a small fraction of the last (about 1/30 on noisy simulated stripes, whose residuals
/// make the convergence linear; the square of it on exact data), so the result is far closer:
/// against a tolerance of 1e-6 px (an evaluation more in about a third of the fits), the
/// locations move by at most 3e-7 px on stripe rows and 1e-5 px along the rays of ring frames
/// with reflections and cables, whose profiles are far from the model.
///
/// **A predicted stop.** Besides a step below the tolerance, a step is taken without
/// evaluating it, and the fit ends, when the next step at the rate of this one over the last
/// (`step^2 / last`) would be below the tolerance. Near its minimum the fit converges linearly
/// on noisy data (each step about 1/30 of the last on the simulated stripes), so this saves the
/// evaluation that would only confirm it: on rows 3.77 -> 2.79 evaluations a fit, the locations
/// within 2e-5 px of the fit to the tolerance itself; on a ring scan frame 5 % of the
/// instructions, the points within 1.4e-5 px.
const STEP_TOLERANCE: f64 = 1e-5;
/// The largest last step of the centre of a settled fit (px; see [`FitRules::Row`]).
const SETTLED_CENTRE_STEP: f64 = 1e-3;
/// The widest width of a settled fit (px; see [`FitRules::Row`]).
const UNDER_SAMPLED_WIDTH: f64 = 0.5;

/// The rules a fit runs by, which differ between a row's candidates and a ray's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum FitRules {
    /// For rows, one rule more than for rays, **settled fits**: a fit still running after
    /// [`MAX_ITERATIONS`] is taken where its width has narrowed from the start to below 0.5 px
    /// and its last step moved the centre by less than 0.001 px. A stripe narrower than the
    /// beam model allows (one or two bright samples, or a flank cut by the `red-line` channel's
    /// gate) draws the width toward zero at under 1 % an iteration while the centre stays put:
    /// on the two-pixel rows of the wood photograph the last steps moved it by 2e-4 px.
    Row,
    /// For rays: a fit still running after its iterations fails. Settled fits change which
    /// candidates' fits succeed, and with them the ring's choice changed on the integration
    /// tests' frame with reflections and cables stored as JPEG at quality 75: it settled on
    /// the reflection (848 of 920 rays with a point, 154 on hidden rays, 33 px RMS off the
    /// ring). (The predicted stop of [`STEP_TOLERANCE`] had changed that choice too, 326 rays
    /// `off_ring` against 156, until the curve search drew each ray's candidate by its
    /// height; since, it moves no ring test's score beyond the last digits.)
    Ray,
}

/// Half-width of the fit window in start widths `s0` (see the module docs).
pub(crate) const WINDOW_SIGMAS: f64 = 5.0;
/// Fewest unclipped samples for the constant-background fit (4 parameters, 2 left over).
const MIN_SAMPLES: usize = 6;
/// Fewest unclipped samples for a linear background (5 parameters).
const LINEAR_MIN_SAMPLES: usize = 7;
/// Fewest unclipped samples for a quadratic background (6 parameters, 6 left over).
const QUADRATIC_MIN_SAMPLES: usize = 12;
/// Below this `z` the censored term uses the asymptotic form of `log Phi` (erfc underflows
/// near -38).
const CENSORED_ASYMPTOTIC_Z: f64 = -30.0;

const SQRT_PI_OVER_2: f64 = 1.253_314_137_315_500_3;
const INV_SQRT_2PI: f64 = 0.398_942_280_401_432_7;

/// Value of the beam integrated over pixel `i` and its derivatives in `x0` and `s`
/// (per unit height).
fn pixel_integral(i: f64, x0: f64, s: f64) -> (f64, f64, f64) {
    let lower = Edge::at(i - 0.5, x0, s);
    let upper = Edge::at(i + 0.5, x0, s);
    lower.pixel(&upper, s)
}

/// The beam's cumulative integral and density at one pixel edge.
#[derive(Clone, Copy)]
struct Edge {
    z: f64,
    erf: f64,
    density: f64,
}

impl Edge {
    fn at(x: f64, x0: f64, s: f64) -> Self {
        let z = (x - x0) / s;
        let w = z * std::f64::consts::FRAC_1_SQRT_2;
        Self {
            z,
            erf: erf(w),
            density: (-0.5 * z * z).exp(),
        }
    }

    /// `(G, dG/dx0, dG/ds)` of the pixel from this edge to `upper`.
    fn pixel(&self, upper: &Edge, s: f64) -> (f64, f64, f64) {
        let g = s * SQRT_PI_OVER_2 * (upper.erf - self.erf);
        let d_x0 = self.density - upper.density;
        let d_s = self.z * self.density - upper.z * upper.density + g / s;
        (g, d_x0, d_s)
    }
}

/// The upper triangle `R` and `Q^T r` of a QR factorisation built one row at a time.
#[derive(Clone, Copy)]
struct Triangle {
    r: [[f64; MAX_PARAMS]; MAX_PARAMS],
    qtr: [f64; MAX_PARAMS],
    params: usize,
}

impl Triangle {
    fn new(params: usize) -> Self {
        Self {
            r: [[0.0; MAX_PARAMS]; MAX_PARAMS],
            qtr: [0.0; MAX_PARAMS],
            params,
        }
    }

    /// The triangle of `[J | r]` given by columns: `columns` holds `params + 1` columns (the
    /// Jacobian's, then the residuals), column `j` in `columns[j * stride..][..rows]`, and is
    /// overwritten by the Householder reflections. A zero column leaves a zero on the diagonal
    /// (a singular `R`).
    fn from_columns<const P: usize>(columns: &mut [f64], stride: usize, rows: usize) -> Self {
        let params = P;
        let mut triangle = Self::new(params);
        for k in 0..params.min(rows) {
            let (done, after) = columns.split_at_mut((k + 1) * stride);
            let v = &mut done[k * stride + k..k * stride + rows];
            let norm = v.iter().map(|a| a * a).sum::<f64>().sqrt();
            if norm == 0.0 {
                continue;
            }
            // The reflection sending `v` to `alpha e_k`; `alpha` takes the sign opposite to
            // `v[0]` so that forming `v - alpha e_k` cancels nothing.
            let alpha = if v[0] > 0.0 { -norm } else { norm };
            let half_sq = norm * (norm + v[0].abs());
            v[0] -= alpha;
            let v = &*v;
            // `H x = x - v (v . x) / (|v|^2 / 2)`; returns the new `x[0]`.
            let reflect = |x: &mut [f64]| {
                let t = v.iter().zip(&*x).map(|(a, b)| a * b).sum::<f64>() / half_sq;
                for (xi, vi) in x.iter_mut().zip(v) {
                    *xi -= t * vi;
                }
                x[0]
            };
            // The diagonal is made positive (row k of `R` and of `Q^T r` flipped together), as
            // the rotations of a damped step expect of any triangle.
            let sign = if alpha < 0.0 { -1.0 } else { 1.0 };
            triangle.r[k][k] = sign * alpha;
            for j in k + 1..=params {
                let column = &mut after[(j - k - 1) * stride + k..(j - k - 1) * stride + rows];
                let top = sign * reflect(column);
                if j < params {
                    triangle.r[k][j] = top;
                } else {
                    triangle.qtr[k] = top;
                }
            }
        }
        triangle
    }

    /// Rotates the row `(a, b)` of `[J | r]` into the triangle.
    fn add_row(&mut self, mut a: [f64; MAX_PARAMS], mut b: f64) {
        for k in 0..self.params {
            if a[k] == 0.0 {
                continue;
            }
            let rkk = self.r[k][k];
            // Not `hypot`: its overflow guard costs a fifth of the fit, and entries are DN-sized
            // (squares far below f64's range).
            let norm = (rkk * rkk + a[k] * a[k]).sqrt();
            let (c, s) = (rkk / norm, a[k] / norm);
            self.r[k][k] = norm;
            let (row_k, a_rest) = (
                &mut self.r[k][k + 1..self.params],
                &mut a[k + 1..self.params],
            );
            for (rkj, aj) in row_k.iter_mut().zip(a_rest) {
                let (r_old, a_old) = (*rkj, *aj);
                *rkj = c * r_old + s * a_old;
                *aj = c * a_old - s * r_old;
            }
            let qk = self.qtr[k];
            self.qtr[k] = c * qk + s * b;
            b = c * b - s * qk;
        }
    }

    /// The least-squares step `delta` minimising `|J delta + r|`; `None` when `R` is singular.
    fn step(&self) -> Option<[f64; MAX_PARAMS]> {
        let mut delta = [0.0; MAX_PARAMS];
        for k in (0..self.params).rev() {
            let known: f64 = self.r[k][k + 1..self.params]
                .iter()
                .zip(&delta[k + 1..self.params])
                .map(|(r, d)| r * d)
                .sum();
            let sum = -self.qtr[k] - known;
            let d = sum / self.r[k][k];
            if !d.is_finite() {
                return None;
            }
            delta[k] = d;
        }
        Some(delta)
    }
}

/// How clipped samples enter the cost.
#[derive(Clone, Copy)]
enum Censoring {
    /// The limit of no noise: a one-sided residual `min(m - L, 0)`.
    Hard,
    /// The censored Gaussian likelihood with this noise standard deviation.
    Gaussian(f64),
}

/// The samples of one fit window.
struct Window<'a> {
    y: &'a [f64],
    start: usize,
    end: usize,
    /// The candidate sample, the origin of the background's `u`.
    centre: usize,
    /// `1 / half_window`, the scale of `u`.
    u_scale: f64,
    saturation: Option<f64>,
    params: usize,
    rules: FitRules,
}

/// One evaluation of the cost: its value, the triangle of the Jacobian and the column norms.
#[derive(Clone, Copy)]
struct Evaluation {
    cost: f64,
    /// The rows of the Jacobian (and residuals) left in the columns buffer, for
    /// [`Window::triangle`].
    rows: usize,
    column_norms: [f64; MAX_PARAMS],
    /// Sum of squared residuals of the unclipped samples alone.
    unclipped_cost: f64,
}

impl Window<'_> {
    fn clipped(&self, v: f64) -> bool {
        self.saturation.is_some_and(|level| v >= level)
    }

    fn unclipped_count(&self) -> usize {
        self.y[self.start..=self.end]
            .iter()
            .filter(|&&v| !self.clipped(v))
            .count()
    }

    /// The cost and the Jacobian's column norms at `p`, the Jacobian and residuals left in
    /// `columns` (the buffer of [`Window::columns`]) for [`Window::triangle`]; `None` when not
    /// finite.
    fn evaluate(
        &self,
        p: &[f64; MAX_PARAMS],
        censoring: Censoring,
        columns: &mut [f64],
    ) -> Option<Evaluation> {
        // The count of parameters a constant, so that the loops over them unroll (a fifth of
        // the evaluation went to stepping iterators over at most six entries).
        match self.params {
            4 => self.evaluate_with::<4>(p, censoring, columns),
            5 => self.evaluate_with::<5>(p, censoring, columns),
            _ => self.evaluate_with::<6>(p, censoring, columns),
        }
    }

    /// [`Window::evaluate`] for `P == self.params` parameters.
    fn evaluate_with<const P: usize>(
        &self,
        p: &[f64; MAX_PARAMS],
        censoring: Censoring,
        columns: &mut [f64],
    ) -> Option<Evaluation> {
        debug_assert_eq!(P, self.params);
        let (x0, s, h) = (p[0], p[1], p[2]);
        let stride = self.len();
        let mut rows = 0;
        let mut column_sq = [0.0; MAX_PARAMS];
        let (mut cost, mut unclipped_cost) = (0.0, 0.0);
        let mut lower = Edge::at(self.start as f64 - 0.5, x0, s);
        for i in self.start..=self.end {
            let upper = Edge::at(i as f64 + 0.5, x0, s);
            let (g, d_x0, d_s) = lower.pixel(&upper, s);
            lower = upper;
            let u = (i as f64 - self.centre as f64) * self.u_scale;
            let mut row = [h * d_x0, h * d_s, g, 1.0, u, u * u];
            let background = p[3] + p[4] * u + p[5] * u * u;
            let model = h * g + background;
            let y = self.y[i];
            let residual = if self.clipped(y) {
                let level = self.saturation.unwrap_or(y);
                match censored_row(model - level, censoring) {
                    Some((weight, residual, term)) => {
                        row.iter_mut().for_each(|a| *a *= weight);
                        cost += term;
                        residual
                    }
                    None => continue,
                }
            } else {
                let r = model - y;
                cost += r * r;
                unclipped_cost += r * r;
                r
            };
            for j in 0..P {
                column_sq[j] += row[j] * row[j];
                columns[j * stride + rows] = row[j];
            }
            columns[P * stride + rows] = residual;
            rows += 1;
        }
        cost.is_finite().then(|| Evaluation {
            cost,
            rows,
            column_norms: column_sq.map(f64::sqrt),
            unclipped_cost,
        })
    }

    /// The triangle of the Jacobian and residuals that `evaluation` left in `columns`
    /// (overwritten): made only for the steps taken, not for every trial evaluated.
    fn triangle(&self, evaluation: &Evaluation, columns: &mut [f64]) -> Triangle {
        let stride = self.len();
        match self.params {
            4 => Triangle::from_columns::<4>(columns, stride, evaluation.rows),
            5 => Triangle::from_columns::<5>(columns, stride, evaluation.rows),
            _ => Triangle::from_columns::<6>(columns, stride, evaluation.rows),
        }
    }

    /// A buffer for [`Window::evaluate`]: room for the Jacobian's columns and the residuals.
    fn columns(&self) -> Vec<f64> {
        vec![0.0; (self.params + 1) * self.len()]
    }

    /// The window's count of samples (the stride of the columns buffer).
    fn len(&self) -> usize {
        self.end - self.start + 1
    }
}

/// The Gauss–Newton row of a clipped sample whose model exceeds the level by `excess`:
/// `(row weight, residual, cost term)`, `None` when it contributes nothing.
///
/// The censored cost `C(m) = -2 sigma^2 log Phi(z)`, `z = excess / sigma`, has
/// `C' = -2 sigma lambda(z)` and `C'' = 2 lambda (z + lambda) = 2 w`, `lambda = phi / Phi`;
/// its quadratic model is `w (dm - sigma lambda / w)^2`, the row `sqrt(w) J` with residual
/// `-sigma lambda / sqrt(w)`.
fn censored_row(excess: f64, censoring: Censoring) -> Option<(f64, f64, f64)> {
    match censoring {
        Censoring::Hard => (excess < 0.0).then_some((1.0, excess, excess * excess)),
        Censoring::Gaussian(sigma) => {
            let z = excess / sigma;
            let (log_phi, mills) = if z < CENSORED_ASYMPTOTIC_Z {
                // Phi(z) ~ phi(z) / -z (1 - 1/z^2): lambda ~ -z / (1 - 1/z^2).
                let correction = 1.0 - 1.0 / (z * z);
                (
                    -0.5 * z * z - (-z).ln() + INV_SQRT_2PI.ln() + correction.ln(),
                    -z / correction,
                )
            } else {
                let cdf = 0.5 * libm::erfc(-z * std::f64::consts::FRAC_1_SQRT_2);
                (cdf.ln(), INV_SQRT_2PI * (-0.5 * z * z).exp() / cdf)
            };
            let w = mills * (z + mills);
            // Far above the level (or NaN) the term is flat: no row.
            if w.is_nan() || w <= 1e-12 {
                return None;
            }
            let root = w.sqrt();
            Some((root, -sigma * mills / root, -2.0 * sigma * sigma * log_phi))
        }
    }
}

/// A fitted peak and the fitted beam's width `s` (samples).
#[derive(Debug, Clone, Copy)]
pub(crate) struct FittedPeak {
    pub(crate) peak: Peak,
    pub(crate) width: f64,
}

/// Fits the model around candidate maximum `c` (see the module docs), clipped samples (at or
/// above `saturation`) entering as censored. `None` when there are too few unclipped samples
/// or the fit fails to converge to a peak inside its window (a fit that runs out of iterations
/// as `rules` say). The peak can lie far from `c`: a wide window (a candidate on a bright,
/// textured background, whose half-maximum crossings lie far out) can hold a brighter stripe,
/// and the fit walks to it.
pub(crate) fn gauss_fit_at(
    y: &[f64],
    c: usize,
    saturation: Option<f64>,
    rules: FitRules,
) -> Option<FittedPeak> {
    let n = y.len();
    let start_guess = half_maximum_start(y, c);
    let half_window = (WINDOW_SIGMAS * start_guess.s).ceil() as usize;
    let mut window = Window {
        y,
        start: c.saturating_sub(half_window),
        end: (c + half_window).min(n - 1),
        centre: c,
        u_scale: 1.0 / half_window as f64,
        saturation,
        params: 0,
        rules,
    };
    let unclipped = window.unclipped_count();
    window.params = match unclipped {
        k if k >= QUADRATIC_MIN_SAMPLES => 6,
        k if k >= LINEAR_MIN_SAMPLES => 5,
        k if k >= MIN_SAMPLES => 4,
        _ => return None,
    };
    // Background start: the line through the window's end samples.
    let (ys, ye) = (y[window.start], y[window.end]);
    let span = (window.end - window.start) as f64 * window.u_scale;
    let slope = if window.params >= 5 && span > 0.0 {
        (ye - ys) / span
    } else {
        0.0
    };
    let b0 = if window.params >= 5 {
        ys + slope * (window.centre - window.start) as f64 * window.u_scale
    } else {
        ys.min(ye)
    };
    let s0 = start_guess.s;
    let at_centre = pixel_integral(c as f64, start_guess.x0, s0).0;
    let h0 = ((y[c] - b0) / at_centre).max(f64::MIN_POSITIVE);
    let start = [start_guess.x0, s0, h0, b0, slope, 0.0];

    let censored = unclipped < window.len();
    let mut columns = window.columns();
    let mut p = levenberg_marquardt(&window, start, Censoring::Hard, &mut columns)?;
    if censored {
        let dof = unclipped.saturating_sub(window.params).max(1);
        let hard = window.evaluate(&p, Censoring::Hard, &mut columns)?;
        let noise = (hard.unclipped_cost / dof as f64).sqrt();
        // Below a thousandth of a DN the hard limit is the censored fit already.
        if noise > 1e-3 {
            p = levenberg_marquardt(&window, p, Censoring::Gaussian(noise), &mut columns)?;
        }
    }
    let [x0, s, h, b0, b1, b2] = p;
    if !(h > 0.0 && s > 0.0 && x0 >= window.start as f64 - 0.5 && x0 <= window.end as f64 + 0.5) {
        return None;
    }
    let u0 = (x0 - c as f64) * window.u_scale;
    let scale_sq = window.u_scale * window.u_scale;
    // The profile's value at the peak: the beam integrated over a pixel centred on it (a beam
    // far narrower than a pixel has a height far above any sample of it).
    let centred_pixel = pixel_integral(x0, x0, s).0;
    Some(FittedPeak {
        peak: Peak {
            location: x0,
            amplitude: h * centred_pixel + b0 + b1 * u0 + b2 * u0 * u0,
            second_derivative: -h / (s * s) + 2.0 * b2 * scale_sq,
        },
        width: s,
    })
}

/// Centre and width of the start.
struct Start {
    x0: f64,
    s: f64,
}

/// The closed-form start: the half-maximum crossings around `c`, interpolated between samples.
fn half_maximum_start(y: &[f64], c: usize) -> Start {
    let n = y.len();
    let reach = 64.min(n);
    let lo = c.saturating_sub(reach);
    let hi = (c + reach).min(n - 1);
    let floor = y[lo..=hi].iter().copied().fold(f64::INFINITY, f64::min);
    let half = 0.5 * (y[c] + floor);
    let mut left = c;
    while left > lo && y[left - 1] > half {
        left -= 1;
    }
    let mut right = c;
    while right < hi && y[right + 1] > half {
        right += 1;
    }
    // Where the line between the last sample above half and the first at or below crosses it.
    let crossing = |inside: usize, outside: usize| -> f64 {
        let (a, b) = (y[inside], y[outside]);
        let t = if a > b { (a - half) / (a - b) } else { 0.5 };
        inside as f64 + t * (outside as f64 - inside as f64)
    };
    let x_left = if left > lo {
        crossing(left, left - 1)
    } else {
        left as f64 - 0.5
    };
    let x_right = if right < hi {
        crossing(right, right + 1)
    } else {
        right as f64 + 0.5
    };
    let sigma = (x_right - x_left) / (8.0 * std::f64::consts::LN_2).sqrt();
    Start {
        x0: 0.5 * (x_left + x_right),
        s: (sigma * sigma - 1.0 / 12.0).max(0.25).sqrt().min(30.0),
    }
}

fn levenberg_marquardt(
    window: &Window<'_>,
    mut p: [f64; MAX_PARAMS],
    censoring: Censoring,
    columns: &mut [f64],
) -> Option<[f64; MAX_PARAMS]> {
    let params = window.params;
    let start_width = p[1];
    let mut centre_step = f64::INFINITY;
    // The larger of the last taken step's moves of the centre and the width (none yet).
    let mut last_step = f64::NAN;
    let mut current = window.evaluate(&p, censoring, columns)?;
    let mut triangle = window.triangle(&current, columns);
    let mut lambda: f64 = 1e-4;
    let mut scale = [0.0f64; MAX_PARAMS];
    for _ in 0..MAX_ITERATIONS {
        for (d, norm) in scale.iter_mut().zip(&current.column_norms).take(params) {
            *d = d.max(*norm);
        }
        if scale[..params].contains(&0.0) {
            return None;
        }
        let mut improved = false;
        // Raise the damping until a step lowers the cost (or the step becomes negligible).
        for _ in 0..MAX_DAMPING_TRIALS {
            let mut damped = triangle;
            let root = lambda.sqrt();
            for (k, d) in scale.iter().enumerate().take(params) {
                let mut row = [0.0; MAX_PARAMS];
                row[k] = root * d;
                damped.add_row(row, 0.0);
            }
            let delta = damped.step()?;
            let mut trial = p;
            for (t, d) in trial.iter_mut().zip(&delta) {
                *t += d;
            }
            let step = delta[0].abs().max(delta[1].abs());
            // Converged: a step this small moves the centre by less than the tolerance
            // whether or not it lowers the cost, so it is taken without evaluating it; so is a
            // step after which the next would be (see `STEP_TOLERANCE`).
            let predicted = step < last_step && step * step < STEP_TOLERANCE * last_step;
            if step < STEP_TOLERANCE || predicted {
                return trial[1].is_finite().then_some(trial);
            }
            if trial[1] > 0.0
                && let Some(next) = window.evaluate(&trial, censoring, columns)
                && next.cost <= current.cost
            {
                centre_step = delta[0].abs();
                last_step = step;
                p = trial;
                current = next;
                triangle = window.triangle(&current, columns);
                lambda = (lambda / 10.0).max(1e-12);
                improved = true;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            return Some(p);
        }
    }
    let settled = centre_step < SETTLED_CENTRE_STEP && p[1] < start_width.min(UNDER_SAMPLED_WIDTH);
    (window.rules == FitRules::Row && settled).then_some(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn integrated(n: usize, x0: f64, s: f64, h: f64, b: f64) -> Vec<f64> {
        (0..n)
            .map(|i| b + h * pixel_integral(i as f64, x0, s).0)
            .collect()
    }

    /// The highest sample (on a clipped plateau the last of them: the window still reaches
    /// both flanks).
    fn highest(y: &[f64]) -> usize {
        (0..y.len()).max_by(|&a, &b| y[a].total_cmp(&y[b])).unwrap()
    }

    /// The fit of a row around its highest sample.
    fn fit_at_maximum(y: &[f64], saturation: Option<f64>) -> Peak {
        gauss_fit_at(y, highest(y), saturation, FitRules::Row)
            .unwrap()
            .peak
    }

    #[test]
    fn under_sampled_beams_give_a_centre_on_rows_and_fail_on_rays() {
        // Beams lighting one or two pixels, the centre stepped across a pixel. Their fits
        // crawl toward zero width; on rows every one is taken, on rays those that run out of
        // iterations fail (at sigma 0.1 px all but one of the 20).
        for (s, within) in [
            (0.1, 0.07),
            (0.15, 0.007),
            (0.2, 1e-6),
            (0.3, 1e-6),
            (0.5, 1e-6),
        ] {
            let (mut worst, mut failed_on_rays): (f64, usize) = (0.0, 0);
            for k in 0..20 {
                let x0 = 20.0 + f64::from(k) / 20.0;
                let y = integrated(41, x0, s, 500.0, 10.0);
                let c = highest(&y);
                let fit = gauss_fit_at(&y, c, None, FitRules::Row).unwrap().peak;
                worst = worst.max((fit.location - x0).abs());
                failed_on_rays += usize::from(gauss_fit_at(&y, c, None, FitRules::Ray).is_none());
            }
            assert!(worst < within, "sigma {s}: {worst}");
            if s == 0.1 {
                assert!(failed_on_rays >= 18, "{failed_on_rays}");
            } else if s >= 0.2 {
                assert_eq!(failed_on_rays, 0, "sigma {s}");
            }
        }
    }

    #[test]
    fn amplitude_is_the_profile_value_at_the_peak_so_a_spike_does_not_outrank_a_stripe() {
        // A stripe of sigma 1.5 px, height 30, and a spike of sigma 0.2 px, height 40, on a
        // background of 10. The spike's beam is the higher, but its pixels show half of it.
        let stripe = integrated(41, 20.0, 1.5, 30.0, 10.0);
        let spike = integrated(41, 20.0, 0.2, 40.0, 10.0);
        let (stripe_fit, spike_fit) = (fit_at_maximum(&stripe, None), fit_at_maximum(&spike, None));
        // Centred on a pixel, each peak's amplitude is that pixel's value.
        assert!(
            (stripe_fit.amplitude - stripe[20]).abs() < 1e-6,
            "{stripe_fit:?}"
        );
        assert!(
            (spike_fit.amplitude - spike[20]).abs() < 1e-6,
            "{spike_fit:?}"
        );
        assert!(spike[20] < 31.0 && stripe[20] > 39.0);
        assert!(stripe_fit.amplitude > spike_fit.amplitude);
    }

    #[test]
    fn a_two_pixel_stripe_of_a_real_photograph_is_fitted() {
        // A row of the wood scene's `red-line` channel (crates/peak/tests/data/real-stripes)
        // about its line: two bright samples and a cut flank. Its fit ran all 40 iterations,
        // the width shrinking from 0.54 px to 0.27 px, and failed; the row then gave a
        // far dimmer peak off the line.
        let y = [
            23.0, 29.0, 26.0, 26.0, 26.0, 16.0, 0.0, 8.0, 14.0, 32.0, 89.0, 455.0, 524.0, 0.0,
            42.0, 40.0, 65.0, 47.0, 50.0, 66.0, 69.0, 44.0, 0.2, 0.0, 0.0,
        ];
        let fit = fit_at_maximum(&y, None);
        assert!((fit.location - 11.53).abs() < 0.05, "{fit:?}");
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
    fn streamed_givens_qr_solves_a_least_squares_problem() {
        // Fit y = 1 + 2x - 0.5x^2 + noise-free: the step from 0 is the exact coefficients.
        let mut t = Triangle::new(3);
        for k in 0..9 {
            let x = f64::from(k) - 4.0;
            let y = 1.0 + 2.0 * x - 0.5 * x * x;
            t.add_row([1.0, x, x * x, 0.0, 0.0, 0.0], -y);
        }
        let delta = t.step().unwrap();
        for (got, want) in delta.iter().zip([1.0, 2.0, -0.5]) {
            assert!((got - want).abs() < 1e-12, "{delta:?}");
        }
    }

    #[test]
    fn householder_triangle_is_the_streamed_givens_triangle() {
        // Both give the R of positive diagonal, which is unique: the same triangle and Q^T r.
        let (rows, params, stride) = (11, 5, 13);
        let entry = |i: usize, j: usize| ((i * 7 + j * 3) % 11) as f64 - 4.5 + 0.1 * (i * j) as f64;
        let mut givens = Triangle::new(params);
        let mut columns = vec![f64::NAN; (params + 1) * stride];
        for i in 0..rows {
            let mut row = [0.0; MAX_PARAMS];
            for (j, a) in row.iter_mut().enumerate().take(params) {
                *a = entry(i, j);
                columns[j * stride + i] = *a;
            }
            let residual = entry(i, params + 2) * 0.5;
            columns[params * stride + i] = residual;
            givens.add_row(row, residual);
        }
        let householder = Triangle::from_columns::<5>(&mut columns, stride, rows);
        for k in 0..params {
            assert!(givens.r[k][k] > 0.0);
            for j in k..params {
                assert!(
                    (householder.r[k][j] - givens.r[k][j]).abs() < 1e-12,
                    "r[{k}][{j}]"
                );
            }
            assert!(
                (householder.qtr[k] - givens.qtr[k]).abs() < 1e-12,
                "qtr[{k}]"
            );
        }
    }

    #[test]
    fn fit_is_exact_on_integrated_gaussians() {
        for s in [0.8, 1.0, 2.0, 3.0] {
            for x0 in [20.0, 20.13, 20.5, 20.77] {
                let y = integrated(41, x0, s, 150.0, 12.0);
                let p = fit_at_maximum(&y, None);
                assert!(
                    (p.location - x0).abs() < 1e-8,
                    "s {s} x0 {x0}: {}",
                    p.location
                );
                // The beam over a pixel centred on its peak, on the background: to 1e-5 DN,
                // as the fit stops on the steps of the centre and the width, not the height's
                // (at most 1.6e-6 DN off here).
                let height = 150.0 * pixel_integral(x0, x0, s).0 + 12.0;
                assert!(
                    (p.amplitude - height).abs() < 1e-5,
                    "{} {height}",
                    p.amplitude
                );
                assert!((p.second_derivative + 150.0 / (s * s)).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn fit_is_exact_on_a_quadratic_background() {
        for s in [1.0, 2.0, 3.0] {
            for x0 in [20.0, 20.31, 20.5] {
                let y: Vec<f64> = integrated(41, x0, s, 150.0, 0.0)
                    .into_iter()
                    .enumerate()
                    .map(|(i, v)| {
                        let t = i as f64 - 14.0;
                        v + 30.0 + 0.25 * t + 0.01 * t * t
                    })
                    .collect();
                let p = fit_at_maximum(&y, None);
                assert!(
                    (p.location - x0).abs() < 1e-8,
                    "s {s} x0 {x0}: {}",
                    p.location
                );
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
            let p = fit_at_maximum(&y, Some(255.0));
            assert!((p.location - x0).abs() < 1e-8, "x0 {x0}: {}", p.location);
        }
    }

    #[test]
    fn censored_row_tends_to_the_one_sided_residual() {
        // Far below the level the censored term is the squared shortfall; far above, nothing.
        let (w, r, _) = censored_row(-50.0, Censoring::Gaussian(0.5)).unwrap();
        assert!(
            (w - 1.0).abs() < 1e-3 && (w * r + 50.0).abs() < 0.05,
            "{w} {r}"
        );
        assert!(censored_row(50.0, Censoring::Gaussian(0.5)).is_none());
        assert_eq!(censored_row(-2.0, Censoring::Hard), Some((1.0, -2.0, 4.0)));
        assert!(censored_row(0.5, Censoring::Hard).is_none());
    }
}
