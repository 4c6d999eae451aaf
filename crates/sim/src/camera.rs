//! A pinhole camera with Brown–Conrady distortion, for rendering ground-truth images.
//!
//! Frames and conventions (see `docs/ARCHITECTURE.md`): the camera frame is OpenCV's (x right, y down,
//! z forward); pixel (0, 0) is the centre of the top-left pixel, u right, v down. A
//! [`CameraPose`] maps world points into the camera frame, `X_c = R X_w + t`. Distortion acts on
//! normalised coordinates `(x, y) = (X_c / Z_c, Y_c / Z_c)` exactly as OpenCV's
//! `projectPoints` with five coefficients `(k1, k2, p1, p2, k3)`.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::SimError;

/// Brown–Conrady lens distortion: radial `k1, k2, k3` and tangential `p1, p2` (OpenCV order).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BrownConrady {
    /// Radial coefficient of r^2.
    pub k1: f64,
    /// Radial coefficient of r^4.
    pub k2: f64,
    /// First tangential coefficient.
    pub p1: f64,
    /// Second tangential coefficient.
    pub p2: f64,
    /// Radial coefficient of r^6.
    pub k3: f64,
}

impl BrownConrady {
    /// The coefficients in OpenCV's order, `[k1, k2, p1, p2, k3]` (the order of
    /// `laserprof-camera`'s `LensModel::Opencv5`).
    pub fn opencv(&self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    /// Distorts normalised coordinates `(x, y)`.
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        let xd = x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
        (xd, yd)
    }

    /// Removes the distortion from distorted normalised coordinates by Newton's method on the
    /// 2x2 system (analytic Jacobian), to 1e-14 in normalised units or 50 iterations.
    ///
    /// # Errors
    /// [`SimError::Geometry`] when the iteration does not converge (a distortion so strong that
    /// the mapping folds over at this point).
    pub fn undistort(&self, xd: f64, yd: f64) -> Result<(f64, f64), SimError> {
        let (mut x, mut y) = (xd, yd);
        for _ in 0..50 {
            let (fx, fy) = self.distort(x, y);
            let (ex, ey) = (fx - xd, fy - yd);
            if ex.abs().max(ey.abs()) < 1e-14 {
                return Ok((x, y));
            }
            let [[a, b], [c, d]] = self.jacobian(x, y);
            let det = a * d - b * c;
            if det.abs() < 1e-12 {
                break;
            }
            x -= (d * ex - b * ey) / det;
            y -= (-c * ex + a * ey) / det;
        }
        Err(SimError::Geometry(format!(
            "lens distortion cannot be inverted at normalised point ({xd}, {yd})"
        )))
    }

    /// Jacobian of [`BrownConrady::distort`] with respect to `(x, y)`, rows `(xd, yd)`.
    pub fn jacobian(&self, x: f64, y: f64) -> [[f64; 2]; 2] {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        // d(radial)/d(r2)
        let dradial = self.k1 + r2 * (2.0 * self.k2 + 3.0 * r2 * self.k3);
        let dxd_dx =
            radial + x * dradial * 2.0 * x + 2.0 * self.p1 * y + self.p2 * (2.0 * x + 4.0 * x);
        let dxd_dy = x * dradial * 2.0 * y + 2.0 * self.p1 * x + self.p2 * 2.0 * y;
        let dyd_dx = y * dradial * 2.0 * x + self.p1 * 2.0 * x + 2.0 * self.p2 * y;
        let dyd_dy =
            radial + y * dradial * 2.0 * y + self.p1 * (2.0 * y + 4.0 * y) + 2.0 * self.p2 * x;
        [[dxd_dx, dxd_dy], [dyd_dx, dyd_dy]]
    }
}

/// Intrinsic parameters of a pinhole camera with distortion and its image size.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Focal length in pixels along u.
    pub fx: f64,
    /// Focal length in pixels along v.
    pub fy: f64,
    /// Principal point, u (pixels, origin at the centre of the top-left pixel).
    pub cx: f64,
    /// Principal point, v.
    pub cy: f64,
    /// Lens distortion.
    pub distortion: BrownConrady,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

impl Intrinsics {
    /// `[fx, fy, cx, cy]`, the order of OpenCV's camera matrix entries (and of
    /// `laserprof-camera`'s pinhole parameters).
    pub fn focal_and_principal(&self) -> [f64; 4] {
        [self.fx, self.fy, self.cx, self.cy]
    }
}

/// A rigid transform from world to camera frame: `X_c = rotation * X_w + translation`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraPose {
    /// Rotation world -> camera (rows are the camera axes in world coordinates).
    pub rotation: Matrix3<f64>,
    /// Translation world -> camera (the world origin in the camera frame).
    pub translation: Vector3<f64>,
}

impl CameraPose {
    /// The pose of a camera at `eye` looking at `target`, with `down` the world direction that
    /// should appear as image "down" (+v), made orthogonal to the viewing direction.
    ///
    /// # Errors
    /// [`SimError::Geometry`] when `eye == target` or `down` is parallel to the view direction.
    pub fn look_at(
        eye: Vector3<f64>,
        target: Vector3<f64>,
        down: Vector3<f64>,
    ) -> Result<Self, SimError> {
        let z = (target - eye)
            .try_normalize(1e-12)
            .ok_or_else(|| SimError::Geometry("camera eye and target coincide".into()))?;
        let y = (down - z * z.dot(&down))
            .try_normalize(1e-12)
            .ok_or_else(|| SimError::Geometry("'down' is parallel to the view direction".into()))?;
        let x = y.cross(&z);
        let rotation = Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
        Ok(Self {
            rotation,
            translation: -(rotation * eye),
        })
    }

