//! Intrinsic calibration from chessboard views: Zhang's closed form, then Levenberg–Marquardt
//! over all views (intrinsics, distortion and one pose per view) with analytic Jacobians.
//!
//! Each LM step solves the damped, column-scaled system `[J D^-1; sqrt(lambda) I] z = [-r; 0]`
//! by Householder QR (faer); the covariance comes from the thin SVD of the column-scaled
//! Jacobian at the solution, `sigma^2 (J^T J)^-1` with `sigma^2 = SS / (n - k)` (k counts every
//! free parameter, poses included) — never from the normal equations.
//!
//! Outlier rule: after a fit, a corner whose squared residual norm exceeds
//! `sigma^2 * 2 ln(100 N)` (N corners in use) is dropped and the fit repeated, until none is
//! (at most 10 rounds). For Gaussian pixel noise `|r|^2 / sigma^2` is chi-square with 2 degrees
//! of freedom, whose tail is `exp(-t/2)`, so a round wrongly drops any corner with chance 1 %.

use faer::Mat;
use laserprof_stats::nls::{Evaluation, JacobianSvd, NlsOptions, levenberg_marquardt_on};
use nalgebra::{DMatrix, Matrix3, Rotation3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::corners::BoardSize;
use super::model::{LensModel, PinholeCamera, Pose};
use crate::JigError;

/// A chessboard's geometry: its inner-corner count and square size (any length unit; poses and
/// the laser plane come out in it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BoardGeometry {
    /// Inner corners.
    pub size: BoardSize,
    /// Side of a square.
    pub square: f64,
}

impl BoardGeometry {
    /// Inner-corner positions in the board frame, row-major.
    pub fn object_points(&self) -> Vec<Vector3<f64>> {
        (0..self.size.rows)
            .flat_map(|j| (0..self.size.cols).map(move |i| (i, j)))
            .map(|(i, j)| Vector3::new(i as f64 * self.square, j as f64 * self.square, 0.0))
            .collect()
    }
}

/// One view: its name and its corners, row-major as the board's object points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct View {
    /// Image name.
    pub name: String,
    /// Corner pixels.
    pub corners: Vec<Vector2<f64>>,
}

/// Options of [`calibrate`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationOptions {
    /// The distortion model.
    pub lens: LensModel,
    /// Parameters held at their start value (names from [`LensModel::param_names`]: `k3`,
    /// `p1`, ...). A fixed distortion coefficient starts at 0.
    pub fixed: Vec<String>,
    /// Apply the iterative outlier rule of the module documentation.
    pub reject_outliers: bool,
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        Self {
            lens: LensModel::Opencv5,
            fixed: Vec::new(),
            reject_outliers: true,
        }
    }
}

/// The worst corner of a calibration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WorstCorner {
    /// View index.
    pub view: usize,
    /// Corner index (row-major).
    pub corner: usize,
    /// Residual norm, pixels.
    pub residual_px: f64,
}

