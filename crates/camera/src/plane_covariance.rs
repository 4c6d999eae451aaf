//! The full covariance of a two-step laser plane: [`crate::plane::fit_plane`] on laser points
//! back-projected through a calibrated camera onto boards posed with that camera. The plane
//! then depends on the camera's parameters (through every ray and every pose) and on each laser
//! view's corners (through its pose), besides the laser points' own scatter; this carries all
//! three into [`LaserPlane::camera_covariance`], so a two-step head's radius uncertainty
//! includes the camera as the joint fit's does.
//!
//! First order, with `G_c = d(a, b, d)/d camera` and `G_j = d(a, b, d)/d pose_j` (central
//! differences of the plane refitted through the same pixels, no rejection):
//!
//! - plane block: `C_fit + sum_j G_j C_j G_j^T + G_c C_c G_c^T`, where `C_fit` is the fit's own
//!   covariance from the points' scatter and `C_j = sigma^2 (J_j^T J_j)^-1` is view `j`'s pose
//!   covariance from its corner reprojection Jacobian `J_j` (camera fixed, `sigma` the corner
//!   pixel standard deviation);
//! - camera-plane cross block: `C_c G_c^T`; camera block: the calibration's `C_c`.
//!
//! The laser views are taken to be photos apart from the intrinsics views, so their corners
//! are independent of the camera's calibration.

use nalgebra::{DMatrix, Matrix3, Vector2, Vector3};

use crate::CameraError;
use crate::board::BoardGeometry;
use crate::intrinsics::{estimate_pose, refine_pose};
use crate::pinhole::PinholeCamera;
use crate::plane::LaserPlane;
use crate::pose::Pose;
use crate::svd::{inverse_gram, smallest_right_singular_vector};

/// One laser view as the two-step plane used it.
#[derive(Debug, Clone, Copy)]
pub struct PlaneView<'a> {
    /// The board's corners in the photo, row-major as the board's object points.
    pub corners: &'a [Vector2<f64>],
    /// The laser pixels whose points the plane was fitted to.
    pub pixels: &'a [Vector2<f64>],
}

/// `plane` (fitted by [`crate::plane::fit_plane`] to the points of `views`' pixels on boards
/// posed with `camera`) with its covariance made full: `covariance` the plane block and
/// `camera_covariance` the camera-and-plane matrix (see the module documentation).
/// `camera_covariance` is the calibration's covariance of the camera parameters (their vector
/// order, zero rows for fixed ones) and `corner_sigma_px` the standard deviation of a corner
/// coordinate (the calibration's residual sigma).
///
/// # Errors
/// [`CameraError::InvalidArgument`] when `camera_covariance` is not square in the camera's
/// parameter count or `corner_sigma_px` is not finite and non-negative;
/// [`CameraError::Calibration`] when a view cannot be posed or a perturbed refit fails.
pub fn with_full_covariance(
    plane: &LaserPlane,
    camera: &PinholeCamera,
    camera_covariance: &[Vec<f64>],
    corner_sigma_px: f64,
    board: &BoardGeometry,
    views: &[PlaneView<'_>],
) -> Result<LaserPlane, CameraError> {
    let np = camera.params.len();
    if camera_covariance.len() != np || camera_covariance.iter().any(|r| r.len() != np) {
        return Err(CameraError::InvalidArgument(format!(
            "the camera covariance must be {np}x{np} (the {:?} parameters)",
            camera.lens
        )));
    }
    if !(corner_sigma_px.is_finite() && corner_sigma_px >= 0.0) {
        return Err(CameraError::InvalidArgument(format!(
            "the corner standard deviation must be finite and >= 0 px, got {corner_sigma_px}"
        )));
    }
    let poses: Vec<Pose> = views
        .iter()
        .map(|v| estimate_pose(camera, board, v.corners))
        .collect::<Result<_, _>>()?;
    let refit = Refit {
        plane,
        views,
        inlier_band: 3.0 * plane.residual_sd,
    };
    let keep = refit.inliers(camera, &poses)?;
    let tilt = |cam: &PinholeCamera, poses: &[Pose]| refit.tilt(cam, poses, &keep);

    // Camera: d(a, b, d)/d parameter by central differences (poses re-estimated each side,
    // from the unperturbed ones).
    let obj = board.object_points();
    let mut g_camera = DMatrix::<f64>::zeros(3, np);
    for (p, row) in camera_covariance.iter().enumerate() {
        if row[p] <= 0.0 {
            continue;
        }
        let h = 1e-6 * camera.params[p].abs().max(1.0);
        let side = |e: f64| -> Result<Vector3<f64>, CameraError> {
            let mut cam = camera.clone();
            cam.params[p] += e;
            let moved: Vec<Pose> = views
                .iter()
                .zip(&poses)
                .map(|(v, pose)| refine_pose(&cam, &obj, v.corners, *pose))
                .collect::<Result<_, _>>()?;
            tilt(&cam, &moved)
        };
        let g = (side(h)? - side(-h)?) / (2.0 * h);
        g_camera.set_column(p, &g);
    }
    let c_camera = DMatrix::from_fn(np, np, |i, j| camera_covariance[i][j]);

    // Poses: each view's pose covariance from its corners, through d(a, b, d)/d pose.
    let mut c_plane = Matrix3::from_fn(|i, j| plane.covariance[i][j]);
    for (j, pose) in poses.iter().enumerate() {
        let step = |k: usize, e: f64| {
            let mut w = Vector3::zeros();
            let mut t = Vector3::zeros();
            if k < 3 {
                w[k] = e;
            } else {
                t[k - 3] = e;
            }
            pose.perturbed(&w, &t)
        };
        let h = |k: usize| {
            if k < 3 {
                1e-6
            } else {
                1e-6 * pose.translation.norm().max(1.0)
            }
        };
        let mut jac = DMatrix::<f64>::zeros(2 * obj.len(), 6);
        let mut g_pose = DMatrix::<f64>::zeros(3, 6);
        for k in 0..6 {
            let (plus, minus) = (step(k, h(k)), step(k, -h(k)));
            for (i, x) in obj.iter().enumerate() {
                let project = |q: &Pose| {
                    camera.project(&q.apply(x)).ok_or_else(|| {
                        CameraError::Calibration(format!(
                            "laser view {j}: a corner of the posed board is behind the camera"
                        ))
                    })
                };
                let d = (project(&plus)? - project(&minus)?) / (2.0 * h(k));
                jac[(2 * i, k)] = d.x;
                jac[(2 * i + 1, k)] = d.y;
            }
            let with = |q: Pose| {
                let mut p = poses.clone();
                p[j] = q;
                tilt(camera, &p)
            };
            let g = (with(plus)? - with(minus)?) / (2.0 * h(k));
            g_pose.set_column(k, &g);
        }
        let c_pose = inverse_gram(jac)? * (corner_sigma_px * corner_sigma_px);
        c_plane += fixed3(&(&g_pose * c_pose * g_pose.transpose()));
    }
    c_plane += fixed3(&(&g_camera * &c_camera * g_camera.transpose()));
    let cross = &c_camera * g_camera.transpose();

    let mut full = vec![vec![0.0; np + 3]; np + 3];
    for i in 0..np + 3 {
        for j in 0..np + 3 {
            full[i][j] = match (i < np, j < np) {
                (true, true) => c_camera[(i, j)],
                (true, false) => cross[(i, j - np)],
                (false, true) => cross[(j, i - np)],
                (false, false) => c_plane[(i - np, j - np)],
            };
        }
    }
    let mut out = plane.clone();
    out.covariance = std::array::from_fn(|i| std::array::from_fn(|j| c_plane[(i, j)]));
    out.camera_covariance = Some(full);
    Ok(out)
}

fn fixed3(m: &DMatrix<f64>) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| m[(i, j)])
}

