//! The V4L2 backend.

use std::path::Path;

use crate::{CameraEntry, CaptureError, FrameSource, SpecOption};

/// Opens the V4L2 device `device` with the spec's options (format, size, exposure, gain).
pub(crate) fn open(
    _device: &Path,
    _options: &[SpecOption],
) -> Result<Box<dyn FrameSource>, CaptureError> {
    Err(CaptureError::NoCamera)
}

/// The V4L2 capture devices and their formats.
pub(crate) fn list() -> Result<Vec<CameraEntry>, CaptureError> {
    Ok(Vec::new())
}
