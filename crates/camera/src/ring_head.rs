//! The ring head: a camera and a fixed 360° laser surface (a plane, or a cone for a diffractive
//! ring optic) in the camera frame, so that a ring pixel maps to a wall point, a radius about
//! the head axis and an angle about it.
//!
//! # Frames
//! - Camera frame: OpenCV's (x right, y down, z forward), the length unit of the calibration.
//! - **Head axis**: the laser's axis, pointing away from the camera. For a plane it is the
//!   plane's normal through the foot of the camera centre on the plane (the ring profiler's
//!   camera sits on the laser's axis); for a cone, the cone's axis through its apex.
//! - **Radius**: a wall point's distance from the head axis.
//! - **Angle**: as laserprof-pipe's rings, counter-clockwise from the robot's right toward its
//!   top, seen from behind (looking forward along the axis). The robot's right is the camera's
//!   +x made orthogonal to the axis; its top is `right x axis` (the camera's -y for a camera
//!   looking along the axis).
//!
//! # Surface parameters and covariance
//! - Plane `n . X = d` (`d > 0`): `(a, b, d)`, the normal tilted along `e1`, `e2` (the tangent
//!   basis of [`crate::plane`], derived from the normal, so not stored), as [`LaserPlane`].
//! - Cone (apex `A`, unit axis `w`, half-angle `alpha` between the axis and the surface, in
//!   (0, pi)): `(A_x, A_y, A_z, a, b, alpha)`, the axis tilted along the tangent basis of `w`.
//!
//! [`RingHead::covariance`] is in that order; radii propagate it, the camera's parameter
//! standard deviations and an isotropic pixel uncertainty to first order.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::CameraError;
use crate::pinhole::PinholeCamera;
use crate::plane::{LaserPlane, tangent_basis};

/// The laser surface of a ring head, camera frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LaserSurface {
    /// A plane `normal . X = distance`, unit normal pointing away from the camera.
    Plane {
        /// Unit normal (the head axis).
        normal: Vector3<f64>,
        /// Distance of the plane from the camera centre, positive.
        distance: f64,
    },
    /// A cone with its apex, unit axis (pointing away from the camera) and half-angle.
    Cone {
        /// The apex, camera frame.
        apex: Vector3<f64>,
        /// Unit axis (the head axis).
        axis: Vector3<f64>,
        /// Angle between the axis and the cone's surface, radians, in (0, pi).
        half_angle_rad: f64,
    },
}

impl LaserSurface {
    /// Number of surface parameters (3 for a plane, 6 for a cone).
    pub fn n_params(&self) -> usize {
        match self {
            Self::Plane { .. } => 3,
            Self::Cone { .. } => 6,
        }
    }

