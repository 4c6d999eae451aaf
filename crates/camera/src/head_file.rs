//! The pinhole head file (`laser-plane --out head.json`): the head and what each image gave.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::CameraError;
use crate::head::PinholeHead;

/// The `"format"` of a pinhole head file.
pub const HEAD_FORMAT: &str = "laserprof/pinhole-head";

/// What one input image gave.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImageRecord {
    /// The image.
    pub image: String,
    /// Points it contributed.
    #[serde(default)]
    pub points: usize,
    /// Why it contributed none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// A pinhole head file (`laser-plane --out head.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeadFile {
    /// [`HEAD_FORMAT`].
    pub format: String,
    /// 1.
    pub version: u32,
    /// Length unit of the plane, the frame and radii (`in` or `mm`).
    pub unit: String,
    /// The head.
    pub head: PinholeHead,
    /// The laser-on-board images.
    pub plane_images: Vec<ImageRecord>,
    /// The jig images that tied the head frame.
    #[serde(default)]
    pub jig_images: Vec<ImageRecord>,
}

impl HeadFile {
    /// Reads a head file.
    ///
    /// # Errors
    /// [`CameraError::Io`] or [`CameraError::CameraFile`].
    pub fn open(path: &Path) -> Result<Self, CameraError> {
        let text = std::fs::read_to_string(path).map_err(|source| CameraError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let f: Self = serde_json::from_str(&text).map_err(|e| CameraError::CameraFile {
            path: path.to_path_buf(),
            line: e.line(),
            message: format!("not a laserprof pinhole head file: {e}"),
        })?;
        if f.format != HEAD_FORMAT {
            return Err(CameraError::CameraFile {
                path: path.to_path_buf(),
                line: 0,
                message: format!("format '{}', expected {HEAD_FORMAT}", f.format),
            });
        }
        Ok(f)
    }
}
