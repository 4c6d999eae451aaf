//! The laser plane: laser pixels on a chessboard, back-projected onto the board plane, pooled
//! over poses and fitted by SVD with iterative rejection.
//!
//! Rejection rule: a point farther from the plane than 3 residual standard deviations is dropped
//! and the plane refitted, until none is (at most 10 rounds).
//!
//! The plane's covariance is that of `(a, b, d)`: the normal tilts `a`, `b` along two unit
//! vectors `e1`, `e2` orthogonal to it (`n' ~ n + a e1 + b e2`) and the offset `d` of
//! `n . X = d`, from the SVD of the Jacobian of the point-plane distances, times the residual
//! variance with `n - 3` degrees of freedom.

use nalgebra::{DMatrix, Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::corners::GrayImage;
use super::intrinsics::BoardGeometry;
use super::model::{PinholeCamera, Pose};
use crate::JigError;

/// A fitted plane `normal . X = distance` (camera frame) with its uncertainty.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaserPlane {
    /// Unit normal, pointing away from the camera centre (`distance > 0`).
    pub normal: Vector3<f64>,
    /// Distance of the plane from the camera centre, in the board's length unit.
    pub distance: f64,
    /// First tangent direction of the covariance parameterisation.
    pub e1: Vector3<f64>,
    /// Second tangent direction.
    pub e2: Vector3<f64>,
    /// Covariance of `(a, b, d)` (see the module documentation).
    pub covariance: [[f64; 3]; 3],
    /// Residual standard deviation of the points about the plane.
    pub residual_sd: f64,
    /// Points used.
    pub n_points: usize,
    /// Points rejected by the 3-sigma rule.
    pub n_rejected: usize,
}

impl LaserPlane {
    /// Intersects the ray through `pixel` with the plane: the 3-D point in the camera frame.
    ///
    /// # Errors
    /// [`JigError::Calibration`] when the ray is parallel to the plane or meets it behind the
    /// camera, or the pixel cannot be undistorted.
    pub fn intersect(
        &self,
        camera: &PinholeCamera,
        pixel: &Vector2<f64>,
    ) -> Result<Vector3<f64>, JigError> {
        let ray = camera.ray(pixel)?;
        self.intersect_ray(&ray).ok_or_else(|| {
            JigError::Calibration(format!(
                "the ray of pixel ({:.2}, {:.2}) does not meet the laser plane in front of the camera",
                pixel.x, pixel.y
            ))
        })
    }

    fn intersect_ray(&self, ray: &Vector3<f64>) -> Option<Vector3<f64>> {
        let den = self.normal.dot(ray);
        if den.abs() < 1e-12 {
            return None;
        }
        let s = self.distance / den;
        (s > 0.0).then(|| ray * s)
    }

    /// d X / d (a, b, d) for the intersection point `x` of a fixed ray (columns in that order).
    pub fn point_jacobian(&self, x: &Vector3<f64>) -> Matrix3<f64> {
        let ray = x / x.z;
        let nr = self.normal.dot(&ray);
        let d = self.distance;
        let mut jp = Matrix3::zeros();
        jp.set_column(0, &(-d * self.e1.dot(&ray) / (nr * nr) * ray));
        jp.set_column(1, &(-d * self.e2.dot(&ray) / (nr * nr) * ray));
        jp.set_column(2, &(ray / nr));
        jp
    }

    /// The point for `pixel` and its 3x3 covariance from the plane's covariance and an
    /// isotropic pixel standard uncertainty `sigma_px` (first-order propagation with the
    /// analytic derivatives of `X = d r / (n . r)`).
    ///
    /// # Errors
    /// As [`LaserPlane::intersect`].
    pub fn intersect_with_covariance(
        &self,
        camera: &PinholeCamera,
        pixel: &Vector2<f64>,
        sigma_px: f64,
    ) -> Result<(Vector3<f64>, Matrix3<f64>), JigError> {
        let x = self.intersect(camera, pixel)?;
        let ray = x / x.z;
        let nr = self.normal.dot(&ray);
        let d = self.distance;
        let jp = self.point_jacobian(&x);
        let cp = Matrix3::from_fn(|i, j| self.covariance[i][j]);
        // Pixel: d ray / d pixel through the inverse of the projection's Jacobian at X.
        let proj = camera
            .project_with_jacobian(&x)
            .ok_or_else(|| JigError::Calibration("point behind the camera".into()))?;
        // Ray r = (x, y, 1): d pixel / d (x, y) = d_point restricted to z = 1 (times z).
        let dpix_dxy = proj.d_point.fixed_columns::<2>(0) * x.z;
        let dxy_dpix = dpix_dxy
            .try_inverse()
            .ok_or_else(|| JigError::Calibration("projection is singular at this pixel".into()))?;
        // dX/dr for X = d r / (n . r), with r = (x, y, 1).
        let dx_dr = (Matrix3::identity() - ray * self.normal.transpose() / nr) * (d / nr);
        let dx_dpix = dx_dr.fixed_columns::<2>(0) * dxy_dpix;
        let cov = jp * cp * jp.transpose() + dx_dpix * dx_dpix.transpose() * (sigma_px * sigma_px);
        Ok((x, cov))
    }
}

