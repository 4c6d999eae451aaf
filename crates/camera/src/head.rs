//! The head frame and triangulation: a calibrated camera, its laser plane, and the head's point
//! of measurement, so that any pixel of the laser line maps to a 3-D point and a radius.
//!
//! The head frame follows `laserprof-sim`'s jig: the stepper's rotation axis lies in the laser
//! plane; the radial direction `e_r` is the unit vector in the plane orthogonal to the axis
//! (the jig's sliding axis), and a laser point `X` (camera frame) is at radius
//! `r = e_r . X - c` from the axis. The jig's block faces are planes `r = d`, so every row of
//! the laser line on a block at known distance `d` gives `e_r . X - c = d`: `e_r` (one angle in
//! the plane) and `c` are fitted to all rows of all jig images by Gauss–Newton (a 2-parameter
//! problem solved by SVD each step), started from the linear least-squares solution without the
//! unit-length constraint.

use nalgebra::{DMatrix, DVector, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::CameraError;
use crate::pinhole::PinholeCamera;
use crate::plane::LaserPlane;

/// Where the head measures from, in the camera frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeadFrame {
    /// Unit radial direction in the laser plane (orthogonal to the stepper axis).
    pub radial: Vector3<f64>,
    /// Offset: radius = `radial . X - offset`.
    pub offset: f64,
    /// Covariance of `(angle of radial in the plane, offset)`.
    pub covariance: [[f64; 2]; 2],
    /// RMS of `radius - known distance` over the jig samples used.
    pub rms: f64,
    /// Number of jig samples used.
    pub n_samples: usize,
}

/// A full-pinhole head: camera, laser plane and head frame, all lengths in one unit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PinholeHead {
    /// The camera.
    pub camera: PinholeCamera,
    /// Standard deviations of the camera parameters (the calibration's), same layout.
    pub camera_std: Vec<f64>,
    /// The laser plane in the camera frame.
    pub plane: LaserPlane,
    /// The head frame, when tied to a jig.
    pub frame: Option<HeadFrame>,
    /// Standard uncertainty of a laser pixel (px) used when propagating to a radius.
    pub pixel_sigma: f64,
}

/// A radius and its standard uncertainty.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RadiusEstimate {
    /// The 3-D point, camera frame.
    pub point: [f64; 3],
    /// Radius from the stepper axis.
    pub radius: f64,
    /// Standard uncertainty of the radius, first order: plane, head frame and pixel noise, and,
    /// when the plane carries the camera's covariance ([`LaserPlane::camera_covariance`]: joint
    /// or two-step), the camera's own parameters with their correlation to the plane.
    pub u: f64,
}

/// `g^T C g` for a square matrix `C` given by rows.
fn quadratic_form(c: &[Vec<f64>], g: &[f64]) -> f64 {
    c.iter()
        .zip(g)
        .map(|(row, gi)| gi * row.iter().zip(g).map(|(cij, gj)| cij * gj).sum::<f64>())
        .sum()
}

fn plane_basis(plane: &LaserPlane) -> (Vector3<f64>, Vector3<f64>) {
    (plane.e1, plane.e2)
}

impl PinholeHead {
    /// Radius of the laser point seen at `pixel`, with its propagated standard uncertainty.
    ///
    /// # Errors
    /// [`CameraError::Calibration`] when the head has no frame, or the pixel's ray does not meet
    /// the laser plane in front of the camera.
    pub fn radius_at(&self, pixel: &Vector2<f64>) -> Result<RadiusEstimate, CameraError> {
        let frame = self.frame.as_ref().ok_or_else(|| {
            CameraError::Calibration(
                "the head is not tied to a jig: no radial direction and offset".into(),
            )
        })?;
        let x = self.plane.intersect(&self.camera, pixel)?;
        let radius = frame.radial.dot(&x) - frame.offset;
        let pixel_cov = self
            .plane
            .pixel_covariance(&self.camera, &x, self.pixel_sigma)?;
        let jp = self.plane.point_jacobian(&x);
        let g_plane = jp.transpose() * frame.radial;
        let camera_plane_var = match &self.plane.camera_covariance {
            // Camera and plane together, cross terms kept.
            Some(c) => {
                let mut g = self.radius_camera_gradient(frame, pixel)?;
                g.extend(g_plane.iter());
                quadratic_form(c, &g)
            }
            None => {
                let cp = nalgebra::Matrix3::from_fn(|i, j| self.plane.covariance[i][j]);
                (g_plane.transpose() * cp * g_plane)[0]
            }
        };
        // Frame parameters: angle (radial turns about the plane normal) and offset.
        let tangent = self.plane.normal.cross(&frame.radial);
        let g = Vector2::new(tangent.dot(&x), -1.0);
        let cf = nalgebra::Matrix2::from_fn(|i, j| frame.covariance[i][j]);
        let var = camera_plane_var
            + (frame.radial.transpose() * pixel_cov * frame.radial)[0]
            + (g.transpose() * cf * g)[0];
        Ok(RadiusEstimate {
            point: [x.x, x.y, x.z],
            radius,
            u: var.max(0.0).sqrt(),
        })
    }

