//! The ring-head model file (`laserprof-jig ring-head --out ring-head.json`): the head (camera,
//! laser surface, covariance), the calibration points in radius units, the verdict when a
//! tolerance was given, and what each image gave.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::CameraError;
use crate::head_file::ImageRecord;
use crate::ring_head::RingHead;
use crate::ring_head_calibration::RingHeadCalibration;
use crate::ring_head_certify::RingHeadCertification;

/// The `"format"` of a ring-head model file.
pub const RING_HEAD_FORMAT: &str = "laserprof/ring-head-model";
/// The version this crate writes and reads.
pub const RING_HEAD_VERSION: u32 = 1;

/// A ring-head model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RingHeadFile {
    /// [`RING_HEAD_FORMAT`].
    pub format: String,
    /// [`RING_HEAD_VERSION`].
    pub version: u32,
    /// Length unit of the surface, the points and the radii (`in` or `mm`).
    pub unit: String,
    /// The calibration: the head and its points.
    pub calibration: RingHeadCalibration,
    /// The verdict, when a tolerance was given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub certification: Option<RingHeadCertification>,
    /// The ring-on-board images and what each gave.
    #[serde(default)]
    pub images: Vec<ImageRecord>,
}

impl RingHeadFile {
    /// A file of a calibration.
    pub fn new(
        unit: &str,
        calibration: RingHeadCalibration,
        certification: Option<RingHeadCertification>,
        images: Vec<ImageRecord>,
    ) -> Self {
        Self {
            format: RING_HEAD_FORMAT.into(),
            version: RING_HEAD_VERSION,
            unit: unit.into(),
            calibration,
            certification,
            images,
        }
    }

    /// The head.
    pub fn head(&self) -> &RingHead {
        &self.calibration.head
    }

    /// The file as pretty-printed JSON.
    ///
    /// # Errors
    /// [`CameraError::InvalidArgument`] when a value cannot be written as JSON.
    pub fn to_json(&self) -> Result<String, CameraError> {
        serde_json::to_string_pretty(self)
            .map(|s| s + "\n")
            .map_err(|e| CameraError::InvalidArgument(format!("ring-head model file: {e}")))
    }

    /// Parses a ring-head model file; `path` names it in errors.
    ///
    /// # Errors
    /// [`CameraError::CameraFile`] naming the line for text that is not such a file, another
    /// format or version, or a head that does not validate ([`RingHead::validate`]).
    pub fn parse(text: &str, path: &Path) -> Result<Self, CameraError> {
        let fail = |line: usize, message: String| CameraError::CameraFile {
            path: path.to_path_buf(),
            line,
            message,
        };
        let f: Self = serde_json::from_str(text).map_err(|e| {
            fail(
                e.line(),
                format!("not a laserprof ring-head model file: {e}"),
            )
        })?;
        if f.format != RING_HEAD_FORMAT {
            return Err(fail(
                0,
                format!("format '{}', expected {RING_HEAD_FORMAT}", f.format),
            ));
        }
        if f.version != RING_HEAD_VERSION {
            return Err(fail(
                0,
                format!(
                    "version {}, this tool reads version {RING_HEAD_VERSION}",
                    f.version
                ),
            ));
        }
        f.head()
            .validate()
            .map_err(|e| fail(0, format!("the head is not valid: {e}")))?;
        Ok(f)
    }

    /// Reads a ring-head model file.
    ///
    /// # Errors
    /// [`CameraError::Io`], or as [`RingHeadFile::parse`].
    pub fn open(path: &Path) -> Result<Self, CameraError> {
        let text = std::fs::read_to_string(path).map_err(|source| CameraError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }
}