/// Fits a plane to points by SVD of the centred points, with the 3-sigma rejection rule.
///
/// # Errors
/// [`JigError::Calibration`] for fewer than 4 points (after rejection) or collinear points.
pub fn fit_plane(points: &[Vector3<f64>]) -> Result<LaserPlane, JigError> {
    let mut keep = vec![true; points.len()];
    let mut rejected = 0;
    for _ in 0..10 {
        let (normal, distance) = plane_svd(points, &keep)?;
        let used: Vec<f64> = points
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(p, _)| normal.dot(p) - distance)
            .collect();
        let sd = (used.iter().map(|r| r * r).sum::<f64>() / (used.len() - 3) as f64).sqrt();
        let mut dropped = 0;
        for (p, k) in points.iter().zip(keep.iter_mut()) {
            if *k && (normal.dot(p) - distance).abs() > 3.0 * sd {
                *k = false;
                dropped += 1;
            }
        }
        rejected += dropped;
        if dropped == 0 {
            break;
        }
    }
    let (normal, distance) = plane_svd(points, &keep)?;
    let used: Vec<&Vector3<f64>> = points
        .iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(p, _)| p)
        .collect();
    let n = used.len();
    let ss: f64 = used
        .iter()
        .map(|p| (normal.dot(p) - distance).powi(2))
        .sum();
    let var = ss / (n - 3) as f64;
    let helper = if normal.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = normal.cross(&helper).normalize();
    let e2 = normal.cross(&e1);
    let j = DMatrix::from_fn(n, 3, |i, c| match c {
        0 => e1.dot(used[i]),
        1 => e2.dot(used[i]),
        _ => -1.0,
    });
    let svd = j.svd(false, true);
    let vt = svd
        .v_t
        .ok_or_else(|| JigError::Calibration("SVD failed".into()))?;
    let s = &svd.singular_values;
    if s.min() <= 1e-12 * s.max() {
        return Err(JigError::Calibration(
            "laser points are collinear: the plane is undetermined".into(),
        ));
    }
    let mut covariance = [[0.0; 3]; 3];
    for (a, row) in covariance.iter_mut().enumerate() {
        for (b, cell) in row.iter_mut().enumerate() {
            *cell = var
                * (0..3)
                    .map(|m| vt[(m, a)] * vt[(m, b)] / (s[m] * s[m]))
                    .sum::<f64>();
        }
    }
    Ok(LaserPlane {
        normal,
        distance,
        e1,
        e2,
        covariance,
        residual_sd: var.sqrt(),
        n_points: n,
        n_rejected: rejected,
    })
}

fn plane_svd(points: &[Vector3<f64>], keep: &[bool]) -> Result<(Vector3<f64>, f64), JigError> {
    let used: Vec<&Vector3<f64>> = points
        .iter()
        .zip(keep)
        .filter(|(_, k)| **k)
        .map(|(p, _)| p)
        .collect();
    if used.len() < 4 {
        return Err(JigError::Calibration(format!(
            "a plane needs at least 4 laser points, got {}",
            used.len()
        )));
    }
    let c = used.iter().copied().sum::<Vector3<f64>>() / used.len() as f64;
    let m = DMatrix::from_fn(used.len(), 3, |i, j| used[i][j] - c[j]);
    let normal = super::intrinsics::smallest_right_singular_vector(m)?;
    let mut n = Vector3::new(normal[0], normal[1], normal[2]);
    n.normalize_mut();
    let mut d = n.dot(&c);
    if d < 0.0 {
        n = -n;
        d = -d;
    }
    Ok((n, d))
}

