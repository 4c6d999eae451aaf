//! The `kamera` backend: the portable one (V4L2 on Linux, Media Foundation on Windows,
//! AVFoundation on macOS) for a colour webcam, through the `kamera` crate.
//!
//! What it can do: open the system's default camera, start it, and give its frames as RGB
//! (kamera delivers RGB3 as it comes and YUYV converted to BGRA; Windows and macOS give 32-bit
//! BGRA/ARGB).
//!
//! What it cannot do (kamera 0.0.2 has no API for it): choose the camera, the pixel format or
//! the size (the device keeps its current format; on Linux at the first size the driver lists),
//! set exposure or gain or turn auto-exposure off, give the driver's timestamp or sequence
//! number, or time out while a camera sends nothing. A mono camera (GREY, Y16) or an MJPG-only one fails with a clear error.
//! For metrology on Linux use `v4l:/dev/videoN` (feature `v4l`), which does all of these.
//!
//! A grab after a pause restarts the stream, so that its frame is exposed after the request
//! (see [`crate::fresh_frames`]).
//!
//! kamera panics where it meets something it does not handle (no camera, an MJPG or mono
//! format, a device another program holds); every call into it runs inside
//! [`crate::panic_boundary::contain`], and the panic becomes a [`CaptureError`].

use std::time::Instant;

use crate::fresh_frames::IdleWatch;
use crate::panic_boundary::{ContainedPanic, contain};
use crate::pixel_format::{self, PixelFormat};
use crate::{CameraEntry, CaptureError, Frame, FrameSource, SourceInfo};

/// The only camera kamera can open: the system's default one.
const DEVICE: &str = "default camera";

/// What to use instead when kamera cannot decode the camera's format.
const FORMAT_HINT: &str = "the kamera backend decodes only RGB3 and YUYV; use --source \
                           v4l:/dev/videoN,format=YUYV (or format=GREY, format=Y16 for a mono \
                           camera), see `laserprof-capture list`";

/// The 4-byte pixel order kamera delivers (it asks AVFoundation for ARGB; V4L2's YUYV and
/// Media Foundation's RGB32 come as BGRA).
const FOUR_BYTE_FORMAT: PixelFormat = if cfg!(target_os = "macos") {
    PixelFormat::Argb
} else {
    PixelFormat::Bgra
};

/// A started kamera camera.
struct KameraSource {
    /// `None` only while being dropped.
    camera: Option<kamera::Camera>,
    info: SourceInfo,
    idle: IdleWatch,
}

/// Opens the default camera through kamera and grabs one frame to learn its size and format
/// (that frame is not returned: it may be older than the caller's next request).
///
/// # Errors
///
/// [`CaptureError::NoCamera`] when kamera finds no camera; [`CaptureError::Busy`] when
/// another program holds it; [`CaptureError::UnsupportedFormat`] for a format kamera cannot
/// decode; [`CaptureError::Spec`] for an index other than 0; any other kamera panic as
/// [`CaptureError::Device`] with its message.
pub(crate) fn open(index: Option<usize>) -> Result<Box<dyn FrameSource>, CaptureError> {
    let source = match index {
        None => "kamera".to_owned(),
        Some(0) => "kamera:0".to_owned(),
        Some(other) => {
            return Err(CaptureError::Spec {
                spec: format!("kamera:{other}"),
                message: "the kamera backend opens only the default camera (kamera or \
                          kamera:0); for another camera use v4l:/dev/videoN"
                    .to_owned(),
            });
        }
    };
    let camera = contain(|| {
        let camera = kamera::Camera::new_default_device();
        camera.start();
        camera
    })
    .map_err(open_error)?;
    let mut source = KameraSource {
        camera: Some(camera),
        info: SourceInfo {
            source,
            device: DEVICE.to_owned(),
            ..SourceInfo::default()
        },
        idle: IdleWatch::default(),
    };
    let (probe, format) = source.next_frame()?;
    source.info.width = probe.width;
    source.info.height = probe.height;
    source.info.format = format.to_string();
    Ok(Box::new(source))
}