    /// Names of the surface parameters, in covariance order.
    pub fn param_names(&self) -> &'static [&'static str] {
        match self {
            Self::Plane { .. } => &["tilt_a", "tilt_b", "distance"],
            Self::Cone { .. } => &[
                "apex_x",
                "apex_y",
                "apex_z",
                "tilt_a",
                "tilt_b",
                "half_angle_rad",
            ],
        }
    }

    /// The head axis: a point on it and its unit direction (see the module documentation).
    pub fn axis(&self) -> (Vector3<f64>, Vector3<f64>) {
        match self {
            Self::Plane { normal, distance } => (normal * *distance, *normal),
            Self::Cone { apex, axis, .. } => (*apex, *axis),
        }
    }

    /// The surface after a step `delta` of its parameters (module documentation's order).
    ///
    /// # Panics
    /// Never for a `delta` of [`LaserSurface::n_params`] values; shorter slices panic.
    pub fn perturbed(&self, delta: &[f64]) -> Self {
        match self {
            Self::Plane { normal, distance } => {
                let (e1, e2) = tangent_basis(normal);
                Self::Plane {
                    normal: (normal + e1 * delta[0] + e2 * delta[1]).normalize(),
                    distance: distance + delta[2],
                }
            }
            Self::Cone {
                apex,
                axis,
                half_angle_rad,
            } => {
                let (e1, e2) = tangent_basis(axis);
                Self::Cone {
                    apex: apex + Vector3::new(delta[0], delta[1], delta[2]),
                    axis: (axis + e1 * delta[3] + e2 * delta[4]).normalize(),
                    half_angle_rad: half_angle_rad + delta[5],
                }
            }
        }
    }

    /// Checks the surface: finite values, a unit normal or axis, a plane in front of the
    /// camera, a half-angle in (0, pi).
    ///
    /// # Errors
    /// [`CameraError::InvalidArgument`] naming what is wrong and the allowed range.
    pub fn validate(&self) -> Result<(), CameraError> {
        let unit = |v: &Vector3<f64>, what: &str| {
            if v.iter().all(|x| x.is_finite()) && (v.norm() - 1.0).abs() < 1e-6 {
                Ok(())
            } else {
                Err(CameraError::InvalidArgument(format!(
                    "the laser {what} must be a finite unit vector, got ({}, {}, {})",
                    v.x, v.y, v.z
                )))
            }
        };
        match self {
            Self::Plane { normal, distance } => {
                unit(normal, "plane's normal")?;
                if !(distance.is_finite() && *distance > 0.0) {
                    return Err(CameraError::InvalidArgument(format!(
                        "the laser plane's distance from the camera must be positive, got {distance}"
                    )));
                }
            }
            Self::Cone {
                apex,
                axis,
                half_angle_rad,
            } => {
                unit(axis, "cone's axis")?;
                if !apex.iter().all(|x| x.is_finite()) {
                    return Err(CameraError::InvalidArgument(
                        "the laser cone's apex is not finite".into(),
                    ));
                }
                if !(*half_angle_rad > 0.0 && *half_angle_rad < std::f64::consts::PI) {
                    return Err(CameraError::InvalidArgument(format!(
                        "the laser cone's half-angle must lie in (0, 180) deg, got {} deg",
                        half_angle_rad.to_degrees()
                    )));
                }
            }
        }
        Ok(())
    }

    /// Where the ray `ray` (camera frame, from the centre) first meets the surface in front of
    /// the camera (for a cone, its nappe on the axis' side of the apex), if it does.
    pub fn intersect_ray(&self, ray: &Vector3<f64>) -> Option<Vector3<f64>> {
        match self {
            Self::Plane { normal, distance } => {
                LaserPlane::exact(*normal, *distance).intersect_ray(ray)
            }
            Self::Cone {
                apex,
                axis,
                half_angle_rad,
            } => {
                // |X - A| cos(alpha) = (X - A) . w with X = s ray: a quadratic in s.
                let cos2 = half_angle_rad.cos().powi(2);
                let o = -apex;
                let (rw, ow) = (ray.dot(axis), o.dot(axis));
                let a = rw * rw - cos2 * ray.dot(ray);
                let b = 2.0 * (rw * ow - cos2 * ray.dot(&o));
                let c = ow * ow - cos2 * o.dot(&o);
                let mut roots: Vec<f64> = if a.abs() < 1e-15 {
                    vec![-c / b]
                } else {
                    let disc = b * b - 4.0 * a * c;
                    if disc < 0.0 {
                        return None;
                    }
                    // The stable pair of roots.
                    let q = -0.5 * (b + b.signum() * disc.sqrt());
                    vec![q / a, c / q]
                };
                roots.sort_by(f64::total_cmp);
                let on_nappe = |s: f64| {
                    let x = ray * s;
                    // The squared equation holds on both nappes: keep the one whose points
                    // make the half-angle with the axis.
                    let v = x - apex;
                    (v.dot(axis) - v.norm() * half_angle_rad.cos()).abs()
                        <= 1e-9 * v.norm().max(1.0)
                };
                roots
                    .into_iter()
                    .find(|&s| s.is_finite() && s > 0.0 && on_nappe(s))
                    .map(|s| ray * s)
            }
        }
    }

    /// The wall point of the surface at `radius` from the head axis, in the direction
    /// `direction` (a unit vector orthogonal to the axis).
    fn point_at(&self, radius: f64, direction: &Vector3<f64>) -> Vector3<f64> {
        let (origin, axis) = self.axis();
        match self {
            Self::Plane { .. } => origin + direction * radius,
            Self::Cone { half_angle_rad, .. } => {
                origin + axis * (radius / half_angle_rad.tan()) + direction * radius
            }
        }
    }
}