/// Laser pixels: in each row, the peak of `laser - background` (for a red line on a grey
/// board, the red channel minus the green), located by `laserprof-peak`'s Gaussian fit, kept
/// when its amplitude reaches `threshold` (0..1 of full scale).
pub fn laser_pixels(
    laser: &GrayImage,
    background: &GrayImage,
    threshold: f64,
) -> Vec<Vector2<f64>> {
    let opts = laserprof_peak::DetectorOptions {
        method: laserprof_peak::Method::GaussFit,
        threshold,
        ..Default::default()
    };
    (0..laser.height)
        .filter_map(|v| {
            let row: Vec<f64> = (0..laser.width)
                .map(|u| {
                    let i = v * laser.width + u;
                    f64::from(laser.data[i]) - f64::from(background.data[i])
                })
                .collect();
            let found = laserprof_peak::detect(&row, &opts).ok()?;
            let p = found.peaks.first()?;
            Some(Vector2::new(p.location, v as f64))
        })
        .collect()
}

/// Back-projects laser pixels onto the board plane of a view; keeps the points that fall on the
/// board (within half a square of the outer corners) at least 3 px from any square's edge, where
/// the step in reflectance would bias the laser peak.
///
/// # Errors
/// [`JigError::Calibration`] when a pixel cannot be undistorted.
pub fn board_points(
    camera: &PinholeCamera,
    pose: &Pose,
    board: &BoardGeometry,
    pixels: &[Vector2<f64>],
) -> Result<Vec<Vector3<f64>>, JigError> {
    let n = pose.normal();
    let plane = LaserPlane {
        normal: n,
        distance: n.dot(&pose.translation),
        e1: Vector3::zeros(),
        e2: Vector3::zeros(),
        covariance: [[0.0; 3]; 3],
        residual_sd: 0.0,
        n_points: 0,
        n_rejected: 0,
    };
    let s = board.square;
    let (xmax, ymax) = (
        (board.size.cols - 1) as f64 * s,
        (board.size.rows - 1) as f64 * s,
    );
    let mut out = Vec::new();
    for p in pixels {
        let ray = camera.ray(p)?;
        let Some(x) = plane.intersect_ray(&ray) else {
            continue;
        };
        let b = pose.rotation.inverse() * (x - pose.translation);
        // Keep clear of the squares' edges, where the reflectance step biases the laser peak:
        // 3 px on the board, from the point's depth and the focal length.
        let clear = 3.0 * x.z / camera.fx();
        let edge_gap = |c: f64| {
            let f = (c / s).rem_euclid(1.0);
            f.min(1.0 - f) * s
        };
        if b.x > -0.5 * s
            && b.y > -0.5 * s
            && b.x < xmax + 0.5 * s
            && b.y < ymax + 0.5 * s
            && edge_gap(b.x) > clear
            && edge_gap(b.y) > clear
        {
            out.push(x);
        }
    }
    Ok(out)
}

/// The laser points (camera frame) of one image of the laser line on the chessboard: corners in
/// the green channel, the board pose from them, laser pixels from red minus green, back-projected
/// onto the board plane.
///
/// # Errors
/// The image cannot be read, the board is not found, or the pose cannot be estimated.
pub fn laser_points_from_image(
    camera: &PinholeCamera,
    board: &BoardGeometry,
    path: &std::path::Path,
    threshold: f64,
    opts: &super::corners::CornerOptions,
) -> Result<Vec<Vector3<f64>>, JigError> {
    use super::corners::{Channel, find_corners};
    let img = super::corners::decode_image_file(path)?;
    let green = GrayImage::from_dynamic(&img, Channel::Green);
    let red = GrayImage::from_dynamic(&img, Channel::Red);
    let corners = find_corners(&green, board.size, opts)?;
    let pose = super::intrinsics::estimate_pose(camera, board, &corners)?;
    let pixels = laser_pixels(&red, &green, threshold);
    board_points(camera, &pose, board, &pixels)
}

/// [`laser_points_from_image`] over many images (`rayon`), one result per image in input order.
pub fn laser_points_batch(
    camera: &PinholeCamera,
    board: &BoardGeometry,
    paths: &[std::path::PathBuf],
    threshold: f64,
    opts: &super::corners::CornerOptions,
) -> Vec<Result<Vec<Vector3<f64>>, JigError>> {
    use rayon::prelude::*;
    paths
        .par_iter()
        .map(|p| laser_points_from_image(camera, board, p, threshold, opts))
        .collect()
}
