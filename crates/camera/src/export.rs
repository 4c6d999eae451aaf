//! Camera files: laserprof's camera JSON, and export/import of OpenCV YAML (`camera_matrix`,
//! `distortion_coefficients`), ROS `camera_info` YAML (`plumb_bob` / `rational_polynomial`)
//! and mrcal `.cameramodel` (`LENSMODEL_OPENCV5` / `LENSMODEL_OPENCV8`).
//!
//! All four use OpenCV's pixel convention (pixel (0, 0) is the centre of the top-left pixel),
//! so parameters are copied unchanged. Numbers are written in Rust's shortest round-trip form,
//! so export then import gives the same parameters bit for bit.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::intrinsics::Calibration;
use super::model::{LensModel, PinholeCamera};
use crate::JigError;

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
    pub fn from_calibration(cal: &Calibration) -> Self {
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
    /// [`JigError::InvalidArgument`] when the parameters are inconsistent.
    pub fn camera(&self) -> Result<PinholeCamera, JigError> {
        PinholeCamera::new(
            self.width,
            self.height,
            self.lens,
            [self.fx, self.fy, self.cx, self.cy],
            &self.distortion,
        )
    }
}

/// An export format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ExportFormat {
    /// OpenCV FileStorage YAML.
    Opencv,
    /// ROS `camera_info` YAML.
    Ros,
    /// mrcal `.cameramodel`.
    Mrcal,
}

impl std::str::FromStr for ExportFormat {
    type Err = JigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "opencv" => Ok(Self::Opencv),
            "ros" => Ok(Self::Ros),
            "mrcal" => Ok(Self::Mrcal),
            _ => Err(JigError::InvalidArgument(format!(
                "export format '{s}': expected opencv, ros or mrcal"
            ))),
        }
    }
}

fn list(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:?}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Writes a camera in the given format.
pub fn export(camera: &PinholeCamera, format: ExportFormat) -> String {
    let (fx, fy, cx, cy) = (camera.fx(), camera.fy(), camera.cx(), camera.cy());
    let k = [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0];
    let d = camera.distortion();
    match format {
        ExportFormat::Opencv => format!(
            "%YAML:1.0\n---\nimage_width: {}\nimage_height: {}\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ {} ]\ndistortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: {}\n   dt: d\n   data: [ {} ]\n",
            camera.width,
            camera.height,
            list(&k),
            d.len(),
            list(d)
        ),
        ExportFormat::Ros => {
            let model = match camera.lens {
                LensModel::Opencv5 => "plumb_bob",
                LensModel::Opencv8 => "rational_polynomial",
            };
            let p = [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0];
            format!(
                "image_width: {}\nimage_height: {}\ncamera_name: camera\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [{}]\ndistortion_model: {model}\ndistortion_coefficients:\n  rows: 1\n  cols: {}\n  data: [{}]\nrectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]\nprojection_matrix:\n  rows: 3\n  cols: 4\n  data: [{}]\n",
                camera.width,
                camera.height,
                list(&k),
                d.len(),
                list(d),
                list(&p)
            )
        }
        ExportFormat::Mrcal => {
            let mut intr = vec![fx, fy, cx, cy];
            intr.extend_from_slice(d);
            format!(
                "# generated by laserprof-jig\n{{\n    'lensmodel':  '{}',\n    # intrinsics are fx,fy,cx,cy,distortion0,distortion1,....\n    'intrinsics': [ {} ],\n    # extrinsics are rt_fromref\n    'extrinsics': [ 0.0, 0.0, 0.0, 0.0, 0.0, 0.0 ],\n    'imagersize': [ {}, {} ],\n}}\n",
                camera.lens.mrcal_name(),
                list(&intr),
                camera.width,
                camera.height
            )
        }
    }
}

fn file_error(path: &Path, message: impl Into<String>) -> JigError {
    JigError::CameraFile {
        path: path.to_path_buf(),
        line: 0,
        message: message.into(),
    }
}