/// A ring sample of one pixel: the wall point, its angle and radius about the head axis, and
/// the radius' standard uncertainty.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RingSample {
    /// The wall point, camera frame.
    pub point: [f64; 3],
    /// Angle about the head axis, radians in [0, 2 pi) (module documentation).
    pub angle_rad: f64,
    /// Distance from the head axis.
    pub radius: f64,
    /// Standard uncertainty of the radius (surface covariance, camera standard deviations and
    /// pixel noise, first order).
    pub u: f64,
}

/// A ring head: camera, laser surface and their uncertainty, all lengths in one unit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RingHead {
    /// The camera.
    pub camera: PinholeCamera,
    /// Standard deviations of the camera parameters, its vector order (empty: not known).
    #[serde(default)]
    pub camera_std: Vec<f64>,
    /// The laser surface.
    pub surface: LaserSurface,
    /// Covariance of the surface parameters (module documentation's order).
    pub covariance: Vec<Vec<f64>>,
    /// Standard uncertainty of a ring pixel, px, for the radius uncertainty.
    pub pixel_sigma: f64,
}

impl RingHead {
    /// A ring head with no surface uncertainty (a simulated truth, or a starting point).
    pub fn exact(camera: PinholeCamera, surface: LaserSurface) -> Self {
        let n = surface.n_params();
        Self {
            camera,
            camera_std: Vec::new(),
            surface,
            covariance: vec![vec![0.0; n]; n],
            pixel_sigma: 0.0,
        }
    }

    /// The unit directions of angle 0 (the robot's right) and 90 deg (its top), orthogonal to
    /// the head axis.
    pub fn angle_basis(&self) -> (Vector3<f64>, Vector3<f64>) {
        let (_, axis) = self.surface.axis();
        let x = Vector3::x();
        let right = (x - axis * axis.dot(&x)).normalize();
        (right, right.cross(&axis))
    }

    /// The angle (radians in [0, 2 pi)) and radius about the head axis of a point.
    pub fn angle_and_radius(&self, x: &Vector3<f64>) -> (f64, f64) {
        let (origin, axis) = self.surface.axis();
        let v = x - origin;
        let q = v - axis * axis.dot(&v);
        let (right, top) = self.angle_basis();
        (
            q.dot(&top)
                .atan2(q.dot(&right))
                .rem_euclid(std::f64::consts::TAU),
            q.norm(),
        )
    }

    /// The wall point seen at `pixel`: undistorted, its ray met with the laser surface.
    ///
    /// # Errors
    /// [`CameraError::Calibration`] when the pixel cannot be undistorted or its ray does not
    /// meet the surface in front of the camera.
    pub fn wall_point(&self, pixel: &Vector2<f64>) -> Result<Vector3<f64>, CameraError> {
        wall_point_of(&self.camera, &self.surface, pixel)
    }

    /// The pixel where the surface's wall point at `angle_rad` and `radius` is seen, if it is
    /// in front of the camera (the inverse of [`RingHead::sample_at`]).
    pub fn pixel_of(&self, angle_rad: f64, radius: f64) -> Option<Vector2<f64>> {
        let (right, top) = self.angle_basis();
        let direction = right * angle_rad.cos() + top * angle_rad.sin();
        self.camera
            .project(&self.surface.point_at(radius, &direction))
    }

