//! Jig image sets from a known camera-laser geometry.
//!
//! The head frame (inches): the origin is the head's point of measurement P on the stepper's
//! rotation axis; `y` runs along that axis; `x` is the jig's sliding axis (the radial
//! measurement direction); `z = x × y`. The laser plane is `z = 0`, so it contains the stepper
//! axis and the sliding axis, as on the seed's jig ("the sliding axis was aligned
//! perpendicularly to the robot and parallel to the laser plane"). The aluminium block's face
//! is the plane `x = d`; the laser draws on it the line `(d, s, 0)`, every point of which lies
//! at radius `d` from the stepper axis. A [`JigHead`] holds the camera posed in this frame; the
//! image column of the laser line on any row comes from intersecting that line with the row's
//! pre-image (Newton on the line parameter `s`).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::SimError;
use crate::camera::{BrownConrady, Camera, CameraPose, Intrinsics};

/// One camera-laser head on the jig: a posed camera in the head frame (see the module doc).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JigHead {
    /// The head's name (`front`, `rear`).
    pub name: String,
    /// The camera, posed in the head frame (inches).
    pub camera: Camera,
}

/// A plane `normal · X = offset` with a unit normal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Plane {
    /// Unit normal.
    pub normal: Vector3<f64>,
    /// Signed distance of the plane from the origin along `normal`.
    pub offset: f64,
}

impl JigHead {
    /// The laser plane in the head frame: `z = 0`.
    pub fn laser_plane_head(&self) -> Plane {
        Plane {
            normal: Vector3::z(),
            offset: 0.0,
        }
    }

    /// The laser plane in the camera frame (OpenCV axes, inches).
    pub fn laser_plane_camera(&self) -> Plane {
        let r = self.camera.pose.rotation;
        let normal = r * Vector3::z();
        let point = self.camera.pose.to_camera(&Vector3::zeros());
        Plane {
            normal,
            offset: normal.dot(&point),
        }
    }

    /// The pixel of the laser-line point `(distance, s, 0)`; `None` behind the camera.
    pub fn pixel_of(&self, distance: f64, s: f64) -> Option<(f64, f64)> {
        self.camera.project(&Vector3::new(distance, s, 0.0))
    }

    /// The exact column `u` where the laser line on a block face at `distance` crosses image row
    /// `v` (a row coordinate, not necessarily an integer), solved to 1e-12 px.
    ///
    /// # Errors
    /// [`SimError::Geometry`] when the line does not cross the row in front of the camera.
    pub fn column_at_row(&self, distance: f64, v: f64) -> Result<f64, SimError> {
        let fail = || {
            SimError::Geometry(format!(
                "head {}: the laser line at distance {distance} in does not cross row {v}",
                self.name
            ))
        };
        let v_at = |s: f64| self.pixel_of(distance, s).map(|p| p.1);
        let mut s = 0.0;
        for _ in 0..60 {
            let f = v_at(s).ok_or_else(fail)? - v;
            if f.abs() < 1e-12 {
                return self.pixel_of(distance, s).map(|p| p.0).ok_or_else(fail);
            }
            // Central difference: the root is the fixed point; h only sets the speed.
            let h = 1e-6;
            let slope = (v_at(s + h).ok_or_else(fail)? - v_at(s - h).ok_or_else(fail)?) / (2.0 * h);
            if slope.abs() < 1e-9 || !slope.is_finite() {
                return Err(fail());
            }
            let step = (f / slope).clamp(-0.5, 0.5);
            s -= step;
        }
        Err(fail())
    }