/// A camera calibration.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Calibration {
    /// The calibrated camera.
    pub camera: PinholeCamera,
    /// Standard deviation of each intrinsic parameter (same layout; 0 for fixed ones).
    pub std: Vec<f64>,
    /// Covariance of the intrinsic parameters (fixed ones have zero rows and columns).
    pub covariance: Vec<Vec<f64>>,
    /// Board -> camera pose of each view.
    pub poses: Vec<Pose>,
    /// Residual (projected - observed) of every corner, pixels.
    pub residuals: Vec<Vec<[f64; 2]>>,
    /// Whether each corner was used (false: rejected as an outlier).
    pub inlier: Vec<Vec<bool>>,
    /// RMS of the residual norm over the corners in use, pixels.
    pub rms_px: f64,
    /// Per-view RMS over the corners in use, pixels.
    pub per_view_rms: Vec<f64>,
    /// The corner in use with the largest residual.
    pub worst: WorstCorner,
    /// Residual standard deviation per coordinate, `sqrt(SS / (n - k))`, pixels.
    pub sigma_px: f64,
    /// Number of residuals (2 per corner in use).
    pub n_residuals: usize,
    /// Number of free parameters, poses included.
    pub n_free: usize,
    /// Corners rejected by the outlier rule.
    pub rejected: usize,
    /// Names of the views.
    pub view_names: Vec<String>,
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Homography from board `(X, Y)` to pixels by the normalised DLT (SVD).
fn homography(obj: &[Vector3<f64>], img: &[Vector2<f64>]) -> Result<Matrix3<f64>, JigError> {
    let norm = |pts: &[Vector2<f64>]| -> Matrix3<f64> {
        let n = pts.len() as f64;
        let c = pts.iter().sum::<Vector2<f64>>() / n;
        let d = pts.iter().map(|p| (p - c).norm()).sum::<f64>() / n;
        let s = if d > 0.0 {
            std::f64::consts::SQRT_2 / d
        } else {
            1.0
        };
        Matrix3::new(s, 0.0, -s * c.x, 0.0, s, -s * c.y, 0.0, 0.0, 1.0)
    };
    let o2: Vec<Vector2<f64>> = obj.iter().map(|p| p.xy()).collect();
    let (to, ti) = (norm(&o2), norm(img));
    let mut a = DMatrix::<f64>::zeros(2 * obj.len(), 9);
    for (k, (o, p)) in o2.iter().zip(img).enumerate() {
        let on = to * o.push(1.0);
        let pn = ti * p.push(1.0);
        let (x, y, u, v) = (on.x, on.y, pn.x, pn.y);
        let r0 = [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u];
        let r1 = [0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, -v];
        for c in 0..9 {
            a[(2 * k, c)] = r0[c];
            a[(2 * k + 1, c)] = r1[c];
        }
    }
    let h = smallest_right_singular_vector(a)?;
    let hn = Matrix3::from_row_slice(h.as_slice());
    let ti_inv = ti
        .try_inverse()
        .ok_or_else(|| JigError::Calibration("degenerate corner coordinates".into()))?;
    let hm = ti_inv * hn * to;
    if hm[(2, 2)].abs() < 1e-300 || !hm.iter().all(|v| v.is_finite()) {
        return Err(JigError::Calibration("homography is degenerate".into()));
    }
    Ok(hm / hm[(2, 2)])
}

/// The unit right singular vector of `a` for its smallest singular value: the least-squares
/// null vector of a homogeneous system, or the normal of a plane through centred points.
pub(crate) fn smallest_right_singular_vector(
    a: DMatrix<f64>,
) -> Result<nalgebra::DVector<f64>, JigError> {
    // Pad to at least as many rows as columns so the SVD gives the full right basis.
    let a = if a.nrows() < a.ncols() {
        let mut p = DMatrix::zeros(a.ncols(), a.ncols());
        p.rows_mut(0, a.nrows()).copy_from(&a);
        p
    } else {
        a
    };
    let svd = a.svd(false, true);
    let vt = svd
        .v_t
        .ok_or_else(|| JigError::Calibration("SVD failed".into()))?;
    let (imin, _) = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .ok_or_else(|| JigError::Calibration("empty system".into()))?;
    Ok(vt.row(imin).transpose())
}

/// A pose from a homography `H ~ K [r1 r2 t]` (closest rotation by SVD), board in front.
fn pose_from_homography(k: &Matrix3<f64>, h: &Matrix3<f64>) -> Result<Pose, JigError> {
    let kinv = k
        .try_inverse()
        .ok_or_else(|| JigError::Calibration("camera matrix is singular".into()))?;
    let m = kinv * h;
    let mut lambda = 1.0 / m.column(0).norm();
    if m[(2, 2)] * lambda < 0.0 {
        lambda = -lambda;
    }
    let r1 = m.column(0) * lambda;
    let r2 = m.column(1) * lambda;
    let r3 = r1.cross(&r2);
    let r = Matrix3::from_columns(&[r1, r2, r3]);
    let svd = r.svd(true, true);
    let (u, vt) = svd
        .u
        .zip(svd.v_t)
        .ok_or_else(|| JigError::Calibration("SVD failed".into()))?;
    let mut rot = u * vt;
    if rot.determinant() < 0.0 {
        rot = -rot;
    }
    Ok(Pose {
        rotation: Rotation3::from_matrix_unchecked(rot),
        translation: m.column(2) * lambda,
    })
}

