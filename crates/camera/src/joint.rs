//! Joint refinement of a pinhole head: intrinsics, distortion, every board pose and the laser
//! plane in one Levenberg–Marquardt fit, every residual in pixels, seeded by the two-step result
//! ([`crate::calibrate_intrinsics`], then [`crate::plane::fit_plane`] on back-projected laser
//! points).
//!
//! # Residuals
//! - Corners: projected minus observed corner, both coordinates (as the intrinsics fit).
//! - Laser pixels, one residual each: the laser plane meets view `j`'s board plane in a 3-D
//!   line `L(s)`; the residual is the column, on the observation's own row `v`, of the line's
//!   projection, minus the observed column `u` (the row's `s` by Newton on `v(L(s)) = v`).
//!   The laser peak is measured along image rows, so this is the coordinate that carries its
//!   error; the line is projected forward through the distortion (no undistortion in the
//!   residual). The laser rows' Jacobian is taken by central differences (each row depends on
//!   the intrinsics, one pose and the plane only); the corner rows' is analytic.
//!
//! Both kinds share one pixel standard deviation, `sigma^2 = SS / (n - k)` (k counts every free
//! parameter, poses included). The covariance of all parameters is `sigma^2 (J^T J)^-1` from
//! the SVD of the column-scaled Jacobian (`laserprof_stats::nls`, never the normal equations);
//! its camera-and-plane block, cross terms included, is kept in
//! [`LaserPlane::camera_covariance`] for the radius uncertainty.
//!
//! Laser outlier rule: after a fit, a laser pixel whose residual exceeds 3.5 sigma is dropped
//! and the fit repeated, until none is (at most 5 rounds). Corners keep the inlier mask given.

use laserprof_stats::nls::{Evaluation, JacobianSvd, NlsOptions, levenberg_marquardt_on};
use nalgebra::{Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::CameraError;
use crate::board::{BoardGeometry, View};
use crate::intrinsics::{Problem, free_params};
use crate::pinhole::PinholeCamera;
use crate::plane::LaserPlane;
use crate::pose::Pose;

/// The seed and the data of a joint refinement.
#[derive(Debug, Clone)]
pub struct JointInput<'a> {
    /// Every board view (plain chessboard views and laser views alike).
    pub views: &'a [View],
    /// Corners in use per view (the intrinsics fit's inlier mask), same layout as the corners.
    pub inlier: &'a [Vec<bool>],
    /// Laser pixels `(u, v)` per view, same order as `views`; empty for a plain view.
    pub laser: &'a [Vec<Vector2<f64>>],
    /// The board.
    pub board: &'a BoardGeometry,
    /// Camera parameters held at their seed value (names as [`crate::LensModel::param_names`]).
    pub fixed: &'a [String],
}

/// The result of [`refine_jointly`].
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct JointCalibration {
    /// The refined camera.
    pub camera: PinholeCamera,
    /// Standard deviation of each camera parameter (0 for fixed ones).
    pub camera_std: Vec<f64>,
    /// Board -> camera pose of each view.
    pub poses: Vec<Pose>,
    /// The refined plane; its `covariance` is the joint fit's `(a, b, d)` block and its
    /// `camera_covariance` the camera-and-plane block.
    pub plane: LaserPlane,
    /// Pixel standard deviation of the residuals, `sqrt(SS / (n - k))`.
    pub sigma_px: f64,
    /// RMS of the corner residual norms in use, px.
    pub corner_rms_px: f64,
    /// RMS of the laser residuals in use (along the row), px.
    pub laser_rms_px: f64,
    /// Laser residual of every laser pixel per view, px (`NaN` where the line misses the row).
    pub laser_residuals: Vec<Vec<f64>>,
    /// Whether each laser pixel was used.
    pub laser_inlier: Vec<Vec<bool>>,
    /// Number of residuals.
    pub n_residuals: usize,
    /// Number of free parameters (camera, 6 per view, 3 for the plane).
    pub n_free: usize,
}

