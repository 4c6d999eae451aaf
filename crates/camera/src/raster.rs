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
/// `(turn, offset)`: the tilts and the turn are perturbations, 0 at the estimate. The gradient
/// holds the plane fixed while the frame turns and the frame fixed while the plane tilts (the
/// first-order, block-diagonal propagation); the camera's own uncertainty is not included.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PinholeRaster {
    /// The head.
    pub head: PinholeHead,
    /// The image row `v` the model's pixels are columns of.
    pub row: f64,
}

impl PinholeRaster {
    /// Parameter names in vector order.
    pub fn parameter_names(&self) -> Vec<String> {
        [
            "plane_tilt_a",
            "plane_tilt_b",
            "plane_distance",
            "radial_turn",
            "radial_offset",
        ]
        .map(String::from)
        .to_vec()
    }

    /// Number of parameters (5).
    pub fn n_params(&self) -> usize {
        5
    }

    /// The parameter vector.
    pub fn parameters(&self) -> Vec<f64> {
        let offset = self.head.frame.as_ref().map_or(0.0, |f| f.offset);
        vec![0.0, 0.0, self.head.plane.distance, 0.0, offset]
    }

    /// The parameter covariance (block-diagonal: plane, then frame).
    pub fn covariance(&self) -> Vec<Vec<f64>> {
        let mut c = vec![vec![0.0; 5]; 5];
        for (row, plane_row) in c.iter_mut().zip(&self.head.plane.covariance) {
            row[..3].copy_from_slice(plane_row);
        }
        if let Some(f) = &self.head.frame {
            for (row, frame_row) in c[3..].iter_mut().zip(&f.covariance) {
                row[3..].copy_from_slice(frame_row);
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
        let x = self
            .head
            .plane
            .intersect(&self.head.camera, &Vector2::new(u, self.row))?;
        let jp = self.head.plane.point_jacobian(&x);
        let g_plane = jp.transpose() * frame.radial;
        let tangent = self.head.plane.normal.cross(&frame.radial);
        Ok((
            frame.radial.dot(&x) - frame.offset,
            vec![g_plane[0], g_plane[1], g_plane[2], tangent.dot(&x), -1.0],
        ))
    }
}