/// The numbers of the first `[ ... ]` list after `key` (and after `data:` when `data` is set).
fn list_after(text: &str, key: &str, data: bool, path: &Path) -> Result<Vec<f64>, JigError> {
    let start = text
        .find(key)
        .ok_or_else(|| file_error(path, format!("no '{key}'")))?;
    let mut rest = &text[start + key.len()..];
    if data {
        let d = rest
            .find("data:")
            .ok_or_else(|| file_error(path, format!("'{key}' has no 'data:'")))?;
        rest = &rest[d..];
    }
    let open = rest
        .find('[')
        .ok_or_else(|| file_error(path, format!("'{key}' has no list")))?;
    let close = rest[open..]
        .find(']')
        .ok_or_else(|| file_error(path, format!("'{key}': unterminated list")))?;
    rest[open + 1..open + close]
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| file_error(path, format!("'{key}': '{s}' is not a finite number")))
        })
        .collect()
}

fn scalar_after(text: &str, key: &str, path: &Path) -> Result<u32, JigError> {
    let start = text
        .find(&format!("{key}:"))
        .ok_or_else(|| file_error(path, format!("no '{key}'")))?;
    let rest = &text[start + key.len() + 1..];
    let line = rest.lines().next().unwrap_or("").trim();
    line.parse()
        .map_err(|_| file_error(path, format!("'{key}': '{line}' is not a pixel count")))
}

fn from_k_and_d(
    path: &Path,
    width: u32,
    height: u32,
    lens: Option<LensModel>,
    k: &[f64],
    d: &[f64],
) -> Result<PinholeCamera, JigError> {
    if k[1].abs() > 1e-12 * k[0].abs() {
        return Err(file_error(
            path,
            "camera_matrix has skew; laserprof models zero skew",
        ));
    }
    let mut d = d.to_vec();
    let lens = match (lens, d.len()) {
        (Some(l), n) if n == l.n_distortion() => l,
        (None, 5) => LensModel::Opencv5,
        (None, 4) => {
            d.push(0.0);
            LensModel::Opencv5
        }
        (None, 8) => LensModel::Opencv8,
        (_, n) => {
            return Err(file_error(
                path,
                format!("{n} distortion coefficients: expected 4, 5 or 8"),
            ));
        }
    };
    PinholeCamera::new(width, height, lens, [k[0], k[4], k[2], k[5]], &d)
        .map_err(|e| file_error(path, e.to_string()))
}