/// How strongly a homography is projective across the board: the largest relative change of
/// its denominator over the board's corners (0 for a fronto-parallel view).
fn perspective_strength(h: &Matrix3<f64>, obj: &[Vector3<f64>]) -> f64 {
    let w: Vec<f64> = obj
        .iter()
        .map(|p| h[(2, 0)] * p.x + h[(2, 1)] * p.y + h[(2, 2)])
        .collect();
    let mean = w.iter().sum::<f64>() / w.len() as f64;
    w.iter()
        .map(|x| ((x - mean) / mean).abs())
        .fold(0.0, f64::max)
}

/// Zhang's closed-form start: zero skew, no distortion; one pose per view.
///
/// # Errors
/// [`JigError::Calibration`] for fewer than 3 views, views that are all nearly
/// fronto-parallel, or a system with no positive-definite solution.
pub fn zhang_initial(
    views: &[View],
    board: &BoardGeometry,
    width: u32,
    height: u32,
    lens: LensModel,
) -> Result<(PinholeCamera, Vec<Pose>), JigError> {
    if views.len() < 3 {
        return Err(JigError::Calibration(format!(
            "intrinsic calibration needs at least 3 views with the whole board, got {}",
            views.len()
        )));
    }
    let obj = board.object_points();
    let hs = views
        .iter()
        .map(|v| {
            if v.corners.len() != obj.len() {
                return Err(JigError::Calibration(format!(
                    "view '{}' has {} corners, the {} board has {}",
                    v.name,
                    v.corners.len(),
                    board.size,
                    obj.len()
                )));
            }
            homography(&obj, &v.corners)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let strength = hs
        .iter()
        .map(|h| perspective_strength(h, &obj))
        .fold(0.0, f64::max);
    if strength < 0.01 {
        return Err(JigError::Calibration(format!(
            "degenerate views: all {} boards are nearly fronto-parallel (largest perspective \
             change across a board {:.2} %); tilt the board 20-45 degrees in several views",
            views.len(),
            strength * 100.0
        )));
    }
    // Work in pixel coordinates centred and scaled by the image size for conditioning.
    let s = f64::from(width + height) / 2.0;
    let (c0, c1) = (
        (f64::from(width) - 1.0) / 2.0,
        (f64::from(height) - 1.0) / 2.0,
    );
    let nmat = Matrix3::new(1.0 / s, 0.0, -c0 / s, 0.0, 1.0 / s, -c1 / s, 0.0, 0.0, 1.0);
    let mut a = DMatrix::<f64>::zeros(2 * hs.len() + 1, 6);
    for (k, h) in hs.iter().enumerate() {
        let hn = nmat * h;
        let hcol = |i: usize| hn.column(i).into_owned();
        let vij = |i: usize, j: usize| {
            let (hi, hj) = (hcol(i), hcol(j));
            [
                hi[0] * hj[0],
                hi[0] * hj[1] + hi[1] * hj[0],
                hi[1] * hj[1],
                hi[2] * hj[0] + hi[0] * hj[2],
                hi[2] * hj[1] + hi[1] * hj[2],
                hi[2] * hj[2],
            ]
        };
        let (v12, v11, v22) = (vij(0, 1), vij(0, 0), vij(1, 1));
        let hn_norm = hn.norm();
        for c in 0..6 {
            a[(2 * k, c)] = v12[c] / (hn_norm * hn_norm);
            a[(2 * k + 1, c)] = (v11[c] - v22[c]) / (hn_norm * hn_norm);
        }
    }
    // Zero skew: B12 = 0.
    a[(2 * hs.len(), 1)] = 1.0;
    let b = smallest_right_singular_vector(a)?;
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let den = b11 * b22 - b12 * b12;
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    let alpha2 = lambda / b11;
    let beta2 = lambda * b11 / den;
    if !(alpha2 > 0.0 && beta2 > 0.0 && alpha2.is_finite() && beta2.is_finite()) {
        return Err(JigError::Calibration(
            "degenerate views: Zhang's closed form has no positive-definite solution \
             (too little variety of board orientation)"
                .into(),
        ));
    }
    let (alpha, beta) = (alpha2.sqrt(), beta2.sqrt());
    let u0 = -b13 * alpha2 / lambda;
    let kn = Matrix3::new(alpha, 0.0, u0, 0.0, beta, v0, 0.0, 0.0, 1.0);
    let ninv = nmat
        .try_inverse()
        .ok_or_else(|| JigError::Calibration("image size".into()))?;
    let k = ninv * kn;
    let camera = PinholeCamera::new(
        width,
        height,
        lens,
        [k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)]],
        &vec![0.0; lens.n_distortion()],
    )?;
    let poses = hs
        .iter()
        .map(|h| pose_from_homography(&k, h))
        .collect::<Result<Vec<_>, _>>()?;
    Ok((camera, poses))
}