    /// d radius / d camera parameter at `pixel` (plane and frame fixed), by central differences
    /// of the intersection (the ray goes through the undistortion).
    ///
    /// # Errors
    /// [`CameraError::Calibration`] when a perturbed ray misses the plane.
    pub(crate) fn radius_camera_gradient(
        &self,
        frame: &HeadFrame,
        pixel: &Vector2<f64>,
    ) -> Result<Vec<f64>, CameraError> {
        (0..self.camera.params.len())
            .map(|p| {
                let h = 1e-6 * self.camera.params[p].abs().max(1.0);
                let at = |e: f64| {
                    let mut cam = self.camera.clone();
                    cam.params[p] += e;
                    self.plane
                        .intersect(&cam, pixel)
                        .map(|x| frame.radial.dot(&x))
                };
                Ok((at(h)? - at(-h)?) / (2.0 * h))
            })
            .collect()
    }
}

/// Fits the head frame to jig samples `(pixel, known distance)` from any rows.
///
/// # Errors
/// [`CameraError::Calibration`] for fewer than 3 samples, samples at a single distance, or a ray
/// that misses the plane.
pub fn fit_head_frame(
    camera: &PinholeCamera,
    plane: &LaserPlane,
    samples: &[(Vector2<f64>, f64)],
) -> Result<HeadFrame, CameraError> {
    if samples.len() < 3 {
        return Err(CameraError::Calibration(format!(
            "the head frame needs at least 3 jig samples, got {}",
            samples.len()
        )));
    }
    let dmin = samples.iter().map(|s| s.1).fold(f64::MAX, f64::min);
    let dmax = samples.iter().map(|s| s.1).fold(f64::MIN, f64::max);
    if dmax - dmin <= 0.0 {
        return Err(CameraError::Calibration(
            "all jig samples are at one distance".into(),
        ));
    }
    let pts: Vec<Vector3<f64>> = samples
        .iter()
        .map(|(p, _)| plane.intersect(camera, p))
        .collect::<Result<_, _>>()?;
    let (b1, b2) = plane_basis(plane);
    let n = pts.len();
    // Linear start: alpha (b1.X) + beta (b2.X) - c = d.
    let a = DMatrix::from_fn(n, 3, |i, j| match j {
        0 => b1.dot(&pts[i]),
        1 => b2.dot(&pts[i]),
        _ => -1.0,
    });
    let rhs = DVector::from_iterator(n, samples.iter().map(|s| s.1));
    let lin = a
        .clone()
        .svd(true, true)
        .solve(&rhs, 1e-14)
        .map_err(|e| CameraError::Calibration(format!("head frame: {e}")))?;
    let scale = lin[0].hypot(lin[1]);
    if !(scale.is_finite() && scale > 1e-12) {
        return Err(CameraError::Calibration(
            "head frame: the jig samples do not determine a radial direction".into(),
        ));
    }
    let mut phi = lin[1].atan2(lin[0]);
    let mut c = lin[2] / scale;
    let mut jac = DMatrix::zeros(n, 2);
    let mut res = DVector::zeros(n);
    for _ in 0..50 {
        let e = b1 * phi.cos() + b2 * phi.sin();
        let de = -b1 * phi.sin() + b2 * phi.cos();
        for i in 0..n {
            res[i] = e.dot(&pts[i]) - c - samples[i].1;
            jac[(i, 0)] = de.dot(&pts[i]);
            jac[(i, 1)] = -1.0;
        }
        let step = jac
            .clone()
            .svd(true, true)
            .solve(&(-&res), 1e-14)
            .map_err(|e| CameraError::Calibration(format!("head frame: {e}")))?;
        phi += step[0];
        c += step[1];
        if step.amax() < 1e-15 {
            break;
        }
    }
    let radial = b1 * phi.cos() + b2 * phi.sin();
    for i in 0..n {
        res[i] = radial.dot(&pts[i]) - c - samples[i].1;
    }
    let ss = res.norm_squared();
    let var = if n > 2 { ss / (n - 2) as f64 } else { 0.0 };
    let svd = jac.svd(false, true);
    let vt = svd
        .v_t
        .ok_or_else(|| CameraError::Calibration("SVD failed".into()))?;
    let s = &svd.singular_values;
    let mut covariance = [[0.0; 2]; 2];
    for (i, row) in covariance.iter_mut().enumerate() {
        for (j, cell) in row.iter_mut().enumerate() {
            *cell = var
                * (0..2)
                    .map(|m| vt[(m, i)] * vt[(m, j)] / (s[m] * s[m]))
                    .sum::<f64>();
        }
    }
    Ok(HeadFrame {
        radial,
        offset: c,
        covariance,
        rms: (ss / n as f64).sqrt(),
        n_samples: n,
    })
}