    /// The true distance (radius from the stepper axis) of the laser-line point seen at pixel
    /// `(u, v)`: the pixel's ray intersected with the laser plane, in the head frame.
    ///
    /// # Errors
    /// [`SimError::Geometry`] when the ray is parallel to the laser plane, meets it behind the
    /// camera, or the distortion cannot be inverted at this pixel.
    pub fn distance_at_pixel(&self, u: f64, v: f64) -> Result<f64, SimError> {
        let ray = self.camera.ray_camera(u, v)?;
        let plane = self.laser_plane_camera();
        let denom = plane.normal.dot(&ray);
        if denom.abs() < 1e-12 {
            return Err(SimError::Geometry(format!(
                "pixel ({u}, {v}) looks along the laser plane"
            )));
        }
        let t = plane.offset / denom;
        if t <= 0.0 {
            return Err(SimError::Geometry(format!(
                "pixel ({u}, {v}) meets the laser plane behind the camera"
            )));
        }
        let head = self.camera.pose.to_world(&(ray * t));
        Ok(head.x.hypot(head.z))
    }
}

/// The shipped ground-truth heads, like the seed's robot: a front and a rear head whose cameras
/// (1024x768, about 50° horizontal field of view) sit about 2.3 in off the laser plane and look
/// at the middle of the 4.50–7.25 in jig range, with realistic Brown–Conrady distortion and a
/// principal point a few pixels off centre.
///
/// # Errors
/// Never in practice; [`SimError::Geometry`] if the built-in poses were degenerate.
pub fn seed_like_heads() -> Result<[JigHead; 2], SimError> {
    let head = |name: &str,
                eye: [f64; 3],
                target: [f64; 3],
                f: (f64, f64),
                c: (f64, f64),
                distortion: BrownConrady|
     -> Result<JigHead, SimError> {
        // Image "down" is the head's +y: the laser line runs down the image and the column
        // grows with distance, as in the seed's calibration curves.
        let pose = CameraPose::look_at(eye.into(), target.into(), Vector3::y())?;
        Ok(JigHead {
            name: name.to_string(),
            camera: Camera {
                intrinsics: Intrinsics {
                    fx: f.0,
                    fy: f.1,
                    cx: c.0,
                    cy: c.1,
                    distortion,
                    width: 1024,
                    height: 768,
                },
                pose,
            },
        })
    };
    Ok([
        head(
            "front",
            [2.50, 0.05, -2.20],
            [5.90, 0.0, 0.0],
            (1100.0, 1098.5),
            (517.3, 379.6),
            BrownConrady {
                k1: -0.085,
                k2: 0.021,
                p1: 0.0006,
                p2: -0.0004,
                k3: 0.0,
            },
        )?,
        head(
            "rear",
            [2.35, -0.04, -2.35],
            [5.85, 0.02, 0.0],
            (1085.0, 1086.2),
            (509.1, 388.2),
            BrownConrady {
                k1: -0.072,
                k2: 0.015,
                p1: -0.0003,
                p2: 0.0005,
                k3: 0.0,
            },
        )?,
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_and_distance_are_inverse_on_every_row() {
        for head in seed_like_heads().unwrap() {
            for &d in &[4.5, 5.9, 7.25] {
                for &v in &[10.0, 384.0, 760.0] {
                    let u = head.column_at_row(d, v).unwrap();
                    assert!((0.0..1024.0).contains(&u), "{} d {d} v {v}: u {u}", head.name);
                    let back = head.distance_at_pixel(u, v).unwrap();
                    assert!((back - d).abs() < 1e-9, "{}: {back} vs {d}", head.name);
                }
            }
        }
    }

    #[test]
    fn column_grows_with_distance_and_spans_most_of_the_image() {
        for head in seed_like_heads().unwrap() {
            let near = head.column_at_row(4.5, 384.0).unwrap();
            let far = head.column_at_row(7.25, 384.0).unwrap();
            assert!(near < far, "{}: {near} {far}", head.name);
            assert!(far - near > 400.0, "{}: span {}", head.name, far - near);
        }
    }

    #[test]
    fn laser_plane_in_the_camera_frame_holds_the_line() {
        let [front, _] = seed_like_heads().unwrap();
        let plane = front.laser_plane_camera();
        let p = front.camera.pose.to_camera(&Vector3::new(6.0, 0.7, 0.0));
        assert!((plane.normal.dot(&p) - plane.offset).abs() < 1e-12);
    }
}
