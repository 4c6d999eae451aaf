//! The laserprof camera file (`intrinsics --out camera.json`): a camera, and the statistics of
//! the calibration that gave it.

use serde::{Deserialize, Serialize};

use crate::CameraError;
use crate::intrinsics::CameraCalibration;
use crate::pinhole::{LensModel, PinholeCamera};

/// The `"format"` of a laserprof camera file.
pub const CAMERA_FORMAT: &str = "laserprof/camera";

/// Standard deviations in the layout of the camera parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParamStd {
    /// Of fx.
    pub fx: f64,
    /// Of fy.
    pub fy: f64,
    /// Of cx.
    pub cx: f64,
    /// Of cy.
    pub cy: f64,
    /// Of the distortion coefficients.
    pub distortion: Vec<f64>,
}

/// A camera file as the `intrinsics` tool writes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraFile {
    /// [`CAMERA_FORMAT`].
    pub format: String,
    /// 1.
    pub version: u32,
    /// Lens model.
    pub lens: LensModel,
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Focal length u, px.
    pub fx: f64,
    /// Focal length v, px.
    pub fy: f64,
    /// Principal point u, px.
    pub cx: f64,
    /// Principal point v, px.
    pub cy: f64,
    /// Distortion coefficients, OpenCV order.
    pub distortion: Vec<f64>,
    /// RMS reprojection error, px (absent for an imported camera).
    #[serde(default)]
    pub rms_px: Option<f64>,
    /// Standard deviations (same layout).
    #[serde(default)]
    pub std: Option<ParamStd>,
    /// Per-view RMS, px.
    #[serde(default)]
    pub per_view_rms: Vec<f64>,
    /// Anything else the writer recorded (views, worst corner, board, ...).
    #[serde(default, flatten)]
    pub extra: serde_json::Map<String, serde_json::Value>,
}

impl CameraFile {
    /// A camera file from a bare camera.
    pub fn from_camera(camera: &PinholeCamera) -> Self {
        Self {
            format: CAMERA_FORMAT.into(),
            version: 1,
            lens: camera.lens,
            width: camera.width,
            height: camera.height,
            fx: camera.fx(),
            fy: camera.fy(),
            cx: camera.cx(),
            cy: camera.cy(),
            distortion: camera.distortion().to_vec(),
            rms_px: None,
            std: None,
            per_view_rms: Vec::new(),
            extra: serde_json::Map::new(),
        }
    }

    /// A camera file from a calibration, with its statistics.
    pub fn from_calibration(cal: &CameraCalibration) -> Self {
        let mut f = Self::from_camera(&cal.camera);
        f.rms_px = Some(cal.rms_px);
        f.std = Some(ParamStd {
            fx: cal.std[0],
            fy: cal.std[1],
            cx: cal.std[2],
            cy: cal.std[3],
            distortion: cal.std[4..].to_vec(),
        });
        f.per_view_rms = cal.per_view_rms.clone();
        f
    }

    /// The camera.
    ///
    /// # Errors
    /// [`CameraError::InvalidArgument`] when the parameters are inconsistent.
    pub fn camera(&self) -> Result<PinholeCamera, CameraError> {
        PinholeCamera::new(
            self.width,
            self.height,
            self.lens,
            [self.fx, self.fy, self.cx, self.cy],
            &self.distortion,
        )
    }
}
