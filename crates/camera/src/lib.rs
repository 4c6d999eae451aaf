//! The full pinhole model of a camera–laser head: chessboard corners, intrinsic calibration
//! (Zhang's closed form, then Levenberg–Marquardt), the laser plane, triangulation in the head
//! frame, and camera-file exports (OpenCV, ROS, mrcal).
//!
//! Frames: pixel (0, 0) is the centre of the top-left pixel, u right, v down; the camera frame
//! is OpenCV's (x right, y down, z forward). Board frames: x along the board's `cols`, y along
//! its `rows`, z into the board, origin at the first inner corner; lengths in the unit of the
//! square size given.
//!
//! ```
//! use laserprof_jig::camera::export::{ExportFormat, export, parse_camera};
//! use laserprof_jig::camera::{LensModel, PinholeCamera};
//! use nalgebra::Vector3;
//! let cam = PinholeCamera::new(1024, 768, LensModel::Opencv5, [1100.0, 1098.5, 517.3, 379.6],
//!     &[-0.085, 0.021, 0.0006, -0.0004, 0.0]).unwrap();
//! let px = cam.project(&Vector3::new(0.2, -0.1, 1.0)).unwrap();
//! let ray = cam.ray(&px).unwrap();                 // undistorted, unit length
//! assert!((ray / ray.z - Vector3::new(0.2, -0.1, 1.0)).norm() < 1e-12);
//! let yaml = export(&cam, ExportFormat::Ros);      // plumb_bob camera_info
//! let back = parse_camera(&yaml, std::path::Path::new("camera.yaml")).unwrap();
//! assert_eq!(back, cam);
//! ```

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