/// The default camera, when kamera finds one (kamera cannot enumerate: it opens the default
/// camera and closes it again; its formats are known only once it streams).
///
/// # Errors
///
/// A kamera failure other than finding no camera (busy, a panic while opening).
pub(crate) fn list() -> Result<Vec<CameraEntry>, CaptureError> {
    match contain(kamera::Camera::new_default_device) {
        Ok(camera) => {
            // Closing can panic too (v4l's stream drop); nothing was started, so it should not.
            contain(move || drop(camera)).map_err(open_error)?;
            Ok(vec![CameraEntry {
                backend: "kamera",
                source: "kamera:0".to_owned(),
                name: DEVICE.to_owned(),
                formats: vec![
                    "its current format, if RGB3 or YUYV (kamera cannot list)".to_owned(),
                ],
            }])
        }
        Err(panic) => match open_error(panic) {
            CaptureError::NoCamera => Ok(Vec::new()),
            other => Err(other),
        },
    }
}

impl KameraSource {
    /// Waits for the next frame and decodes it, returning the format it came in.
    fn next_frame(&mut self) -> Result<(Frame, PixelFormat), CaptureError> {
        let camera = self.camera.as_ref().ok_or_else(|| CaptureError::Device {
            device: DEVICE.to_owned(),
            message: "the camera is closed".to_owned(),
        })?;
        // After a pause kamera's four queued buffers hold frames older than this request:
        // restarting the stream discards them.
        let restart = self.idle.is_stale_at(Instant::now());
        let raw = contain(|| {
            if restart {
                camera.stop();
                camera.start();
            }
            camera.wait_for_frame().map(|frame| {
                let (width, height) = frame.size_u32();
                (frame.data().data_u8().to_vec(), width, height)
            })
        })
        .map_err(frame_error)?;
        let Some((data, width, height)) = raw else {
            return Err(CaptureError::Device {
                device: DEVICE.to_owned(),
                message: "the camera stopped delivering frames (kamera gives no reason: \
                          unplugged, or taken by another program?)"
                    .to_owned(),
            });
        };
        let decoded = decode_kamera_frame(&data, width, height)?;
        self.idle.frame_returned_at(Instant::now());
        Ok(decoded)
    }
}

impl FrameSource for KameraSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn grab(&mut self) -> Result<Frame, CaptureError> {
        self.next_frame().map(|(frame, _)| frame)
    }
}

impl Drop for KameraSource {
    fn drop(&mut self) {
        if let Some(camera) = self.camera.take() {
            // A stream that cannot be stopped panics in v4l's drop; the frames are already
            // with the caller, so the panic is dropped with the camera.
            let _ = contain(move || drop(camera));
        }
    }
}

/// One kamera frame as a [`Frame`]: RGB3 (3 bytes a pixel) or the platform's 4-byte order.
///
/// # Errors
///
/// [`CaptureError::Device`] when the byte count fits neither.
fn decode_kamera_frame(
    data: &[u8],
    width: u32,
    height: u32,
) -> Result<(Frame, PixelFormat), CaptureError> {
    let pixels = width as usize * height as usize;
    let format = if data.len() == 3 * pixels {
        PixelFormat::Rgb3
    } else if data.len() == 4 * pixels {
        FOUR_BYTE_FORMAT
    } else {
        return Err(CaptureError::Device {
            device: DEVICE.to_owned(),
            message: format!(
                "kamera gave {} bytes for a {width}x{height} frame: neither 3 (RGB3) nor 4 \
                 ({FOUR_BYTE_FORMAT}) bytes a pixel",
                data.len()
            ),
        });
    };
    let frame = pixel_format::decode(format, data, width, height, 0).map_err(|err| {
        CaptureError::Device {
            device: DEVICE.to_owned(),
            message: err.to_string(),
        }
    })?;
    Ok((frame, format))
}

/// A panic while kamera opens or starts the camera.
fn open_error(panic: ContainedPanic) -> CaptureError {
    // kamera's Linux backend unwraps the first of its devices; no other unwrap of an Option
    // comes before it.
    if panic.message == "called `Option::unwrap()` on a `None` value" {
        CaptureError::NoCamera
    } else {
        busy_or_device_error(&panic, "kamera could not open the camera")
    }
}

/// A panic while kamera waits for or converts a frame.
fn frame_error(panic: ContainedPanic) -> CaptureError {
    let unsupported = |format: &str| CaptureError::UnsupportedFormat {
        format: format.to_owned(),
        hint: FORMAT_HINT.to_owned(),
    };
    if panic.message.starts_with("not yet implemented") {
        // kamera's `todo!()` for MJPG.
        unsupported("MJPG")
    } else if panic.message == "invalid buffer pixelformat" {
        unsupported("of this camera (not RGB3, YUYV)")
    } else {
        busy_or_device_error(&panic, "kamera failed while capturing")
    }
}

