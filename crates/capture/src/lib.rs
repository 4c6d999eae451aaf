//! laserprof-capture: live bench capture for laserprof.
//!
//! A [`FrameSource`] gives frames: the simulated camera (`sim:`), a folder played back
//! (`replay:DIR`), and, behind their features, V4L2 devices (`v4l:/dev/videoN`, feature `v4l`)
//! and the portable `kamera` backend (`kamera[:N]`, feature `kamera`). [`open`] turns a
//! `--source` text into a source; [`list`] enumerates the cameras of the built backends.
//!
//! On top of the sources: [`average`] (the mean of N frames as a 16-bit PNG with its metadata),
//! [`check`] (the laser on the calibration row: column, amplitude, clipped samples) and
//! [`session`] (a guided, resumable jig session writing the distances table laserprof-jig
//! reads).
//!
//! No source panics: every failure (no camera, busy, unplugged, unsupported pixel format, an
//! unreadable image, the end of a replay folder) is a [`CaptureError`].
//!
//! # Which camera backend
//!
//! | | `v4l:/dev/videoN` (feature `v4l`) | `kamera` (feature `kamera`) |
//! |---|---|---|
//! | platforms | Linux only | Linux, Windows, macOS |
//! | camera | any node, by path | the default camera only |
//! | pixel formats | GREY, Y16 (with the sensor's bit depth), YUYV, RGB3, chosen | the device's current one, if RGB3 or YUYV; mono (GREY, Y16) and MJPG cameras fail |
//! | size | chosen | not chosen (on Linux the first size the driver lists) |
//! | exposure, gain | set, with auto-exposure and auto-gain off | no control: the camera's automatic settings |
//! | timestamp, sequence | the driver's, on every frame | none |
//! | a camera that stops sending | an error after 10 s | waits for ever |
//!
//! For measurement use `v4l`: a frame whose exposure changes under the laser, or whose time is
//! unknown, cannot be trusted later. `kamera` is for a quick look with a webcam, and for
//! Windows and macOS. Both need libclang to build on Linux (bindgen generates the V4L2
//! bindings); the [`pixel_format`] decoders are built without either feature.

pub mod average;
pub mod check;
mod error;
mod frame;
#[cfg(any(feature = "kamera", feature = "v4l"))]
mod fresh_frames;
#[cfg(feature = "kamera")]
mod kamera_source;
#[cfg(any(feature = "kamera", feature = "v4l"))]
mod panic_boundary;
pub mod pixel_format;
pub mod replay_source;
pub mod session;
pub mod sim_source;
mod spec;
#[cfg(feature = "v4l")]
mod v4l_source;

pub use error::CaptureError;
pub use frame::{Frame, PixelLayout, Samples, SourceInfo};
pub use spec::{SourceSpec, SpecOption};

/// A camera, real or simulated, that gives frames one at a time.
pub trait FrameSource {
    /// What the source is and how it is set up.
    fn info(&self) -> &SourceInfo;

    /// Captures the next frame.
    ///
    /// # Errors
    ///
    /// The backend's failure as a [`CaptureError`] (disconnected, busy, end of a replay folder).
    fn grab(&mut self) -> Result<Frame, CaptureError>;

    /// Puts the target at `distance_in` inches from the head, for a source that can (the
    /// simulated camera, a motorised jig). The default does nothing: on a manual jig the
    /// operator moves the target.
    ///
    /// # Errors
    ///
    /// A distance the source cannot reach.
    fn move_to(&mut self, distance_in: f64) -> Result<(), CaptureError> {
        let _ = distance_in;
        Ok(())
    }
}

/// A camera a backend can open, as `list` shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraEntry {
    /// The backend (`v4l`, `kamera`).
    pub backend: &'static str,
    /// The `--source` text that opens it (`v4l:/dev/video0`, `kamera:0`).
    pub source: String,
    /// The camera's name as the driver gives it.
    pub name: String,
    /// The pixel formats it offers, with their sizes where known (`GREY 1280x1024`).
    pub formats: Vec<String>,
}

