//! Cross-validation of an intrinsic calibration: two calibrations from disjoint halves of the
//! views, compared by how far apart they project over the image.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::CameraError;
use crate::board::BoardGeometry;
use crate::board::View;
use crate::intrinsics::{CalibrationOptions, CameraCalibration, calibrate_intrinsics};
use crate::pinhole::PinholeCamera;

/// Two calibrations from disjoint halves of the views (even and odd indices) and how far
/// apart they project over the image.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CrossValidation {
    /// CameraCalibration from the even-numbered views.
    pub first: CameraCalibration,
    /// CameraCalibration from the odd-numbered views.
    pub second: CameraCalibration,
    /// RMS over a 16 x 12 grid of pixels of the distance between a pixel and its ray, as
    /// unprojected by the first camera, projected by the second.
    pub rms_difference_px: f64,
    /// The largest difference over the grid.
    pub max_difference_px: f64,
}

/// Calibrates two disjoint halves of the views and compares them over the image.
///
/// # Errors
/// As [`calibrate_intrinsics`], for either half (each needs at least 3 views).
pub fn cross_validate(
    views: &[View],
    board: &BoardGeometry,
    width: u32,
    height: u32,
    opts: &CalibrationOptions,
) -> Result<CrossValidation, CameraError> {
    let even: Vec<View> = views.iter().step_by(2).cloned().collect();
    let odd: Vec<View> = views.iter().skip(1).step_by(2).cloned().collect();
    let first = calibrate_intrinsics(&even, board, width, height, opts)?;
    let second = calibrate_intrinsics(&odd, board, width, height, opts)?;
    let (rms, max) = projection_difference(&first.camera, &second.camera)?;
    Ok(CrossValidation {
        first,
        second,
        rms_difference_px: rms,
        max_difference_px: max,
    })
}

/// RMS and maximum, over a 16 x 12 grid spanning the image, of `|project_b(ray_a(p)) - p|`.
///
/// # Errors
/// [`CameraError::Calibration`] when a grid pixel cannot be unprojected.
pub fn projection_difference(
    a: &PinholeCamera,
    b: &PinholeCamera,
) -> Result<(f64, f64), CameraError> {
    let (w, h) = (f64::from(a.width) - 1.0, f64::from(a.height) - 1.0);
    let mut ss = 0.0;
    let mut max: f64 = 0.0;
    let mut n = 0;
    for j in 0..12 {
        for i in 0..16 {
            let p = Vector2::new(w * i as f64 / 15.0, h * j as f64 / 11.0);
            let ray = a.ray(&p)?;
            let q = b
                .project(&ray)
                .ok_or_else(|| CameraError::Calibration("ray behind the second camera".into()))?;
            let d = (q - p).norm();
            ss += d * d;
            max = max.max(d);
            n += 1;
        }
    }
    Ok(((ss / f64::from(n)).sqrt(), max))
}
