//! Intrinsic calibration from chessboard views: Zhang's closed form, then Levenberg–Marquardt
//! over all views (intrinsics, distortion and one pose per view) with analytic Jacobians.
//!
//! Each LM step solves the damped, column-scaled system `[J D^-1; sqrt(lambda) I] z = [-r; 0]`
//! through `laserprof_stats::nls` (Householder QR, then the SVD of the triangle); the covariance comes from the thin SVD of the column-scaled
//! Jacobian at the solution, `sigma^2 (J^T J)^-1` with `sigma^2 = SS / (n - k)` (k counts every
//! free parameter, poses included) — never from the normal equations.
//!
//! Outlier rule: after a fit, a corner whose squared residual norm exceeds
//! `sigma^2 * 2 ln(100 N)` (N corners in use) is dropped and the fit repeated, until none is
//! (at most 10 rounds). For Gaussian pixel noise `|r|^2 / sigma^2` is chi-square with 2 degrees
//! of freedom, whose tail is `exp(-t/2)`, so a round wrongly drops any corner with chance 1 %.
//! Below a residual sigma of 1e-6 px the residuals are round-off of exact data (no corner
//! detector measures to a millionth of a pixel) and nothing is dropped.

use laserprof_stats::nls::{Evaluation, JacobianSvd, NlsOptions, levenberg_marquardt_on};
use nalgebra::{Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::CameraError;
use crate::board::{BoardGeometry, View};
use crate::pinhole::{LensModel, PinholeCamera};
use crate::pose::Pose;
use crate::zhang::{homography, pose_from_homography, zhang_initial};

/// Options of [`calibrate_intrinsics`].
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
pub struct CameraCalibration {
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

/// Residual variance (px^2) under which the outlier rule stands down: a sigma of 1e-6 px is
/// round-off of exact corners, and the rule would drop corners for their last digits.
const ROUND_OFF_VARIANCE_PX2: f64 = 1e-12;

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The least-squares problem over intrinsics and poses (the corner block of the joint
/// refinement too, [`crate::joint`]).
pub(crate) struct Problem<'a> {
    pub(crate) obj: &'a [Vector3<f64>],
    pub(crate) views: &'a [View],
    pub(crate) inlier: &'a [Vec<bool>],
    /// Free intrinsic parameter indices.
    pub(crate) free: Vec<usize>,
    /// Whether poses are free.
    pub(crate) poses_free: bool,
}

impl Problem<'_> {
    pub(crate) fn n_rows(&self) -> usize {
        2 * self.inlier.iter().flatten().filter(|b| **b).count()
    }
    pub(crate) fn n_cols(&self) -> usize {
        self.free.len()
            + if self.poses_free {
                6 * self.views.len()
            } else {
                0
            }
    }

    /// The residuals at (`cam`, `poses`) and, given `jac = (buffer, stride)`, the Jacobian
    /// written row-major into `buffer` (row `i` at `i * stride`, this problem's columns first):
    /// the layout the solver takes, so no copy (the joint fit appends its own columns).
    pub(crate) fn evaluate(
        &self,
        cam: &PinholeCamera,
        poses: &[Pose],
        jac: Option<(&mut [f64], usize)>,
    ) -> Result<Vec<f64>, CameraError> {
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
                    CameraError::Calibration(format!(
                        "corner {c} of view '{}' is behind the camera",
                        view.name
                    ))
                })?;
                r.push(proj.pixel.x - obs.x);
                r.push(proj.pixel.y - obs.y);
                if let Some((j, stride)) = jac.as_mut() {
                    let (first, second) =
                        j[row * *stride..(row + 2) * *stride].split_at_mut(*stride);
                    for (col, &p) in self.free.iter().enumerate() {
                        first[col] = proj.d_params[0][p];
                        second[col] = proj.d_params[1][p];
                    }
                    if self.poses_free {
                        let dw = -(proj.d_point * skew(&xb));
                        let base = nf + 6 * v;
                        for i in 0..3 {
                            first[base + i] = dw[(0, i)];
                            second[base + i] = dw[(1, i)];
                            first[base + 3 + i] = proj.d_point[(0, i)];
                            second[base + 3 + i] = proj.d_point[(1, i)];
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
) -> Result<Evaluation, CameraError> {
    let (n, k) = (problem.n_rows(), problem.n_cols());
    let mut jacobian = vec![0.0; n * k];
    let residuals = problem.evaluate(&state.0, &state.1, Some((&mut jacobian, k)))?;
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
) -> Result<(), CameraError> {
    let (n, k) = (problem.n_rows(), problem.n_cols());
    if n <= k {
        return Err(CameraError::Calibration(format!(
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
        return Err(CameraError::Calibration("the fit diverged".into()));
    }
    Ok(())
}

pub(crate) fn free_params(lens: LensModel, fixed: &[String]) -> Result<Vec<usize>, CameraError> {
    let names = lens.param_names();
    for f in fixed {
        if !names.contains(&f.as_str()) {
            return Err(CameraError::InvalidArgument(format!(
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
/// [`CameraError::Calibration`] for fewer than 3 views, degenerate (fronto-parallel) views, a fit
/// that fails or a rank-deficient Jacobian; [`CameraError::InvalidArgument`] for an unknown fixed
/// parameter name.
pub fn calibrate_intrinsics(
    views: &[View],
    board: &BoardGeometry,
    width: u32,
    height: u32,
    opts: &CalibrationOptions,
) -> Result<CameraCalibration, CameraError> {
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
        if sigma2 < ROUND_OFF_VARIANCE_PX2 {
            break;
        }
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
        return Err(CameraError::Calibration(format!(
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
    Ok(CameraCalibration {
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
/// [`CameraError::Calibration`] when the corners cannot be undistorted or the fit fails.
pub fn estimate_pose(
    camera: &PinholeCamera,
    board: &BoardGeometry,
    corners: &[Vector2<f64>],
) -> Result<Pose, CameraError> {
    let obj = board.object_points();
    if corners.len() != obj.len() {
        return Err(CameraError::Calibration(format!(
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
    let start = pose_from_homography(&Matrix3::identity(), &h)?;
    refine_pose(camera, &obj, corners, start)
}

/// The board pose that best reprojects `corners` (as many as `obj`, checked by the caller)
/// through the fixed `camera`, by Levenberg–Marquardt from `start`. Callers that re-pose a board
/// for a slightly perturbed camera (central differences) start from the unperturbed pose: the
/// same minimum in a step or two instead of the whole descent from the homography.
pub(crate) fn refine_pose(
    camera: &PinholeCamera,
    obj: &[Vector3<f64>],
    corners: &[Vector2<f64>],
    start: Pose,
) -> Result<Pose, CameraError> {
    let views = [View {
        name: "pose".into(),
        corners: corners.to_vec(),
    }];
    let inlier = vec![vec![true; corners.len()]];
    let problem = Problem {
        obj,
        views: &views,
        inlier: &inlier,
        free: Vec::new(),
        poses_free: true,
    };
    let mut cam = camera.clone();
    let mut poses = vec![start];
    solve(&problem, &mut cam, &mut poses)?;
    Ok(poses[0])
}