    /// The ring sample of `pixel` with its radius uncertainty: central differences of the
    /// radius in the surface parameters, the camera parameters and the pixel, propagated with
    /// the surface covariance, the camera's standard deviations and [`RingHead::pixel_sigma`].
    ///
    /// # Errors
    /// As [`RingHead::wall_point`].
    pub fn sample_at(&self, pixel: &Vector2<f64>) -> Result<RingSample, CameraError> {
        let x = self.wall_point(pixel)?;
        let (angle_rad, radius) = self.angle_and_radius(&x);
        // The radius of the ray through `pixel` for another surface or camera, measured about
        // that surface's own axis (the head axis moves with the surface).
        let radius_with = |camera: &PinholeCamera, surface: &LaserSurface, px: &Vector2<f64>| {
            let head = Self {
                camera: camera.clone(),
                surface: surface.clone(),
                ..self.clone()
            };
            head.wall_point(px).map(|x| head.angle_and_radius(&x).1)
        };
        let k = self.surface.n_params();
        let mut g = vec![0.0; k];
        for (i, gi) in g.iter_mut().enumerate() {
            let h = 1e-7 * radius.clamp(1.0, 1e3);
            let mut delta = vec![0.0; k];
            delta[i] = h;
            let up = radius_with(&self.camera, &self.surface.perturbed(&delta), pixel)?;
            delta[i] = -h;
            let down = radius_with(&self.camera, &self.surface.perturbed(&delta), pixel)?;
            *gi = (up - down) / (2.0 * h);
        }
        let mut var: f64 = self
            .covariance
            .iter()
            .zip(&g)
            .map(|(row, gi)| gi * row.iter().zip(&g).map(|(c, gj)| c * gj).sum::<f64>())
            .sum();
        for (p, std) in self
            .camera_std
            .iter()
            .enumerate()
            .take(self.camera.params.len())
        {
            if *std > 0.0 {
                let h = 1e-6 * self.camera.params[p].abs().max(1.0);
                let at = |e: f64| {
                    let mut camera = self.camera.clone();
                    camera.params[p] += e;
                    radius_with(&camera, &self.surface, pixel)
                };
                let d = (at(h)? - at(-h)?) / (2.0 * h);
                var += (d * std).powi(2);
            }
        }
        if self.pixel_sigma > 0.0 {
            let h = 1e-3;
            for step in [Vector2::new(h, 0.0), Vector2::new(0.0, h)] {
                let d = (radius_with(&self.camera, &self.surface, &(pixel + step))?
                    - radius_with(&self.camera, &self.surface, &(pixel - step))?)
                    / (2.0 * h);
                var += (d * self.pixel_sigma).powi(2);
            }
        }
        Ok(RingSample {
            point: [x.x, x.y, x.z],
            angle_rad,
            radius,
            u: var.max(0.0).sqrt(),
        })
    }

    /// Checks the camera, the surface, the covariance's shape and the pixel uncertainty.
    ///
    /// # Errors
    /// [`CameraError::InvalidArgument`] naming what is wrong.
    pub fn validate(&self) -> Result<(), CameraError> {
        self.camera.validate()?;
        self.surface.validate()?;
        let k = self.surface.n_params();
        if self.covariance.len() != k
            || self
                .covariance
                .iter()
                .any(|r| r.len() != k || r.iter().any(|v| !v.is_finite()))
        {
            return Err(CameraError::InvalidArgument(format!(
                "the surface covariance must be a finite {k}x{k} matrix ({})",
                self.surface.param_names().join(", ")
            )));
        }
        if !(self.pixel_sigma.is_finite() && self.pixel_sigma >= 0.0) {
            return Err(CameraError::InvalidArgument(format!(
                "the pixel uncertainty must be a non-negative number of pixels, got {}",
                self.pixel_sigma
            )));
        }
        Ok(())
    }
}