/// The least-squares problem over intrinsics and poses.
struct Problem<'a> {
    obj: &'a [Vector3<f64>],
    views: &'a [View],
    inlier: &'a [Vec<bool>],
    /// Free intrinsic parameter indices.
    free: Vec<usize>,
    /// Whether poses are free.
    poses_free: bool,
}

impl Problem<'_> {
    fn n_rows(&self) -> usize {
        2 * self.inlier.iter().flatten().filter(|b| **b).count()
    }
    fn n_cols(&self) -> usize {
        self.free.len()
            + if self.poses_free {
                6 * self.views.len()
            } else {
                0
            }
    }

    fn evaluate(
        &self,
        cam: &PinholeCamera,
        poses: &[Pose],
        jac: Option<&mut Mat<f64>>,
    ) -> Result<Vec<f64>, JigError> {
        let mut r = Vec::with_capacity(self.n_rows());
        let nf = self.free.len();
        let mut jac = jac;
        let mut row = 0;
        for (v, view) in self.views.iter().enumerate() {
            for (c, obs) in view.corners.iter().enumerate() {
                if !self.inlier[v][c] {
                    continue;
                }
                let xb = poses[v].rotation * self.obj[c];
                let xc = xb + poses[v].translation;
                let proj = cam.project_with_jacobian(&xc).ok_or_else(|| {
                    JigError::Calibration(format!(
                        "corner {c} of view '{}' is behind the camera",
                        view.name
                    ))
                })?;
                r.push(proj.pixel.x - obs.x);
                r.push(proj.pixel.y - obs.y);
                if let Some(j) = jac.as_deref_mut() {
                    for (col, &p) in self.free.iter().enumerate() {
                        j[(row, col)] = proj.d_params[0][p];
                        j[(row + 1, col)] = proj.d_params[1][p];
                    }
                    if self.poses_free {
                        let dw = -(proj.d_point * skew(&xb));
                        let base = nf + 6 * v;
                        for i in 0..3 {
                            j[(row, base + i)] = dw[(0, i)];
                            j[(row + 1, base + i)] = dw[(1, i)];
                            j[(row, base + 3 + i)] = proj.d_point[(0, i)];
                            j[(row + 1, base + 3 + i)] = proj.d_point[(1, i)];
                        }
                    }
                }
                row += 2;
            }
        }
        Ok(r)
    }

    fn apply(
        &self,
        cam: &PinholeCamera,
        poses: &[Pose],
        step: &[f64],
    ) -> (PinholeCamera, Vec<Pose>) {
        let mut c = cam.clone();
        for (k, &p) in self.free.iter().enumerate() {
            c.params[p] += step[k];
        }
        let nf = self.free.len();
        let poses = poses
            .iter()
            .enumerate()
            .map(|(v, pose)| {
                if self.poses_free {
                    let s = &step[nf + 6 * v..nf + 6 * v + 6];
                    pose.perturbed(
                        &Vector3::new(s[0], s[1], s[2]),
                        &Vector3::new(s[3], s[4], s[5]),
                    )
                } else {
                    *pose
                }
            })
            .collect();
        (c, poses)
    }
}

