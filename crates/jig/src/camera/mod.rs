//! The full pinhole model of a camera–laser head: chessboard corners, intrinsic calibration
//! (Zhang's closed form, then Levenberg–Marquardt), the laser plane, triangulation in the head
//! frame, and camera-file exports (OpenCV, ROS, mrcal).
//!
//! Frames: pixel (0, 0) is the centre of the top-left pixel, u right, v down; the camera frame
//! is OpenCV's (x right, y down, z forward). Board frames: x along the board's `cols`, y along
//! its `rows`, z into the board, origin at the first inner corner; lengths in the unit of the
//! square size given.

pub mod corners;
pub mod export;
pub mod head;
pub mod intrinsics;
pub mod model;
pub mod plane;
pub mod report;

pub use corners::{BoardSize, Channel, CornerOptions, GrayImage, Refinement, find_corners};
pub use intrinsics::{
    BoardGeometry, Calibration, CalibrationOptions, View, calibrate, estimate_pose,
};
pub use model::{LensModel, PinholeCamera, Pose};

#[cfg(test)]
mod sim_tests;
