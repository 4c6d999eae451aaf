//! Import of a camera from a laserprof camera JSON, an OpenCV YAML, a ROS `camera_info` YAML or
//! an mrcal `.cameramodel`, recognised by content (the formats [`crate::export`] writes).

use std::path::Path;

use crate::CameraError;
use crate::camera_file::{CAMERA_FORMAT, CameraFile};
use crate::pinhole::{LensModel, PinholeCamera};

fn file_error(path: &Path, message: impl Into<String>) -> CameraError {
    CameraError::CameraFile {
        path: path.to_path_buf(),
        line: 0,
        message: message.into(),
    }
}

/// The numbers of the first `[ ... ]` list after `key` (and after `data:` when `data` is set).
fn list_after(text: &str, key: &str, data: bool, path: &Path) -> Result<Vec<f64>, CameraError> {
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

fn scalar_after(text: &str, key: &str, path: &Path) -> Result<u32, CameraError> {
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
) -> Result<PinholeCamera, CameraError> {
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
/// [`CameraError::Io`] or [`CameraError::CameraFile`] saying what is missing or wrong.
pub fn import(path: &Path) -> Result<PinholeCamera, CameraError> {
    let text = std::fs::read_to_string(path).map_err(|source| CameraError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_camera(&text, path)
}

/// [`import`] on text already read; `path` names it in errors.
///
/// # Errors
/// As [`import`].
pub fn parse_camera(text: &str, path: &Path) -> Result<PinholeCamera, CameraError> {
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
        let f: CameraFile = serde_json::from_str(text).map_err(|e| CameraError::CameraFile {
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