/// The problem's residuals and row-major Jacobian at `state`, as the shared solver takes them.
fn evaluation(
    problem: &Problem<'_>,
    state: &(PinholeCamera, Vec<Pose>),
) -> Result<Evaluation, JigError> {
    let (n, k) = (problem.n_rows(), problem.n_cols());
    let mut jac = Mat::<f64>::zeros(n, k);
    let residuals = problem.evaluate(&state.0, &state.1, Some(&mut jac))?;
    let jacobian = (0..n)
        .flat_map(|row| (0..k).map(move |c| (row, c)))
        .map(|(row, c)| jac[(row, c)])
        .collect();
    Ok(Evaluation {
        residuals,
        jacobian,
    })
}

/// Levenberg–Marquardt on the problem through `laserprof_stats::nls`, the poses stepped by a
/// small rotation (`Problem::apply`); at most 200 iterations, and a scaled step below 1e-14
/// counts as converged (noise-free data must be recovered to ~1e-9 px).
fn solve(
    problem: &Problem<'_>,
    cam: &mut PinholeCamera,
    poses: &mut Vec<Pose>,
) -> Result<(), JigError> {
    let (n, k) = (problem.n_rows(), problem.n_cols());
    if n <= k {
        return Err(JigError::Calibration(format!(
            "{n} residuals cannot determine {k} parameters"
        )));
    }
    let options = NlsOptions {
        max_iterations: 200,
        step_tolerance: 1e-14,
        ..NlsOptions::default()
    };
    let solution = levenberg_marquardt_on(
        (cam.clone(), poses.clone()),
        k,
        &options,
        |state: &(PinholeCamera, Vec<Pose>), step: &[f64]| problem.apply(&state.0, &state.1, step),
        |state: &(PinholeCamera, Vec<Pose>)| evaluation(problem, state),
    )?;
    (*cam, *poses) = solution.params;
    if !cam.params.iter().all(|p| p.is_finite()) {
        return Err(JigError::Calibration("the fit diverged".into()));
    }
    Ok(())
}

fn free_params(lens: LensModel, fixed: &[String]) -> Result<Vec<usize>, JigError> {
    let names = lens.param_names();
    for f in fixed {
        if !names.contains(&f.as_str()) {
            return Err(JigError::InvalidArgument(format!(
                "cannot fix '{f}': the {:?} model's parameters are {}",
                lens,
                names.join(", ")
            )));
        }
    }
    Ok((0..names.len())
        .filter(|&i| !fixed.iter().any(|f| f == names[i]))
        .collect())
}

