//! The laser plane: laser points (see [`crate::laser_points`]) pooled over board poses and
//! fitted by SVD with iterative rejection.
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

use crate::CameraError;
use crate::pinhole::PinholeCamera;
use crate::svd::smallest_right_singular_vector;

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
    /// When the camera and the plane were refined together ([`crate::joint`]), or the camera's
    /// covariance was carried into a two-step plane ([`crate::plane_covariance`]): the covariance
    /// of the camera parameters (their vector order, fixed ones zero) followed by this plane's
    /// `(a, b, d)`, cross terms included; [`crate::PinholeHead::radius_at`] propagates it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_covariance: Option<Vec<Vec<f64>>>,
}

impl LaserPlane {
    /// The plane `normal . X = distance` with no uncertainty (a board's plane, a simulated
    /// truth), its tangent directions from the normal.
    pub fn exact(normal: Vector3<f64>, distance: f64) -> Self {
        let (e1, e2) = tangent_basis(&normal);
        Self {
            normal,
            distance,
            e1,
            e2,
            covariance: [[0.0; 3]; 3],
            residual_sd: 0.0,
            n_points: 0,
            n_rejected: 0,
            camera_covariance: None,
        }
    }

    /// Intersects the ray through `pixel` with the plane: the 3-D point in the camera frame.
    ///
    /// # Errors
    /// [`CameraError::Calibration`] when the ray is parallel to the plane or meets it behind the
    /// camera, or the pixel cannot be undistorted.
    pub fn intersect(
        &self,
        camera: &PinholeCamera,
        pixel: &Vector2<f64>,
    ) -> Result<Vector3<f64>, CameraError> {
        let ray = camera.ray(pixel)?;
        self.intersect_ray(&ray).ok_or_else(|| {
            CameraError::Calibration(format!(
                "the ray of pixel ({:.2}, {:.2}) does not meet the laser plane in front of the camera",
                pixel.x, pixel.y
            ))
        })
    }

    /// The point where `ray` (camera frame, from the centre) meets the plane in front of the
    /// camera, if it does.
    pub(crate) fn intersect_ray(&self, ray: &Vector3<f64>) -> Option<Vector3<f64>> {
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
    ) -> Result<(Vector3<f64>, Matrix3<f64>), CameraError> {
        let x = self.intersect(camera, pixel)?;
        let jp = self.point_jacobian(&x);
        let cp = Matrix3::from_fn(|i, j| self.covariance[i][j]);
        let cov = jp * cp * jp.transpose() + self.pixel_covariance(camera, &x, sigma_px)?;
        Ok((x, cov))
    }

    /// The 3x3 covariance of the plane point `x` from an isotropic pixel standard uncertainty
    /// `sigma_px` alone (camera and plane held fixed).
    ///
    /// # Errors
    /// [`CameraError::Calibration`] when `x` is behind the camera or the projection is
    /// singular there.
    pub fn pixel_covariance(
        &self,
        camera: &PinholeCamera,
        x: &Vector3<f64>,
        sigma_px: f64,
    ) -> Result<Matrix3<f64>, CameraError> {
        let ray = x / x.z;
        let nr = self.normal.dot(&ray);
        let d = self.distance;
        // Pixel: d ray / d pixel through the inverse of the projection's Jacobian at X.
        let proj = camera
            .project_with_jacobian(x)
            .ok_or_else(|| CameraError::Calibration("point behind the camera".into()))?;
        // Ray r = (x, y, 1): d pixel / d (x, y) = d_point restricted to z = 1 (times z).
        let dpix_dxy = proj.d_point.fixed_columns::<2>(0) * x.z;
        let dxy_dpix = dpix_dxy.try_inverse().ok_or_else(|| {
            CameraError::Calibration("projection is singular at this pixel".into())
        })?;
        // dX/dr for X = d r / (n . r), with r = (x, y, 1).
        let dx_dr = (Matrix3::identity() - ray * self.normal.transpose() / nr) * (d / nr);
        let dx_dpix = dx_dr.fixed_columns::<2>(0) * dxy_dpix;
        Ok(dx_dpix * dx_dpix.transpose() * (sigma_px * sigma_px))
    }

    /// The plane after a small step `(a, b, dd)`: normal `n + a e1 + b e2` renormalised,
    /// distance `d + dd`, with the tangent directions of the new normal.
    pub fn perturbed(&self, a: f64, b: f64, dd: f64) -> Self {
        let normal = (self.normal + self.e1 * a + self.e2 * b).normalize();
        let (e1, e2) = tangent_basis(&normal);
        Self {
            normal,
            distance: self.distance + dd,
            e1,
            e2,
            ..self.clone()
        }
    }
}

/// Two unit vectors orthogonal to `normal` and to each other, `e2 = normal x e1`: the tilt
/// directions of the plane's covariance parameterisation.
pub(crate) fn tangent_basis(normal: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if normal.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = normal.cross(&helper).normalize();
    (e1, normal.cross(&e1))
}

/// Fits a plane to points by SVD of the centred points, with the 3-sigma rejection rule.
///
/// # Errors
/// [`CameraError::Calibration`] for fewer than 4 points (after rejection) or collinear points.
pub fn fit_plane(points: &[Vector3<f64>]) -> Result<LaserPlane, CameraError> {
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
    let (e1, e2) = tangent_basis(&normal);
    let j = DMatrix::from_fn(n, 3, |i, c| match c {
        0 => e1.dot(used[i]),
        1 => e2.dot(used[i]),
        _ => -1.0,
    });
    let svd = j.svd(false, true);
    let vt = svd
        .v_t
        .ok_or_else(|| CameraError::Calibration("SVD failed".into()))?;
    let s = &svd.singular_values;
    if s.min() <= 1e-12 * s.max() {
        return Err(CameraError::Calibration(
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
        camera_covariance: None,
    })
}

fn plane_svd(points: &[Vector3<f64>], keep: &[bool]) -> Result<(Vector3<f64>, f64), CameraError> {
    let used: Vec<&Vector3<f64>> = points
        .iter()
        .zip(keep)
        .filter(|(_, k)| **k)
        .map(|(p, _)| p)
        .collect();
    if used.len() < 4 {
        return Err(CameraError::Calibration(format!(
            "a plane needs at least 4 laser points, got {}",
            used.len()
        )));
    }
    let c = used.iter().copied().sum::<Vector3<f64>>() / used.len() as f64;
    let m = DMatrix::from_fn(used.len(), 3, |i, j| used[i][j] - c[j]);
    let normal = smallest_right_singular_vector(m)?;
    let mut n = Vector3::new(normal[0], normal[1], normal[2]);
    n.normalize_mut();
    let mut d = n.dot(&c);
    if d < 0.0 {
        n = -n;
        d = -d;
    }
    Ok((n, d))
}