/// The plane refitted through the views' pixels for another camera or other poses.
#[derive(Clone, Copy)]
struct Refit<'a> {
    plane: &'a LaserPlane,
    views: &'a [PlaneView<'a>],
    /// Points farther from the plane than this were left out of the fit.
    inlier_band: f64,
}

impl Refit<'_> {
    /// Every view's pixels met with its board plane.
    fn points(
        &self,
        camera: &PinholeCamera,
        poses: &[Pose],
    ) -> Result<Vec<Vector3<f64>>, CameraError> {
        let mut out = Vec::new();
        for (v, pose) in self.views.iter().zip(poses) {
            let n = pose.normal();
            let board_plane = LaserPlane::exact(n, n.dot(&pose.translation));
            for px in v.pixels {
                out.push(board_plane.intersect(camera, px)?);
            }
        }
        Ok(out)
    }

    /// Which points the fit kept (within the 3-sigma band of the fitted plane).
    fn inliers(&self, camera: &PinholeCamera, poses: &[Pose]) -> Result<Vec<bool>, CameraError> {
        Ok(self
            .points(camera, poses)?
            .iter()
            // An exact fit (no scatter) kept every point.
            .map(|x| {
                self.inlier_band == 0.0
                    || (self.plane.normal.dot(x) - self.plane.distance).abs() <= self.inlier_band
            })
            .collect())
    }

    /// The refitted plane as `(a, b, d)` about the fitted one.
    fn tilt(
        &self,
        camera: &PinholeCamera,
        poses: &[Pose],
        keep: &[bool],
    ) -> Result<Vector3<f64>, CameraError> {
        let used: Vec<Vector3<f64>> = self
            .points(camera, poses)?
            .into_iter()
            .zip(keep)
            .filter_map(|(x, k)| k.then_some(x))
            .collect();
        if used.len() < 4 {
            return Err(CameraError::Calibration(format!(
                "a plane needs at least 4 laser points, got {}",
                used.len()
            )));
        }
        let centre = used.iter().sum::<Vector3<f64>>() / used.len() as f64;
        let m = DMatrix::from_fn(used.len(), 3, |i, j| used[i][j] - centre[j]);
        let v = smallest_right_singular_vector(m)?;
        let mut normal = Vector3::new(v[0], v[1], v[2]).normalize();
        if normal.dot(&self.plane.normal) < 0.0 {
            normal = -normal;
        }
        Ok(Vector3::new(
            self.plane.e1.dot(&normal),
            self.plane.e2.dot(&normal),
            normal.dot(&centre) - self.plane.distance,
        ))
    }
}