/// Reads a camera from a laserprof camera JSON, an OpenCV YAML, a ROS `camera_info` YAML or an
/// mrcal `.cameramodel`, recognised by content.
///
/// # Errors
/// [`JigError::Io`] or [`JigError::CameraFile`] saying what is missing or wrong.
pub fn import(path: &Path) -> Result<PinholeCamera, JigError> {
    let text = std::fs::read_to_string(path).map_err(|source| JigError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_camera(&text, path)
}

/// [`import`] on text already read; `path` names it in errors.
///
/// # Errors
/// As [`import`].
pub fn parse_camera(text: &str, path: &Path) -> Result<PinholeCamera, JigError> {
    // Strip comments for the YAML and Python-literal formats.
    let uncommented: String = text
        .lines()
        .map(|l| {
            if l.trim_start().starts_with('#') {
                ""
            } else {
                l
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    if uncommented.contains("'lensmodel'") || uncommented.contains("\"lensmodel\"") {
        let lens = if uncommented.contains("LENSMODEL_OPENCV5") {
            LensModel::Opencv5
        } else if uncommented.contains("LENSMODEL_OPENCV8") {
            LensModel::Opencv8
        } else {
            return Err(file_error(
                path,
                "mrcal lens model must be LENSMODEL_OPENCV5 or LENSMODEL_OPENCV8",
            ));
        };
        let key = if uncommented.contains("'intrinsics'") {
            "'intrinsics'"
        } else {
            "\"intrinsics\""
        };
        let intr = list_after(&uncommented, key, false, path)?;
        let skey = if uncommented.contains("'imagersize'") {
            "'imagersize'"
        } else {
            "\"imagersize\""
        };
        let size = list_after(&uncommented, skey, false, path)?;
        if size.len() != 2 || intr.len() < 4 {
            return Err(file_error(
                path,
                "mrcal model needs 'intrinsics' and a 2-element 'imagersize'",
            ));
        }
        return PinholeCamera::new(
            size[0] as u32,
            size[1] as u32,
            lens,
            [intr[0], intr[1], intr[2], intr[3]],
            &intr[4..],
        )
        .map_err(|e| file_error(path, e.to_string()));
    }
    if text.trim_start().starts_with('{') {
        let f: CameraFile = serde_json::from_str(text).map_err(|e| JigError::CameraFile {
            path: path.to_path_buf(),
            line: e.line(),
            message: format!("not a laserprof camera file: {e}"),
        })?;
        if f.format != CAMERA_FORMAT {
            return Err(file_error(
                path,
                format!("format '{}', expected {CAMERA_FORMAT}", f.format),
            ));
        }
        return f.camera().map_err(|e| file_error(path, e.to_string()));
    }
    if uncommented.contains("camera_matrix") {
        let width = scalar_after(&uncommented, "image_width", path)?;
        let height = scalar_after(&uncommented, "image_height", path)?;
        let k = list_after(&uncommented, "camera_matrix", true, path)?;
        if k.len() != 9 {
            return Err(file_error(
                path,
                format!("camera_matrix has {} entries, expected 9", k.len()),
            ));
        }
        let d = list_after(&uncommented, "distortion_coefficients", true, path)?;
        let lens = if uncommented.contains("rational_polynomial") {
            Some(LensModel::Opencv8)
        } else if uncommented.contains("plumb_bob") {
            Some(LensModel::Opencv5)
        } else {
            None
        };
        return from_k_and_d(path, width, height, lens, &k, &d);
    }
    Err(file_error(
        path,
        "not a camera file: expected laserprof camera JSON, OpenCV or ROS YAML, or an mrcal .cameramodel",
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn every_format_round_trips_to_1e9_px() {
        for (lens, d) in [
            (
                LensModel::Opencv5,
                vec![
                    -0.2134567891234,
                    0.0812345,
                    0.00123456789,
                    -0.000712345,
                    -0.0101,
                ],
            ),
            (
                LensModel::Opencv8,
                vec![
                    -0.21,
                    0.08,
                    0.0012,
                    -0.0007,
                    -0.01,
                    0.0512345678,
                    0.0101,
                    0.00213,
                ],
            ),
        ] {
            let cam = PinholeCamera::new(
                1024,
                768,
                lens,
                [
                    1100.123456789,
                    1095.987654321,
                    517.3141592653,
                    381.2718281828,
                ],
                &d,
            )
            .unwrap();
            for fmt in [ExportFormat::Opencv, ExportFormat::Ros, ExportFormat::Mrcal] {
                let text = export(&cam, fmt);
                let back = parse_camera(&text, Path::new("x")).unwrap();
                assert_eq!(back.lens, cam.lens, "{fmt:?}");
                assert_eq!((back.width, back.height), (1024, 768));
                for p in [Vector3::new(0.3, -0.2, 1.0), Vector3::new(-0.41, 0.3, 1.0)] {
                    let diff = (back.project(&p).unwrap() - cam.project(&p).unwrap()).norm();
                    assert!(diff < 1e-9, "{fmt:?} {diff}");
                }
            }
            let json = serde_json::to_string(&CameraFile::from_camera(&cam)).unwrap();
            assert_eq!(parse_camera(&json, Path::new("x")).unwrap(), cam);
        }
    }

    #[test]
    fn broken_camera_files_are_clear_errors() {
        let e = parse_camera(
            "image_width: 640\nimage_height: 480\ncamera_matrix:\n  data: [1, 0, 2]\n",
            Path::new("c.yaml"),
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("c.yaml") && e.to_string().contains("9"),
            "{e}"
        );
        let e = parse_camera("hello", Path::new("c.txt")).unwrap_err();
        assert!(e.to_string().contains("not a camera file"));
        let e = parse_camera(
            "{'lensmodel': 'LENSMODEL_SPLINED_STEREOGRAPHIC'}",
            Path::new("m"),
        )
        .unwrap_err();
        assert!(e.to_string().contains("OPENCV5"));
    }
}
