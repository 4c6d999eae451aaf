//! The `kamera` backend.

use crate::{CameraEntry, CaptureError, FrameSource};

/// Opens camera `index` (the first when `None`) through the `kamera` crate.
pub(crate) fn open(_index: Option<usize>) -> Result<Box<dyn FrameSource>, CaptureError> {
    Err(CaptureError::NoCamera)
}

/// The cameras the `kamera` crate sees.
pub(crate) fn list() -> Result<Vec<CameraEntry>, CaptureError> {
    Ok(Vec::new())
}
