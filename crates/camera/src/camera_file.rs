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
    /// Covariance of the camera parameters (their vector order, zero rows for fixed ones), for
    /// the full radius uncertainty of a head built on this camera.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub covariance: Option<Vec<Vec<f64>>>,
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
            covariance: None,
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
        f.covariance = Some(cal.covariance.clone());
        f
    }

    /// The calibration's uncertainty the file carries: the covariance of the camera parameters
    /// (from a file with standard deviations only, their squares on the diagonal) and the
    /// standard deviation of a corner coordinate (`sigma_px` as `intrinsics` records it, else
    /// the RMS); `None` when the file has neither covariance nor standard deviations.
    pub fn uncertainty(&self) -> Option<CameraUncertainty> {
        let covariance = match (&self.covariance, &self.std) {
            (Some(c), _) => c.clone(),
            (None, Some(s)) => {
                let sd: Vec<f64> = [s.fx, s.fy, s.cx, s.cy]
                    .into_iter()
                    .chain(s.distortion.iter().copied())
                    .collect();
                (0..sd.len())
                    .map(|i| {
                        (0..sd.len())
                            .map(|j| if i == j { sd[i] * sd[i] } else { 0.0 })
                            .collect()
                    })
                    .collect()
            }
            (None, None) => return None,
        };
        let corner_sigma_px = self
            .extra
            .get("sigma_px")
            .and_then(serde_json::Value::as_f64)
            .or(self.rms_px)?;
        Some(CameraUncertainty {
            covariance,
            corner_sigma_px,
            correlated: self.covariance.is_some(),
        })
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

/// A camera calibration's uncertainty as a camera file carries it ([`CameraFile::uncertainty`]).
#[derive(Debug, Clone, PartialEq)]
pub struct CameraUncertainty {
    /// Covariance of the camera parameters, their vector order.
    pub covariance: Vec<Vec<f64>>,
    /// Standard deviation of a corner coordinate, px.
    pub corner_sigma_px: f64,
    /// Whether the covariance is the calibration's own (false: standard deviations only, the
    /// correlations between parameters unknown and taken as 0).
    pub correlated: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_uncertainty_is_the_covariance_else_the_squared_standard_deviations() {
        let camera = PinholeCamera::new(
            64,
            48,
            LensModel::Opencv5,
            [60.0, 60.0, 31.5, 23.5],
            &[0.0; 5],
        )
        .unwrap();
        let mut file = CameraFile::from_camera(&camera);
        assert!(file.uncertainty().is_none());
        file.std = Some(ParamStd {
            fx: 0.5,
            fy: 0.4,
            cx: 0.3,
            cy: 0.2,
            distortion: vec![0.01, 0.0, 0.0, 0.0, 0.0],
        });
        // Standard deviations without a residual figure: no corner sigma, no uncertainty.
        assert!(file.uncertainty().is_none());
        file.rms_px = Some(0.2);
        let u = file.uncertainty().unwrap();
        assert!(!u.correlated);
        assert_eq!(u.corner_sigma_px, 0.2);
        assert_eq!(u.covariance[0][0], 0.25);
        assert_eq!(u.covariance[4][4], 1e-4);
        assert_eq!(u.covariance[0][1], 0.0);
        // The calibration's own covariance and sigma take precedence.
        let mut c = vec![vec![0.0; 9]; 9];
        c[0][1] = 0.1;
        file.covariance = Some(c.clone());
        file.extra
            .insert("sigma_px".into(), serde_json::json!(0.15));
        let u = file.uncertainty().unwrap();
        assert!(u.correlated);
        assert_eq!((u.covariance, u.corner_sigma_px), (c, 0.15));
    }
}