/// Calibrates intrinsics and distortion from chessboard views of one camera.
///
/// # Errors
/// [`JigError::Calibration`] for fewer than 3 views, degenerate (fronto-parallel) views, a fit
/// that fails or a rank-deficient Jacobian; [`JigError::InvalidArgument`] for an unknown fixed
/// parameter name.
pub fn calibrate(
    views: &[View],
    board: &BoardGeometry,
    width: u32,
    height: u32,
    opts: &CalibrationOptions,
) -> Result<Calibration, JigError> {
    let free = free_params(opts.lens, &opts.fixed)?;
    let (mut cam, mut poses) = zhang_initial(views, board, width, height, opts.lens)?;
    let obj = board.object_points();
    let mut inlier: Vec<Vec<bool>> = views.iter().map(|v| vec![true; v.corners.len()]).collect();
    let mut rejected = 0;
    // Fit without distortion first (the closed form has none), then with it.
    let start_free: Vec<usize> = free.iter().copied().filter(|&p| p < 4).collect();
    let pre = Problem {
        obj: &obj,
        views,
        inlier: &inlier,
        free: start_free,
        poses_free: true,
    };
    solve(&pre, &mut cam, &mut poses)?;
    for _round in 0..10 {
        let problem = Problem {
            obj: &obj,
            views,
            inlier: &inlier,
            free: free.clone(),
            poses_free: true,
        };
        solve(&problem, &mut cam, &mut poses)?;
        if !opts.reject_outliers {
            break;
        }
        let r = problem.evaluate(&cam, &poses, None)?;
        let (n, k) = (problem.n_rows(), problem.n_cols());
        let sigma2 = r.iter().map(|x| x * x).sum::<f64>() / (n - k) as f64;
        let threshold = sigma2 * 2.0 * (100.0 * (n / 2) as f64).ln();
        let mut idx = 0;
        let mut dropped = 0;
        for used in inlier.iter_mut().flatten() {
            if !*used {
                continue;
            }
            let e2 = r[idx] * r[idx] + r[idx + 1] * r[idx + 1];
            idx += 2;
            if e2 > threshold {
                *used = false;
                dropped += 1;
            }
        }
        rejected += dropped;
        if dropped == 0 {
            break;
        }
    }
    let problem = Problem {
        obj: &obj,
        views,
        inlier: &inlier,
        free: free.clone(),
        poses_free: true,
    };
    let at_solution = evaluation(&problem, &(cam.clone(), poses.clone()))?;
    let (n, k) = (problem.n_rows(), problem.n_cols());
    let ss: f64 = at_solution.residuals.iter().map(|x| x * x).sum();
    let svd = JacobianSvd::new(&at_solution.jacobian, k, 1e-12)?;
    if svd.rank() < k {
        return Err(JigError::Calibration(format!(
            "the views do not determine all parameters (Jacobian condition {:.1e}); add views \
             with more tilt, or fix some distortion terms",
            svd.condition()
        )));
    }
    // s^2 = SS / (n - k) at full rank: the n - k degrees-of-freedom correction.
    let sigma2 = ss / (n - k) as f64;
    let free_covariance = svd.covariance(ss);
    let np = opts.lens.n_params();
    let mut covariance = vec![vec![0.0; np]; np];
    for (a, &pa) in free.iter().enumerate() {
        for (b, &pb) in free.iter().enumerate() {
            covariance[pa][pb] = free_covariance[a * k + b];
        }
    }
    let std = (0..np).map(|i| covariance[i][i].max(0.0).sqrt()).collect();
    // Residuals of every corner (rejected ones too).
    let all_in: Vec<Vec<bool>> = views.iter().map(|v| vec![true; v.corners.len()]).collect();
    let full = Problem {
        obj: &obj,
        views,
        inlier: &all_in,
        free: Vec::new(),
        poses_free: false,
    };
    let r_all = full.evaluate(&cam, &poses, None)?;
    let mut residuals = Vec::new();
    let mut per_view_rms = Vec::new();
    let mut worst = WorstCorner {
        view: 0,
        corner: 0,
        residual_px: -1.0,
    };
    let mut idx = 0;
    let mut total = 0.0;
    let mut count = 0usize;
    for (vi, view) in views.iter().enumerate() {
        let mut rv = Vec::new();
        let (mut sv, mut nv) = (0.0, 0usize);
        for (c, &used) in inlier[vi].iter().enumerate().take(view.corners.len()) {
            let e = [r_all[idx], r_all[idx + 1]];
            idx += 2;
            let e2 = e[0] * e[0] + e[1] * e[1];
            if used {
                sv += e2;
                nv += 1;
                if e2.sqrt() > worst.residual_px {
                    worst = WorstCorner {
                        view: vi,
                        corner: c,
                        residual_px: e2.sqrt(),
                    };
                }
            }
            rv.push(e);
        }
        total += sv;
        count += nv;
        per_view_rms.push(if nv > 0 {
            (sv / nv as f64).sqrt()
        } else {
            f64::NAN
        });
        residuals.push(rv);
    }
    Ok(Calibration {
        camera: cam,
        std,
        covariance,
        poses,
        residuals,
        inlier,
        rms_px: (total / count.max(1) as f64).sqrt(),
        per_view_rms,
        worst,
        sigma_px: sigma2.sqrt(),
        n_residuals: n,
        n_free: k,
        rejected,
        view_names: views.iter().map(|v| v.name.clone()).collect(),
    })
}