/// The state the solver steps: camera, poses, plane.
#[derive(Debug, Clone)]
struct State {
    camera: PinholeCamera,
    poses: Vec<Pose>,
    plane: LaserPlane,
}

/// The line where the laser plane meets a board plane (camera frame): a point and a unit
/// direction, or `None` when the planes are parallel.
fn plane_board_line(plane: &LaserPlane, pose: &Pose) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let nb = pose.normal();
    let dir = plane.normal.cross(&nb).try_normalize(1e-9)?;
    let m = Matrix3::from_rows(&[plane.normal.transpose(), nb.transpose(), dir.transpose()]);
    let rhs = Vector3::new(plane.distance, nb.dot(&pose.translation), 0.0);
    Some((m.try_inverse()? * rhs, dir))
}

/// Where the ray of `observed` meets the board plane, as the distance along `line` from its
/// point: the start of the row search of [`laser_residual`].
fn line_parameter_of(
    camera: &PinholeCamera,
    pose: &Pose,
    line: &(Vector3<f64>, Vector3<f64>),
    observed: &Vector2<f64>,
) -> f64 {
    let nb = pose.normal();
    camera
        .ray(observed)
        .ok()
        .and_then(|ray| {
            let den = nb.dot(&ray);
            (den.abs() > 1e-12).then(|| {
                line.1
                    .dot(&(ray * (nb.dot(&pose.translation) / den) - line.0))
            })
        })
        .unwrap_or(0.0)
}

/// The laser residual of one pixel (see the module documentation): the projected line's column
/// on the pixel's row minus its column, or `None` when the line does not reach the row in front
/// of the camera. The row search starts at `start` along the line, or at the observed pixel's
/// ray when `None`.
fn laser_residual(
    camera: &PinholeCamera,
    pose: &Pose,
    plane: &LaserPlane,
    observed: &Vector2<f64>,
    start: Option<f64>,
) -> Option<(f64, f64)> {
    let line = plane_board_line(plane, pose)?;
    let (x0, dir) = line;
    let mut s = start.unwrap_or_else(|| line_parameter_of(camera, pose, &line, observed));
    for _ in 0..30 {
        let proj = camera.project_with_jacobian(&(x0 + dir * s))?;
        let f = proj.pixel.y - observed.y;
        if f.abs() < 1e-13 {
            return Some((proj.pixel.x - observed.x, s));
        }
        let dv_ds = proj.d_point.row(1).dot(&dir.transpose());
        if dv_ds.abs() < 1e-15 {
            return None;
        }
        let step = f / dv_ds;
        s -= step;
        if step.abs() <= 1e-15 * (1.0 + s.abs()) {
            break;
        }
    }
    let proj = camera.project(&(x0 + dir * s))?;
    ((proj.y - observed.y).abs() < 1e-9).then_some((proj.x - observed.x, s))
}

/// The joint problem: the corner block from the intrinsics fit, the laser rows here.
struct JointProblem<'a> {
    corners: Problem<'a>,
    laser: &'a [Vec<Vector2<f64>>],
    laser_inlier: Vec<Vec<bool>>,
}

