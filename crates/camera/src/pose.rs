//! A rigid transform from a board (or world) frame to the camera frame.

use nalgebra::{Rotation3, Vector3};
use serde::{Deserialize, Serialize};

/// A rigid transform from a board (or world) frame to the camera frame, `X_c = R X_b + t`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Rotation board -> camera.
    pub rotation: Rotation3<f64>,
    /// Translation: the board origin in the camera frame.
    pub translation: Vector3<f64>,
}

impl Pose {
    /// Maps a board point into the camera frame.
    pub fn apply(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p + self.translation
    }

    /// The pose after a small update: rotation `exp([w]x) R`, translation `t + dt`. This is the
    /// parameterisation the intrinsics Jacobians use (`dX_c/dw = -[R X_b]x`).
    pub fn perturbed(&self, w: &Vector3<f64>, dt: &Vector3<f64>) -> Self {
        Self {
            rotation: Rotation3::new(*w) * self.rotation,
            translation: self.translation + dt,
        }
    }

    /// The board's unit normal (its z axis) in the camera frame.
    pub fn normal(&self) -> Vector3<f64> {
        self.rotation * Vector3::z()
    }
}