/// The pose of a board seen by a calibrated camera: homography of the undistorted corners,
/// then Levenberg–Marquardt on the reprojection error (intrinsics fixed).
///
/// # Errors
/// [`JigError::Calibration`] when the corners cannot be undistorted or the fit fails.
pub fn estimate_pose(
    camera: &PinholeCamera,
    board: &BoardGeometry,
    corners: &[Vector2<f64>],
) -> Result<Pose, JigError> {
    let obj = board.object_points();
    if corners.len() != obj.len() {
        return Err(JigError::Calibration(format!(
            "{} corners for a {} board",
            corners.len(),
            board.size
        )));
    }
    let norm: Vec<Vector2<f64>> = corners
        .iter()
        .map(|p| camera.undistort(p))
        .collect::<Result<_, _>>()?;
    let h = homography(&obj, &norm)?;
    let mut pose = pose_from_homography(&Matrix3::identity(), &h)?;
    let views = [View {
        name: "pose".into(),
        corners: corners.to_vec(),
    }];
    let inlier = vec![vec![true; corners.len()]];
    let problem = Problem {
        obj: &obj,
        views: &views,
        inlier: &inlier,
        free: Vec::new(),
        poses_free: true,
    };
    let mut cam = camera.clone();
    let mut poses = vec![pose];
    solve(&problem, &mut cam, &mut poses)?;
    pose = poses[0];
    Ok(pose)
}

/// Two calibrations from disjoint halves of the views (even and odd indices) and how far
/// apart they project over the image.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CrossValidation {
    /// Calibration from the even-numbered views.
    pub first: Calibration,
    /// Calibration from the odd-numbered views.
    pub second: Calibration,
    /// RMS over a 16 x 12 grid of pixels of the distance between a pixel and its ray, as
    /// unprojected by the first camera, projected by the second.
    pub rms_difference_px: f64,
    /// The largest difference over the grid.
    pub max_difference_px: f64,
}

/// Calibrates two disjoint halves of the views and compares them over the image.
///
/// # Errors
/// As [`calibrate`], for either half (each needs at least 3 views).
pub fn cross_validate(
    views: &[View],
    board: &BoardGeometry,
    width: u32,
    height: u32,
    opts: &CalibrationOptions,
) -> Result<CrossValidation, JigError> {
    let even: Vec<View> = views.iter().step_by(2).cloned().collect();
    let odd: Vec<View> = views.iter().skip(1).step_by(2).cloned().collect();
    let first = calibrate(&even, board, width, height, opts)?;
    let second = calibrate(&odd, board, width, height, opts)?;
    let (rms, max) = projection_difference(&first.camera, &second.camera)?;
    Ok(CrossValidation {
        first,
        second,
        rms_difference_px: rms,
        max_difference_px: max,
    })
}

/// RMS and maximum, over a 16 x 12 grid spanning the image, of `|project_b(ray_a(p)) - p|`.
///
/// # Errors
/// [`JigError::Calibration`] when a grid pixel cannot be unprojected.
pub fn projection_difference(a: &PinholeCamera, b: &PinholeCamera) -> Result<(f64, f64), JigError> {
    let (w, h) = (f64::from(a.width) - 1.0, f64::from(a.height) - 1.0);
    let mut ss = 0.0;
    let mut max: f64 = 0.0;
    let mut n = 0;
    for j in 0..12 {
        for i in 0..16 {
            let p = Vector2::new(w * i as f64 / 15.0, h * j as f64 / 11.0);
            let ray = a.ray(&p)?;
            let q = b
                .project(&ray)
                .ok_or_else(|| JigError::Calibration("ray behind the second camera".into()))?;
            let d = (q - p).norm();
            ss += d * d;
            max = max.max(d);
            n += 1;
        }
    }
    Ok(((ss / f64::from(n)).sqrt(), max))
}
