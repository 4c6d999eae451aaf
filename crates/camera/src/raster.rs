//! A full-pinhole head read on one image row, as a pixel -> radius model with a parameter
//! vector, covariance and gradient (the `pinhole` kind of a jig model file).

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::CameraError;
use crate::head::PinholeHead;

/// A full-pinhole head read on one image row: the `pinhole` kind of a jig model file
/// (`{"kind": "pinhole", "parameters": {...}}`), so apply, certify, compare and the report work
/// on it as on the 1-D kinds.
///
/// Its parameter vector is the plane's `(a, b, d)` (see [`crate::plane`]) and the head frame's
/// `(turn, offset)`: the tilts and the turn are perturbations, 0 at the estimate. When the
/// plane carries the camera's covariance ([`LaserPlane::camera_covariance`], from the joint
/// fit or [`crate::plane_covariance`]) the camera parameters follow (`camera_fx`, ...), so the
/// distance's uncertainty includes the camera and its correlation with the plane; the frame's
/// block is taken independent of the rest.
///
/// [`LaserPlane::camera_covariance`]: crate::LaserPlane::camera_covariance
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PinholeRaster {
    /// The head.
    pub head: PinholeHead,
    /// The image row `v` the model's pixels are columns of.
    pub row: f64,
}

/// Plane and frame parameters, ahead of the camera's.
const PLANE_AND_FRAME: usize = 5;

impl PinholeRaster {
    /// How many camera parameters the vector carries (0 without a camera covariance).
    fn n_camera(&self) -> usize {
        if self.head.plane.camera_covariance.is_some() {
            self.head.camera.params.len()
        } else {
            0
        }
    }

    /// Parameter names in vector order.
    pub fn parameter_names(&self) -> Vec<String> {
        let mut names: Vec<String> = [
            "plane_tilt_a",
            "plane_tilt_b",
            "plane_distance",
            "radial_turn",
            "radial_offset",
        ]
        .map(String::from)
        .to_vec();
        let camera_names = self.head.camera.lens.param_names();
        names.extend(
            camera_names
                .iter()
                .take(self.n_camera())
                .map(|n| format!("camera_{n}")),
        );
        names
    }

    /// Number of parameters: 5, and the camera's when the plane carries their covariance.
    pub fn n_params(&self) -> usize {
        PLANE_AND_FRAME + self.n_camera()
    }

    /// The parameter vector.
    pub fn parameters(&self) -> Vec<f64> {
        let offset = self.head.frame.as_ref().map_or(0.0, |f| f.offset);
        let mut p = vec![0.0, 0.0, self.head.plane.distance, 0.0, offset];
        p.extend(self.head.camera.params.iter().take(self.n_camera()));
        p
    }

    /// The parameter covariance: plane, frame, camera; the plane-camera cross terms when the
    /// plane carries them, the frame independent of both.
    pub fn covariance(&self) -> Vec<Vec<f64>> {
        let k = self.n_params();
        let mut c = vec![vec![0.0; k]; k];
        for (row, plane_row) in c.iter_mut().zip(&self.head.plane.covariance) {
            row[..3].copy_from_slice(plane_row);
        }
        if let Some(f) = &self.head.frame {
            for (row, frame_row) in c[3..].iter_mut().zip(&f.covariance) {
                row[3..PLANE_AND_FRAME].copy_from_slice(frame_row);
            }
        }
        if let Some(joint) = &self.head.plane.camera_covariance {
            // `joint` is camera first, then the plane's (a, b, d).
            let nc = self.n_camera();
            let index = |i: usize| {
                if i < nc { PLANE_AND_FRAME + i } else { i - nc }
            };
            for (i, row) in joint.iter().enumerate() {
                for (j, v) in row.iter().enumerate() {
                    c[index(i)][index(j)] = *v;
                }
            }
        }
        c
    }

    /// The radius at column `u` of the model's row and its gradient in the parameters.
    ///
    /// # Errors
    /// [`CameraError::NoHeadFrame`] when the head has no frame; [`CameraError::Calibration`] when
    /// the pixel's ray misses the plane.
    pub fn distance_and_gradient(&self, u: f64) -> Result<(f64, Vec<f64>), CameraError> {
        let frame = self.head.frame.as_ref().ok_or(CameraError::NoHeadFrame)?;
        let pixel = Vector2::new(u, self.row);
        let x = self.head.plane.intersect(&self.head.camera, &pixel)?;
        let jp = self.head.plane.point_jacobian(&x);
        let g_plane = jp.transpose() * frame.radial;
        let tangent = self.head.plane.normal.cross(&frame.radial);
        let mut gradient = vec![g_plane[0], g_plane[1], g_plane[2], tangent.dot(&x), -1.0];
        if self.n_camera() > 0 {
            gradient.extend(self.head.radius_camera_gradient(frame, &pixel)?);
        }
        Ok((frame.radial.dot(&x) - frame.offset, gradient))
    }
}