    /// The camera centre in world coordinates.
    pub fn centre(&self) -> Vector3<f64> {
        -(self.rotation.transpose() * self.translation)
    }

    /// Maps a world point into the camera frame.
    pub fn to_camera(&self, world: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * world + self.translation
    }

    /// Maps a camera-frame point into the world frame.
    pub fn to_world(&self, camera: &Vector3<f64>) -> Vector3<f64> {
        self.rotation.transpose() * (camera - self.translation)
    }
}

/// A posed camera: intrinsics, distortion and its pose in the world frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    /// Intrinsic parameters.
    pub intrinsics: Intrinsics,
    /// World -> camera transform.
    pub pose: CameraPose,
}

impl Camera {
    /// Projects a point given in the camera frame to a pixel `(u, v)`; `None` when the point is
    /// not in front of the camera.
    pub fn project_camera_point(&self, p: &Vector3<f64>) -> Option<(f64, f64)> {
        if p.z <= 0.0 {
            return None;
        }
        let k = &self.intrinsics;
        let (xd, yd) = k.distortion.distort(p.x / p.z, p.y / p.z);
        Some((k.fx * xd + k.cx, k.fy * yd + k.cy))
    }

    /// Projects a world point to a pixel `(u, v)`; `None` when it is behind the camera.
    pub fn project(&self, world: &Vector3<f64>) -> Option<(f64, f64)> {
        self.project_camera_point(&self.pose.to_camera(world))
    }

    /// The unit ray direction, in the camera frame, of the pixel `(u, v)` (distortion removed).
    ///
    /// # Errors
    /// [`SimError::Geometry`] when the distortion cannot be inverted at this pixel.
    pub fn ray_camera(&self, u: f64, v: f64) -> Result<Vector3<f64>, SimError> {
        let k = &self.intrinsics;
        let (x, y) = k
            .distortion
            .undistort((u - k.cx) / k.fx, (v - k.cy) / k.fy)?;
        Ok(Vector3::new(x, y, 1.0).normalize())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> Camera {
        let pose = CameraPose::look_at(
            Vector3::new(0.0, 0.0, -2.0),
            Vector3::new(5.0, 0.0, 0.0),
            Vector3::new(0.0, 1.0, 0.0),
        )
        .unwrap();
        Camera {
            intrinsics: Intrinsics {
                fx: 1200.0,
                fy: 1190.0,
                cx: 515.0,
                cy: 380.0,
                distortion: BrownConrady {
                    k1: -0.12,
                    k2: 0.05,
                    p1: 0.001,
                    p2: -0.0005,
                    k3: 0.0,
                },
                width: 1024,
                height: 768,
            },
            pose,
        }
    }

    #[test]
    fn look_at_puts_the_target_on_the_optical_axis() {
        let cam = camera();
        let (u, v) = cam.project(&Vector3::new(5.0, 0.0, 0.0)).unwrap();
        assert!((u - 515.0).abs() < 1e-9 && (v - 380.0).abs() < 1e-9);
        assert!((cam.pose.centre() - Vector3::new(0.0, 0.0, -2.0)).norm() < 1e-12);
        assert!((cam.pose.rotation.determinant() - 1.0).abs() < 1e-12);
        // Behind the camera is not projected.
        assert!(cam.project(&Vector3::new(-5.0, 0.0, -4.0)).is_none());
    }

    #[test]
    fn undistort_inverts_distort_and_ray_reprojects() {
        let cam = camera();
        let d = cam.intrinsics.distortion;
        for &(x, y) in &[(0.3, -0.2), (-0.4, 0.3), (0.0, 0.0), (0.35, 0.25)] {
            let (xd, yd) = d.distort(x, y);
            let (xu, yu) = d.undistort(xd, yd).unwrap();
            assert!((xu - x).abs() < 1e-13 && (yu - y).abs() < 1e-13);
        }
        let ray = cam.ray_camera(100.0, 700.0).unwrap();
        let (u, v) = cam.project_camera_point(&(ray * 7.0)).unwrap();
        assert!((u - 100.0).abs() < 1e-9 && (v - 700.0).abs() < 1e-9);
    }

    #[test]
    fn distortion_jacobian_matches_finite_differences() {
        let d = camera().intrinsics.distortion;
        let (x, y, h) = (0.31, -0.17, 1e-6);
        let j = d.jacobian(x, y);
        let (a, b) = d.distort(x + h, y);
        let (c, e) = d.distort(x - h, y);
        assert!((j[0][0] - (a - c) / (2.0 * h)).abs() < 1e-8);
        assert!((j[1][0] - (b - e) / (2.0 * h)).abs() < 1e-8);
        let (a, b) = d.distort(x, y + h);
        let (c, e) = d.distort(x, y - h);
        assert!((j[0][1] - (a - c) / (2.0 * h)).abs() < 1e-8);
        assert!((j[1][1] - (b - e) / (2.0 * h)).abs() < 1e-8);
    }
}