impl JointProblem<'_> {
    fn n_laser(&self) -> usize {
        self.laser_inlier.iter().flatten().filter(|b| **b).count()
    }
    fn n_rows(&self) -> usize {
        self.corners.n_rows() + self.n_laser()
    }
    fn n_cols(&self) -> usize {
        self.corners.n_cols() + 3
    }

    fn apply(&self, state: &State, step: &[f64]) -> State {
        let mut camera = state.camera.clone();
        let nf = self.corners.free.len();
        for (k, &p) in self.corners.free.iter().enumerate() {
            camera.params[p] += step[k];
        }
        let poses = state
            .poses
            .iter()
            .enumerate()
            .map(|(v, pose)| {
                let s = &step[nf + 6 * v..nf + 6 * v + 6];
                pose.perturbed(
                    &Vector3::new(s[0], s[1], s[2]),
                    &Vector3::new(s[3], s[4], s[5]),
                )
            })
            .collect();
        let p = &step[self.n_cols() - 3..];
        State {
            camera,
            poses,
            plane: state.plane.perturbed(p[0], p[1], p[2]),
        }
    }

    /// Every laser residual of view `v` (used or not) at `state`.
    fn laser_residuals(&self, state: &State, v: usize) -> Vec<Option<f64>> {
        self.laser[v]
            .iter()
            .map(|obs| {
                laser_residual(&state.camera, &state.poses[v], &state.plane, obs, None)
                    .map(|(r, _)| r)
            })
            .collect()
    }

    fn evaluate(&self, state: &State) -> Result<Evaluation, CameraError> {
        let (n, k) = (self.n_rows(), self.n_cols());
        let nc = self.corners.n_rows();
        let mut jacobian = vec![0.0; n * k];
        let mut residuals =
            self.corners
                .evaluate(&state.camera, &state.poses, Some((&mut jacobian, k)))?;
        let nf = self.corners.free.len();
        let mut row = nc;
        for v in 0..self.laser.len() {
            let used: Vec<usize> = (0..self.laser[v].len())
                .filter(|&i| self.laser_inlier[v][i])
                .collect();
            if used.is_empty() {
                continue;
            }
            // The perturbed states start their row search where the unperturbed one ended.
            let at = |s: &State, starts: &[Option<f64>]| -> Result<Vec<(f64, f64)>, CameraError> {
                used.iter()
                    .zip(starts)
                    .map(|(&i, &start)| {
                        laser_residual(&s.camera, &s.poses[v], &s.plane, &self.laser[v][i], start)
                            .ok_or_else(|| {
                                CameraError::Calibration(format!(
                                    "laser pixel ({:.2}, {:.2}) of view '{}': the laser line \
                                     on the board does not reach its row",
                                    self.laser[v][i].x,
                                    self.laser[v][i].y,
                                    self.corners.views[v].name
                                ))
                            })
                    })
                    .collect()
            };
            let centre = at(state, &vec![None; used.len()])?;
            let starts: Vec<Option<f64>> = centre.iter().map(|(_, s)| Some(*s)).collect();
            residuals.extend(centre.iter().map(|(r, _)| r));
            // The columns this view's laser rows depend on, with their difference steps.
            let mut columns: Vec<(usize, f64)> = self
                .corners
                .free
                .iter()
                .enumerate()
                .map(|(c, &p)| (c, 1e-6 * state.camera.params[p].abs().max(1.0)))
                .collect();
            let t_scale = state.poses[v].translation.norm().max(1.0);
            columns.extend((0..3).map(|i| (nf + 6 * v + i, 1e-6)));
            columns.extend((3..6).map(|i| (nf + 6 * v + i, 1e-6 * t_scale)));
            columns.extend([
                (k - 3, 1e-6),
                (k - 2, 1e-6),
                (k - 1, 1e-6 * state.plane.distance.max(1.0)),
            ]);
            let mut step = vec![0.0; k];
            for (c, h) in columns {
                step[c] = h;
                let plus = at(&self.apply(state, &step), &starts)?;
                step[c] = -h;
                let minus = at(&self.apply(state, &step), &starts)?;
                step[c] = 0.0;
                for (i, ((p, _), (m, _))) in plus.iter().zip(&minus).enumerate() {
                    jacobian[(row + i) * k + c] = (p - m) / (2.0 * h);
                }
            }
            row += used.len();
        }
        Ok(Evaluation {
            residuals,
            jacobian,
        })
    }
}