/// The hardware backends compiled into this build (`v4l`, `kamera`), in `list` order.
pub fn built_backends() -> Vec<&'static str> {
    let mut backends = Vec::new();
    if cfg!(feature = "v4l") {
        backends.push("v4l");
    }
    if cfg!(feature = "kamera") {
        backends.push("kamera");
    }
    backends
}

/// Opens the source a `--source` text names.
///
/// # Errors
///
/// [`CaptureError::BackendNotBuilt`] for a hardware backend this build lacks; otherwise the
/// backend's error (no camera, busy, unsupported format, a missing replay folder).
pub fn open(spec: &SourceSpec) -> Result<Box<dyn FrameSource>, CaptureError> {
    match spec {
        SourceSpec::Sim { options } => Ok(Box::new(sim_source::SimCamera::new(
            options,
            &spec.to_string(),
        )?)),
        SourceSpec::Replay { dir } => Ok(Box::new(replay_source::ReplaySource::open(
            dir,
            &spec.to_string(),
        )?)),
        SourceSpec::V4l { device, options } => open_v4l(device, options),
        SourceSpec::Kamera { index } => open_kamera(*index),
    }
}

#[cfg(feature = "v4l")]
fn open_v4l(
    device: &std::path::Path,
    options: &[SpecOption],
) -> Result<Box<dyn FrameSource>, CaptureError> {
    v4l_source::open(device, options)
}

#[cfg(not(feature = "v4l"))]
fn open_v4l(
    _device: &std::path::Path,
    _options: &[SpecOption],
) -> Result<Box<dyn FrameSource>, CaptureError> {
    Err(CaptureError::BackendNotBuilt {
        backend: "v4l",
        feature: "v4l",
    })
}

#[cfg(feature = "kamera")]
fn open_kamera(index: Option<usize>) -> Result<Box<dyn FrameSource>, CaptureError> {
    kamera_source::open(index)
}

#[cfg(not(feature = "kamera"))]
fn open_kamera(_index: Option<usize>) -> Result<Box<dyn FrameSource>, CaptureError> {
    Err(CaptureError::BackendNotBuilt {
        backend: "kamera",
        feature: "kamera",
    })
}

/// The cameras every built hardware backend sees (empty when none is built or none is
/// connected). The simulated and replay sources are not listed: they need no discovery.
///
/// # Errors
///
/// A backend's failure to enumerate (other than finding nothing).
pub fn list() -> Result<Vec<CameraEntry>, CaptureError> {
    #[allow(unused_mut)]
    let mut cameras = Vec::new();
    #[cfg(feature = "v4l")]
    cameras.extend(v4l_source::list()?);
    #[cfg(feature = "kamera")]
    cameras.extend(kamera_source::list()?);
    Ok(cameras)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(not(feature = "v4l"))]
    #[test]
    fn a_v4l_source_without_the_feature_says_how_to_rebuild() {
        let spec = SourceSpec::parse("v4l:/dev/video0").unwrap();
        let message = open(&spec).err().unwrap().to_string();
        assert_eq!(
            message,
            "this build has no v4l backend: rebuild with --features laserprof-capture/v4l"
        );
    }

    #[cfg(not(feature = "kamera"))]
    #[test]
    fn a_kamera_source_without_the_feature_says_how_to_rebuild() {
        let spec = SourceSpec::parse("kamera").unwrap();
        let message = open(&spec).err().unwrap().to_string();
        assert!(
            message.contains("--features laserprof-capture/kamera"),
            "{message}"
        );
    }

    #[test]
    fn unsupported_format_carries_its_hint() {
        let err = CaptureError::UnsupportedFormat {
            format: "MJPG".into(),
            hint: "use --source v4l:/dev/video0".into(),
        };
        assert_eq!(
            err.to_string(),
            "pixel format MJPG is not supported; use --source v4l:/dev/video0"
        );
    }
}