/// [`CaptureError::Busy`] for a panic carrying EBUSY, else the panic as a device error.
fn busy_or_device_error(panic: &ContainedPanic, what: &str) -> CaptureError {
    if is_busy(&panic.message) {
        CaptureError::Busy {
            device: DEVICE.to_owned(),
        }
    } else {
        CaptureError::Device {
            device: DEVICE.to_owned(),
            message: format!("{what}: {panic}"),
        }
    }
}

/// A panic message carrying EBUSY (kamera `expect`s and `unwrap`s `io::Error`s).
fn is_busy(message: &str) -> bool {
    message.contains("ResourceBusy") || message.contains("os error 16")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Samples;

    fn panic_with(message: &str) -> ContainedPanic {
        ContainedPanic {
            message: message.to_owned(),
            location: Some("src/linux_v4l2/mod.rs:1:1".to_owned()),
        }
    }

    #[test]
    fn kameras_panics_become_the_errors_a_user_can_act_on() {
        let none = panic_with("called `Option::unwrap()` on a `None` value");
        assert!(matches!(open_error(none), CaptureError::NoCamera));

        let busy = panic_with(
            "Failed to create buffer stream: Os { code: 16, kind: ResourceBusy, message: \
             \"Device or resource busy\" }",
        );
        assert_eq!(
            open_error(busy).to_string(),
            "default camera: the device is busy (another program is using it)"
        );

        let mjpg = frame_error(panic_with("not yet implemented: NJPG not implemented"));
        let text = mjpg.to_string();
        assert!(
            text.starts_with("pixel format MJPG is not supported; the kamera backend"),
            "{text}"
        );
        assert!(text.contains("--source v4l:/dev/videoN"), "{text}");

        let mono = frame_error(panic_with("invalid buffer pixelformat")).to_string();
        assert!(mono.contains("not RGB3, YUYV"), "{mono}");
        assert!(mono.contains("format=GREY"), "{mono}");

        let other = open_error(panic_with("device.format()")).to_string();
        assert_eq!(
            other,
            "default camera: kamera could not open the camera: device.format() \
             (at src/linux_v4l2/mod.rs:1:1)"
        );
    }

    #[test]
    fn frames_decode_as_rgb3_or_the_four_byte_order() {
        let (frame, format) = decode_kamera_frame(&[1, 2, 3, 4, 5, 6], 2, 1).unwrap();
        assert_eq!(format, PixelFormat::Rgb3);
        assert_eq!(frame.samples, Samples::U8(vec![1, 2, 3, 4, 5, 6]));

        let (frame, format) = decode_kamera_frame(&[10, 20, 30, 40], 1, 1).unwrap();
        assert_eq!(format, FOUR_BYTE_FORMAT);
        let expected = match FOUR_BYTE_FORMAT {
            PixelFormat::Argb => vec![20, 30, 40],
            _ => vec![30, 20, 10],
        };
        assert_eq!(frame.samples, Samples::U8(expected));

        let err = decode_kamera_frame(&[0; 5], 2, 1).unwrap_err().to_string();
        assert!(err.contains("kamera gave 5 bytes for a 2x1 frame"), "{err}");
    }

    #[test]
    fn another_index_than_the_default_is_refused_with_the_alternative() {
        let err = open(Some(1))
            .err()
            .map(|err| err.to_string())
            .unwrap_or_default();
        assert!(
            err.starts_with("source `kamera:1`: the kamera backend opens only"),
            "{err}"
        );
        assert!(err.contains("v4l:/dev/videoN"), "{err}");
    }

    /// On a machine without a camera (CI, this crate's test machines), kamera itself panics
    /// (it unwraps the first of no devices); the boundary turns that into "no camera found",
    /// both for `open` and for `list`. A machine with a camera checks nothing here.
    #[cfg(target_os = "linux")]
    #[test]
    fn kamera_without_a_camera_says_no_camera_found_and_does_not_panic() {
        if crate::panic_boundary::machine_has_video_node() {
            eprintln!("a /dev/video* node exists: the no-camera path is not exercised here");
            return;
        }
        // kamera's own behaviour on this machine: a panic.
        let raw = contain(kamera::Camera::new_default_device);
        assert!(
            raw.is_err(),
            "kamera opened a camera on a machine without /dev/video*"
        );

        let err = open(None).err().map(|err| err.to_string());
        assert_eq!(err.as_deref(), Some("no camera found"));
        assert_eq!(list().map(|cameras| cameras.len()).ok(), Some(0));
    }
}