/// Refines camera, distortion, board poses and laser plane together from the two-step seed
/// (see the module documentation).
///
/// # Errors
/// [`CameraError::InvalidArgument`] when the views, masks, laser lists and poses do not match
/// or a fixed name is unknown; [`CameraError::Calibration`] when the fit fails, a laser pixel's
/// row is not reached by its board's laser line, or the Jacobian is rank-deficient.
pub fn refine_jointly(
    input: &JointInput<'_>,
    seed_camera: &PinholeCamera,
    seed_poses: &[Pose],
    seed_plane: &LaserPlane,
) -> Result<JointCalibration, CameraError> {
    let nv = input.views.len();
    if input.inlier.len() != nv || input.laser.len() != nv || seed_poses.len() != nv {
        return Err(CameraError::InvalidArgument(format!(
            "joint refinement: {nv} views but {} corner masks, {} laser lists and {} poses",
            input.inlier.len(),
            input.laser.len(),
            seed_poses.len()
        )));
    }
    let free = free_params(seed_camera.lens, input.fixed)?;
    let obj = input.board.object_points();
    let mut problem = JointProblem {
        corners: Problem {
            obj: &obj,
            views: input.views,
            inlier: input.inlier,
            free: free.clone(),
            poses_free: true,
        },
        laser: input.laser,
        laser_inlier: input.laser.iter().map(|l| vec![true; l.len()]).collect(),
    };
    let mut state = State {
        camera: seed_camera.clone(),
        poses: seed_poses.to_vec(),
        // Recomputes the tangent directions the plane is stepped along.
        plane: seed_plane.perturbed(0.0, 0.0, 0.0),
    };
    // Every trial point costs a full (partly numerical) Jacobian: a step below 1e-12 of the
    // scaled parameters, or 10 rejected trials, ends the fit (far below any standard error).
    let options = NlsOptions {
        max_iterations: 200,
        max_trials_per_iteration: 10,
        ..NlsOptions::default()
    };
    let mut rejected = 0;
    for _round in 0..5 {
        let (n, k) = (problem.n_rows(), problem.n_cols());
        if n <= k || problem.n_laser() < 4 {
            return Err(CameraError::Calibration(format!(
                "joint refinement: {n} residuals ({} laser pixels) cannot determine {k} \
                 parameters; a plane needs at least 4 laser pixels",
                problem.n_laser()
            )));
        }
        let solution = levenberg_marquardt_on(
            state.clone(),
            k,
            &options,
            |s: &State, step: &[f64]| problem.apply(s, step),
            |s: &State| problem.evaluate(s),
        )?;
        let sigma = (solution.rss() / (n - k) as f64).sqrt();
        state = solution.params;
        let mut dropped = 0;
        for v in 0..nv {
            for (i, r) in problem.laser_residuals(&state, v).into_iter().enumerate() {
                let bad = r.is_none_or(|r| r.abs() > 3.5 * sigma);
                if problem.laser_inlier[v][i] && bad {
                    problem.laser_inlier[v][i] = false;
                    dropped += 1;
                }
            }
        }
        rejected += dropped;
        if dropped == 0 {
            break;
        }
    }
    if !state.camera.params.iter().all(|p| p.is_finite()) {
        return Err(CameraError::Calibration("joint refinement diverged".into()));
    }
    let at_solution = problem.evaluate(&state)?;
    let (n, k) = (problem.n_rows(), problem.n_cols());
    let ss: f64 = at_solution.residuals.iter().map(|r| r * r).sum();
    let svd = JacobianSvd::new(&at_solution.jacobian, k, 1e-12)?;
    if svd.rank() < k {
        return Err(CameraError::Calibration(format!(
            "joint refinement: the views and laser pixels do not determine all parameters \
             (Jacobian condition {:.1e}); add views with more tilt, or fix some distortion terms",
            svd.condition()
        )));
    }
    let full = svd.covariance(ss);
    // The camera parameters (all, fixed ones zero) followed by the plane's (a, b, d).
    let np = state.camera.lens.n_params();
    let index: Vec<Option<usize>> = (0..np)
        .map(|p| free.iter().position(|&f| f == p))
        .chain((k - 3..k).map(Some))
        .collect();
    let camera_covariance: Vec<Vec<f64>> = index
        .iter()
        .map(|a| {
            index
                .iter()
                .map(|b| match (a, b) {
                    (Some(a), Some(b)) => full[a * k + b],
                    _ => 0.0,
                })
                .collect()
        })
        .collect();
    let camera_std = (0..np)
        .map(|p| camera_covariance[p][p].max(0.0).sqrt())
        .collect();
    let nc = problem.corners.n_rows();
    let corner_ss: f64 = at_solution.residuals[..nc].iter().map(|r| r * r).sum();
    let laser_ss: f64 = at_solution.residuals[nc..].iter().map(|r| r * r).sum();
    let n_laser = n - nc;
    let laser_residuals: Vec<Vec<f64>> = (0..nv)
        .map(|v| {
            problem
                .laser_residuals(&state, v)
                .into_iter()
                .map(|r| r.unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    let mut plane = state.plane.clone();
    for (a, row) in plane.covariance.iter_mut().enumerate() {
        for (b, cell) in row.iter_mut().enumerate() {
            *cell = camera_covariance[np + a][np + b];
        }
    }
    plane.residual_sd = plane_distance_sd(&state, &problem);
    plane.n_points = n_laser;
    plane.n_rejected = rejected;
    plane.camera_covariance = Some(camera_covariance);
    Ok(JointCalibration {
        camera: state.camera,
        camera_std,
        poses: state.poses,
        plane,
        sigma_px: (ss / (n - k) as f64).sqrt(),
        corner_rms_px: (corner_ss / (nc / 2).max(1) as f64).sqrt(),
        laser_rms_px: (laser_ss / n_laser.max(1) as f64).sqrt(),
        laser_residuals,
        laser_inlier: problem.laser_inlier,
        n_residuals: n,
        n_free: k,
    })
}

/// The standard deviation, in length units, of the laser pixels' back-projections onto their
/// boards about the plane (the two-step fit's `residual_sd`, for comparison).
fn plane_distance_sd(state: &State, problem: &JointProblem<'_>) -> f64 {
    let mut ss = 0.0;
    let mut count = 0usize;
    for (v, pixels) in problem.laser.iter().enumerate() {
        let pose = &state.poses[v];
        let nb = pose.normal();
        for (i, p) in pixels.iter().enumerate() {
            let Ok(ray) = state.camera.ray(p) else {
                continue;
            };
            if !problem.laser_inlier[v][i] {
                continue;
            }
            let x = ray * (nb.dot(&pose.translation) / nb.dot(&ray));
            ss += (state.plane.normal.dot(&x) - state.plane.distance).powi(2);
            count += 1;
        }
    }
    (ss / count.saturating_sub(3).max(1) as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pinhole::LensModel;

    #[test]
    fn laser_residual_is_zero_on_the_projected_line_and_the_column_offset_beside_it() {
        let camera = PinholeCamera::new(
            640,
            480,
            LensModel::Opencv5,
            [620.0, 615.0, 325.5, 236.0],
            &[-0.18, 0.06, 0.0008, -0.0006, 0.0],
        )
        .unwrap();
        let pose = Pose {
            rotation: nalgebra::Rotation3::from_euler_angles(0.3, -0.2, 0.1),
            translation: Vector3::new(-60.0, -40.0, 400.0),
        };
        let normal = Vector3::new(1.0, 0.05, 0.3).normalize();
        let plane = LaserPlane::exact(normal, normal.dot(&Vector3::new(20.0, 0.0, 400.0)));
        let (x0, dir) = plane_board_line(&plane, &pose).unwrap();
        // The line lies in both planes.
        for s in [-50.0, 0.0, 80.0] {
            let x = x0 + dir * s;
            assert!((plane.normal.dot(&x) - plane.distance).abs() < 1e-9);
            assert!((pose.normal().dot(&(x - pose.translation))).abs() < 1e-9);
        }
        let on_line = camera.project(&(x0 + dir * 30.0)).unwrap();
        let (r, s) = laser_residual(&camera, &pose, &plane, &on_line, None).unwrap();
        assert!(r.abs() < 1e-9 && (s - 30.0).abs() < 1e-6, "{r} at {s}");
        let beside = on_line + Vector2::new(0.7, 0.0);
        let (r, _) = laser_residual(&camera, &pose, &plane, &beside, Some(0.0)).unwrap();
        assert!((r + 0.7).abs() < 1e-9, "{r}");
    }
}