/// The wall point of `pixel` for a camera and surface (the ray through the undistorted pixel
/// met with the surface).
pub(crate) fn wall_point_of(
    camera: &PinholeCamera,
    surface: &LaserSurface,
    pixel: &Vector2<f64>,
) -> Result<Vector3<f64>, CameraError> {
    if !(pixel.x.is_finite() && pixel.y.is_finite()) {
        return Err(CameraError::InvalidArgument(format!(
            "ring pixel ({}, {}) is not finite",
            pixel.x, pixel.y
        )));
    }
    let ray = camera.ray(pixel)?;
    surface.intersect_ray(&ray).ok_or_else(|| {
        CameraError::Calibration(format!(
            "the ray of pixel ({:.2}, {:.2}) does not meet the laser surface in front of the camera",
            pixel.x, pixel.y
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LensModel;

    fn camera() -> PinholeCamera {
        PinholeCamera::new(
            960,
            720,
            LensModel::Opencv5,
            [700.0, 700.0, 481.0, 357.0],
            &[-0.12, 0.03, 0.0004, -0.0003, 0.0],
        )
        .unwrap()
    }

    fn cone() -> LaserSurface {
        LaserSurface::Cone {
            apex: Vector3::new(2.0, -1.0, 30.0),
            axis: Vector3::new(0.02, -0.01, 1.0).normalize(),
            half_angle_rad: 70f64.to_radians(),
        }
    }

    #[test]
    fn pixel_of_and_sample_at_are_inverse_for_plane_and_cone() {
        let plane = LaserSurface::Plane {
            normal: Vector3::new(0.01, 0.03, 1.0).normalize(),
            distance: 120.0,
        };
        for surface in [plane, cone()] {
            let head = RingHead::exact(camera(), surface);
            for k in 0..12 {
                let angle = 0.3 + f64::from(k) * 0.5;
                let px = head.pixel_of(angle, 150.0).unwrap();
                let s = head.sample_at(&px).unwrap();
                assert!((s.radius - 150.0).abs() < 1e-6, "{}", s.radius);
                let da = (s.angle_rad - angle.rem_euclid(std::f64::consts::TAU)).abs();
                assert!(da < 1e-9, "{da}");
            }
        }
    }

    #[test]
    fn angle_zero_is_the_right_and_ninety_the_top() {
        let head = RingHead::exact(
            camera(),
            LaserSurface::Plane {
                normal: Vector3::z(),
                distance: 100.0,
            },
        );
        // Right of the image centre is the robot's right; above it (smaller v) its top.
        let right = head.sample_at(&Vector2::new(800.0, 357.0)).unwrap();
        let top = head.sample_at(&Vector2::new(481.0, 50.0)).unwrap();
        assert!(right.angle_rad.min(std::f64::consts::TAU - right.angle_rad) < 1e-3);
        assert!((top.angle_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-3);
    }

    #[test]
    fn a_ray_missing_the_surface_and_a_nan_pixel_are_errors() {
        let head = RingHead::exact(
            camera(),
            LaserSurface::Plane {
                normal: Vector3::x(),
                distance: 100.0,
            },
        );
        let e = head.sample_at(&Vector2::new(100.0, 357.0)).unwrap_err();
        assert!(
            e.to_string().contains("does not meet the laser surface"),
            "{e}"
        );
        let e = head.sample_at(&Vector2::new(f64::NAN, 357.0)).unwrap_err();
        assert!(e.to_string().contains("not finite"), "{e}");
    }

    #[test]
    fn radius_uncertainty_grows_with_the_surface_covariance() {
        let mut head = RingHead::exact(camera(), cone());
        let px = head.pixel_of(1.0, 150.0).unwrap();
        assert!(head.sample_at(&px).unwrap().u < 1e-12);
        head.covariance[5][5] = 1e-6;
        let u = head.sample_at(&px).unwrap().u;
        // d r / d alpha at fixed ray: of the order of r / sin^2 ... nonzero and finite.
        assert!(u > 1e-4 && u.is_finite(), "{u}");
    }
}
