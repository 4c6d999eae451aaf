//! The V4L2 backend (`v4l:/dev/videoN`, feature `v4l`, Linux only): the metrology one.
//!
//! What it can do: choose the pixel format (`GREY`, `Y16`, `YUYV`, `RGB3`) and the size, set
//! the exposure and the gain with auto-exposure and auto-gain off, and keep the driver's
//! timestamp and sequence number of every frame. Settings are `key=value` after the device:
//!
//! | key | value | effect |
//! |---|---|---|
//! | `format` | `GREY`, `Y16`, `YUYV`, `RGB3` | the pixel format (default: the device's current one if decodable, else the first of Y16, GREY, YUYV, RGB3 it offers) |
//! | `size` | `WIDTHxHEIGHT` | the frame size (default: the device's current one); the device must offer it exactly |
//! | `exposure` | microseconds | `V4L2_CID_EXPOSURE_ABSOLUTE` (100 µs steps), after `V4L2_CID_EXPOSURE_AUTO` is set to manual |
//! | `gain` | whole number, the device's units | `V4L2_CID_GAIN`, after `V4L2_CID_AUTOGAIN` is turned off |
//! | `bits` | 1 to 16 (`Y16` only) | the sensor's depth in the low bits of each word (a 12-bit sensor: `bits=12`); samples are scaled to 16 bits, so clipping is seen at the sensor's full scale. Default 16 |
//! | `layout` | `rgb`, `grey` (`YUYV` only) | RGB (default), or the luma bytes alone |
//!
//! `v4l:/dev/video0,format=Y16,bits=12,size=1280x1024,exposure=2000,gain=4`
//!
//! What it cannot do: run outside Linux (elsewhere a `v4l:` source is an error saying so; use
//! `kamera`), decode compressed formats (MJPG, H.264: a compressed frame is no measurement),
//! or use multi-planar devices. A setting the device lacks (no exposure control, a size it does
//! not offer) is an error naming it, never silently ignored.
//!
//! A grab after a pause restarts the stream, so that its frame is exposed after the request
//! (see [`crate::fresh_frames`]); the driver's sequence numbers may start again from 0 then.
//!
//! Errors: a missing node is [`CaptureError::NoCameraAt`] naming it; a node another program
//! streams from is [`CaptureError::Busy`]; a device gone mid-stream (`ENODEV`, `EIO`) is
//! [`CaptureError::Disconnected`]. The `v4l` crate panics in a few places (dropping a stream
//! that cannot be stopped, a control type it does not know); every call into it runs inside
//! [`crate::panic_boundary::contain`].

#[cfg(target_os = "linux")]
pub(crate) use linux::{list, open};

/// Opens a V4L2 device: on this platform, an error saying V4L2 is Linux only.
///
/// # Errors
///
/// Always [`CaptureError::Device`].
#[cfg(not(target_os = "linux"))]
pub(crate) fn open(
    device: &std::path::Path,
    _options: &[crate::SpecOption],
) -> Result<Box<dyn crate::FrameSource>, crate::CaptureError> {
    Err(crate::CaptureError::Device {
        device: device.display().to_string(),
        message: "the v4l backend is Linux only; use --source kamera".to_owned(),
    })
}

/// The V4L2 devices: none outside Linux.
///
/// # Errors
///
/// Never.
#[cfg(not(target_os = "linux"))]
pub(crate) fn list() -> Result<Vec<crate::CameraEntry>, crate::CaptureError> {
    Ok(Vec::new())
}

#[cfg(target_os = "linux")]
mod linux {
    use std::io;
    use std::path::Path;
    use std::time::{Duration, Instant};

    use v4l::buffer::{Flags as BufferFlags, Type as BufferType};
    use v4l::capability::Flags as CapabilityFlags;
    use v4l::control::{Control, Description, Value};
    use v4l::framesize::FrameSizeEnum;
    use v4l::io::mmap::Stream;
    use v4l::io::traits::{CaptureStream, Stream as _};
    use v4l::video::Capture;
    use v4l::{Device, Format, FourCC, v4l_sys};

    use crate::fresh_frames::IdleWatch;
    use crate::panic_boundary::{ContainedPanic, contain};
    use crate::pixel_format::{self, PixelFormat};
    use crate::{
        CameraEntry, CaptureError, Frame, FrameSource, PixelLayout, SourceInfo, SourceSpec,
        SpecOption,
    };

    // errno values of <asm-generic/errno-base.h>, the same on every Linux architecture.
    const ENOENT: i32 = 2;
    const EIO: i32 = 5;
    const ENXIO: i32 = 6;
    const EACCES: i32 = 13;
    const EBUSY: i32 = 16;
    const ENODEV: i32 = 19;
    const ENOTTY: i32 = 25;
    const ERANGE: i32 = 34;

    /// A V4L2 control this backend sets, with the names a user may know it by.
    #[derive(Debug, Clone, Copy)]
    struct Cid {
        id: u32,
        /// The kernel's macro name.
        macro_name: &'static str,
        /// The name `v4l2-ctl --list-ctrls` shows.
        ctl_name: &'static str,
    }

    // Control ids of <linux/v4l2-controls.h>, from the bindings the v4l crate generates.
    const EXPOSURE_AUTO: Cid = Cid {
        id: v4l_sys::V4L2_CID_EXPOSURE_AUTO,
        macro_name: "V4L2_CID_EXPOSURE_AUTO",
        ctl_name: "auto_exposure",
    };
    const EXPOSURE_ABSOLUTE: Cid = Cid {
        id: v4l_sys::V4L2_CID_EXPOSURE_ABSOLUTE,
        macro_name: "V4L2_CID_EXPOSURE_ABSOLUTE",
        ctl_name: "exposure_time_absolute",
    };
    const AUTOGAIN: Cid = Cid {
        id: v4l_sys::V4L2_CID_AUTOGAIN,
        macro_name: "V4L2_CID_AUTOGAIN",
        ctl_name: "gain_automatic",
    };
    const GAIN: Cid = Cid {
        id: v4l_sys::V4L2_CID_GAIN,
        macro_name: "V4L2_CID_GAIN",
        ctl_name: "gain",
    };
    /// `V4L2_EXPOSURE_MANUAL` of the `V4L2_CID_EXPOSURE_AUTO` menu.
    const EXPOSURE_MANUAL: i64 = v4l_sys::v4l2_exposure_auto_type_V4L2_EXPOSURE_MANUAL as i64;
    /// `V4L2_CID_EXPOSURE_ABSOLUTE` counts in 100 µs.
    const EXPOSURE_UNIT_US: f64 = 100.0;

    /// Driver buffers: two keep at most one frame queued ahead of the one asked for.
    const BUFFERS: u32 = 2;
    /// How long a grab waits for the driver before giving up.
    const FRAME_TIMEOUT: Duration = Duration::from_secs(10);
    /// Frames the driver marks as corrupt that a grab skips before it fails.
    const CORRUPT_FRAMES_SKIPPED: usize = 3;

    /// The formats this backend decodes, in the order it prefers them when none is asked for.
    const DECODED: [&[u8; 4]; 4] = [b"Y16 ", b"GREY", b"YUYV", b"RGB3"];

    const KEYS: &str = "format, size, exposure, gain, bits, layout";

    /// The settings of a `v4l:` source.
    #[derive(Debug, Default, PartialEq)]
    struct Settings {
        format: Option<FourCC>,
        size: Option<(u32, u32)>,
        exposure_us: Option<f64>,
        gain: Option<i64>,
        bits: Option<u8>,
        layout: Option<PixelLayout>,
    }

    fn parse_settings(spec: &str, options: &[SpecOption]) -> Result<Settings, CaptureError> {
        let bad = |message: String| CaptureError::Spec {
            spec: spec.to_owned(),
            message,
        };
        let mut settings = Settings::default();
        for SpecOption { key, value } in options {
            match key.as_str() {
                "format" => {
                    let code = DECODED
                        .iter()
                        .find(|code| fourcc_text(code) == value.to_ascii_uppercase())
                        .ok_or_else(|| {
                            bad(format!(
                                "format `{value}` is not one of GREY, Y16, YUYV, RGB3"
                            ))
                        })?;
                    settings.format = Some(FourCC::new(code));
                }
                "size" => {
                    let size = value
                        .split_once(['x', 'X'])
                        .and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?)))
                        .filter(|&(w, h): &(u32, u32)| {
                            (1..=65_535).contains(&w) && (1..=65_535).contains(&h)
                        });
                    settings.size = Some(size.ok_or_else(|| {
                        bad(format!(
                            "size `{value}` is not WIDTHxHEIGHT with both in 1..=65535 (1280x1024)"
                        ))
                    })?);
                }
                "exposure" => {
                    let exposure = value
                        .parse::<f64>()
                        .ok()
                        .filter(|us| us.is_finite() && *us > 0.0 && *us <= 1e9);
                    settings.exposure_us = Some(exposure.ok_or_else(|| {
                        bad(format!(
                            "exposure `{value}` is not a time in microseconds in (0, 1e9]"
                        ))
                    })?);
                }
                "gain" => {
                    settings.gain = Some(value.parse().map_err(|_| {
                        bad(format!(
                            "gain `{value}` is not a whole number (the device's units)"
                        ))
                    })?);
                }
                "bits" => {
                    let bits = value.parse().ok().filter(|bits| (1..=16).contains(bits));
                    settings.bits = Some(bits.ok_or_else(|| {
                        bad(format!("bits `{value}` is not a bit depth in 1..=16"))
                    })?);
                }
                "layout" => {
                    settings.layout = Some(match value.as_str() {
                        "rgb" => PixelLayout::Rgb,
                        "grey" => PixelLayout::Grey,
                        _ => return Err(bad(format!("layout `{value}` is not rgb or grey"))),
                    });
                }
                other => {
                    return Err(bad(format!(
                        "unknown setting `{other}`; the keys are {KEYS}"
                    )));
                }
            }
        }
        Ok(settings)
    }

    /// The decoder for a device format, with the settings that refine it.
    fn decoder(
        spec: &str,
        fourcc: FourCC,
        settings: &Settings,
    ) -> Result<PixelFormat, CaptureError> {
        let bad = |message: String| CaptureError::Spec {
            spec: spec.to_owned(),
            message,
        };
        if settings.bits.is_some() && &fourcc.repr != b"Y16 " {
            return Err(bad(format!(
                "bits applies to format=Y16, not {}",
                fourcc_text(&fourcc.repr)
            )));
        }
        if settings.layout.is_some() && &fourcc.repr != b"YUYV" {
            return Err(bad(format!(
                "layout applies to format=YUYV, not {}",
                fourcc_text(&fourcc.repr)
            )));
        }
        Ok(match &fourcc.repr {
            b"GREY" => PixelFormat::Grey,
            b"Y16 " => PixelFormat::Y16 {
                bits: settings.bits.unwrap_or(16),
            },
            b"YUYV" => PixelFormat::Yuyv {
                layout: settings.layout.unwrap_or(PixelLayout::Rgb),
            },
            b"RGB3" => PixelFormat::Rgb3,
            _ => {
                return Err(CaptureError::UnsupportedFormat {
                    format: fourcc_text(&fourcc.repr),
                    hint: "the v4l backend decodes GREY, Y16, YUYV and RGB3".to_owned(),
                });
            }
        })
    }

    /// A four-character code as text, trailing blanks dropped (`Y16 ` is `Y16`).
    fn fourcc_text(code: &[u8; 4]) -> String {
        String::from_utf8_lossy(code).trim_end().to_owned()
    }

    /// An `io::Error` of the device at `path` as the [`CaptureError`] a user can act on.
    fn device_error(path: &str, what: &str, err: &io::Error) -> CaptureError {
        match err.raw_os_error() {
            Some(ENOENT | ENXIO) => CaptureError::NoCameraAt {
                device: path.to_owned(),
            },
            Some(EBUSY) => CaptureError::Busy {
                device: path.to_owned(),
            },
            Some(ENODEV | EIO) => CaptureError::Disconnected {
                device: path.to_owned(),
            },
            Some(EACCES) => CaptureError::Device {
                device: path.to_owned(),
                message: format!("{what}: permission denied (is this user in the `video` group?)"),
            },
            Some(ENOTTY) => CaptureError::Device {
                device: path.to_owned(),
                message: format!("{what}: not a V4L2 device"),
            },
            _ => CaptureError::Device {
                device: path.to_owned(),
                message: format!("{what}: {err}"),
            },
        }
    }

    /// A panic of the `v4l` crate at `path`.
    fn panic_error(path: &str, what: &str, panic: &ContainedPanic) -> CaptureError {
        CaptureError::Device {
            device: path.to_owned(),
            message: format!("{what}: the v4l crate failed: {panic}"),
        }
    }

    /// Runs one `v4l` call on the device at `path`; its panic or `io::Error` becomes a
    /// [`CaptureError`] saying `what` was being done.
    fn call<T>(
        path: &str,
        what: &str,
        body: impl FnOnce() -> io::Result<T>,
    ) -> Result<T, CaptureError> {
        match contain(body) {
            Ok(Ok(value)) => Ok(value),
            Ok(Err(err)) => Err(device_error(path, what, &err)),
            Err(panic) => Err(panic_error(path, what, &panic)),
        }
    }

    /// Opens the node and checks that it captures single-planar video by streaming.
    fn open_capture_device(path: &str) -> Result<(Device, String), CaptureError> {
        let device = call(path, "opening", || Device::with_path(path))?;
        let caps = call(path, "querying its capabilities", || device.query_caps())?;
        let needed = CapabilityFlags::VIDEO_CAPTURE | CapabilityFlags::STREAMING;
        if !caps.capabilities.contains(needed) {
            return Err(CaptureError::Device {
                device: path.to_owned(),
                message: format!(
                    "not a streaming video capture device (a {} node of driver {})",
                    caps.capabilities, caps.driver
                ),
            });
        }
        Ok((device, caps.card))
    }

    /// A started V4L2 capture.
    struct V4lSource {
        /// `None` only while being dropped.
        stream: Option<Stream<'static>>,
        /// `None` only while being dropped; dropped after the stream.
        device: Option<Device>,
        path: String,
        decoder: PixelFormat,
        format: Format,
        info: SourceInfo,
        idle: IdleWatch,
    }

    /// Opens `device` with the spec's settings and starts no stream yet (the first grab does).
    ///
    /// # Errors
    ///
    /// [`CaptureError::NoCameraAt`] for a missing node, [`CaptureError::Busy`] when another
    /// program streams from it, [`CaptureError::Spec`] for a bad setting or one the device
    /// cannot honour (a size it does not offer, a value out of a control's range),
    /// [`CaptureError::UnsupportedFormat`] for a format it does not offer, and
    /// [`CaptureError::Device`] naming a control it lacks.
    pub(crate) fn open(
        device: &Path,
        options: &[SpecOption],
    ) -> Result<Box<dyn FrameSource>, CaptureError> {
        let spec = SourceSpec::V4l {
            device: device.to_path_buf(),
            options: options.to_vec(),
        }
        .to_string();
        let settings = parse_settings(&spec, options)?;
        let path = device.display().to_string();
        let (handle, card) = open_capture_device(&path)?;
        let format = choose_format(&handle, &path, &spec, &settings)?;
        let decoder = decoder(&spec, format.fourcc, &settings)?;
        let (exposure_us, gain) = apply_controls(&handle, &path, &spec, &settings)?;
        let stream = call(&path, "allocating capture buffers", || {
            let mut stream =
                Stream::<'static>::with_buffers(&handle, BufferType::VideoCapture, BUFFERS)?;
            stream.set_timeout(FRAME_TIMEOUT);
            Ok(stream)
        })?;
        let info = SourceInfo {
            source: spec,
            device: if card.is_empty() {
                path.clone()
            } else {
                format!("{path} ({card})")
            },
            format: fourcc_text(&format.fourcc.repr),
            width: format.width,
            height: format.height,
            exposure_us,
            gain,
        };
        Ok(Box::new(V4lSource {
            stream: Some(stream),
            device: Some(handle),
            path,
            decoder,
            format,
            info,
            idle: IdleWatch::default(),
        }))
    }

    /// Sets the pixel format and size the settings ask for (or keeps the device's) and checks
    /// that the driver took them as asked (V4L2 drivers adjust silently).
    fn choose_format(
        device: &Device,
        path: &str,
        spec: &str,
        settings: &Settings,
    ) -> Result<Format, CaptureError> {
        let current = call(path, "reading its format", || device.format())?;
        let offered: Vec<FourCC> = call(path, "listing its formats", || device.enum_formats())?
            .into_iter()
            .map(|description| description.fourcc)
            .collect();
        let offered_text = || {
            offered
                .iter()
                .map(|fourcc| fourcc_text(&fourcc.repr))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let fourcc = match settings.format {
            Some(asked) if offered.contains(&asked) => asked,
            Some(asked) => {
                return Err(CaptureError::UnsupportedFormat {
                    format: fourcc_text(&asked.repr),
                    hint: format!("{path} offers {}", offered_text()),
                });
            }
            None if DECODED.contains(&&current.fourcc.repr) => current.fourcc,
            None => DECODED
                .iter()
                .map(|code| FourCC::new(code))
                .find(|code| offered.contains(code))
                .ok_or_else(|| CaptureError::UnsupportedFormat {
                    format: offered_text(),
                    hint: format!(
                        "{path} offers none of GREY, Y16, YUYV, RGB3, the formats the v4l backend decodes"
                    ),
                })?,
        };
        let (width, height) = settings.size.unwrap_or((current.width, current.height));
        let asked = Format::new(width, height, fourcc);
        let set = call(path, "setting its format", || device.set_format(&asked))?;
        if set.fourcc != fourcc || (set.width, set.height) != (width, height) {
            let sizes = frame_sizes(device, path, fourcc);
            return Err(CaptureError::Spec {
                spec: spec.to_owned(),
                message: format!(
                    "{path} gave {}x{} {} for the {width}x{height} {} asked; its {} sizes: {sizes}",
                    set.width,
                    set.height,
                    fourcc_text(&set.fourcc.repr),
                    fourcc_text(&fourcc.repr),
                    fourcc_text(&fourcc.repr),
                ),
            });
        }
        Ok(set)
    }

    /// The sizes the device offers for `fourcc` (`640x480, 1280x1024`, or a stepwise range);
    /// empty when the driver cannot list them.
    fn frame_sizes(device: &Device, path: &str, fourcc: FourCC) -> String {
        call(path, "listing its sizes", || device.enum_framesizes(fourcc))
            .unwrap_or_default()
            .into_iter()
            .map(|size| match size.size {
                FrameSizeEnum::Discrete(discrete) => discrete.to_string(),
                FrameSizeEnum::Stepwise(stepwise) => stepwise.to_string(),
            })
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Sets exposure (auto-exposure to manual first) and gain (auto-gain off first) when asked,
    /// and reads back the values in force: `(exposure in µs, gain)`, each `None` when the device
    /// has no such control.
    fn apply_controls(
        device: &Device,
        path: &str,
        spec: &str,
        settings: &Settings,
    ) -> Result<(Option<f64>, Option<f64>), CaptureError> {
        // Ranges for the messages; a device whose control list the v4l crate cannot read (a
        // control type it does not know) still gets its controls set, checked by the driver.
        let described: Vec<Description> =
            call(path, "listing its controls", || device.query_controls()).unwrap_or_default();
        if let Some(exposure_us) = settings.exposure_us {
            let units = (exposure_us / EXPOSURE_UNIT_US).round() as i64;
            if has_control(device, EXPOSURE_AUTO) {
                set_control(
                    device,
                    path,
                    spec,
                    &described,
                    EXPOSURE_AUTO,
                    EXPOSURE_MANUAL,
                    "auto-exposure off",
                )?;
            }
            require_control(device, path, EXPOSURE_ABSOLUTE, "exposure")?;
            set_control(
                device,
                path,
                spec,
                &described,
                EXPOSURE_ABSOLUTE,
                units,
                &format!("exposure={exposure_us}"),
            )?;
        }
        if let Some(gain) = settings.gain {
            if has_control(device, AUTOGAIN) {
                set_control(device, path, spec, &described, AUTOGAIN, 0, "auto-gain off")?;
            }
            require_control(device, path, GAIN, "gain")?;
            set_control(
                device,
                path,
                spec,
                &described,
                GAIN,
                gain,
                &format!("gain={gain}"),
            )?;
        }
        let exposure_us =
            read_control(device, EXPOSURE_ABSOLUTE.id).map(|units| units as f64 * EXPOSURE_UNIT_US);
        let gain = read_control(device, GAIN.id).map(|gain| gain as f64);
        Ok((exposure_us, gain))
    }

    /// The control's current integer value, `None` when the device has no such control.
    fn read_control(device: &Device, id: u32) -> Option<i64> {
        match contain(|| device.control(id)) {
            Ok(Ok(Control {
                value: Value::Integer(value),
                ..
            })) => Some(value),
            Ok(Ok(Control {
                value: Value::Boolean(value),
                ..
            })) => Some(i64::from(value)),
            _ => None,
        }
    }

    fn has_control(device: &Device, cid: Cid) -> bool {
        read_control(device, cid.id).is_some()
    }

    /// An error naming the control when the device lacks it.
    fn require_control(
        device: &Device,
        path: &str,
        cid: Cid,
        key: &str,
    ) -> Result<(), CaptureError> {
        if has_control(device, cid) {
            Ok(())
        } else {
            Err(CaptureError::Device {
                device: path.to_owned(),
                message: format!(
                    "the device has no {} control (`{}` in v4l2-ctl --list-ctrls), needed for {key}=",
                    cid.macro_name, cid.ctl_name
                ),
            })
        }
    }

    /// Sets one integer control, naming it and its range when the value is refused.
    fn set_control(
        device: &Device,
        path: &str,
        spec: &str,
        described: &[Description],
        cid: Cid,
        value: i64,
        asked: &str,
    ) -> Result<(), CaptureError> {
        let range = described
            .iter()
            .find(|description| description.id == cid.id)
            .map(|description| (description.minimum, description.maximum));
        if let Some((minimum, maximum)) = range
            && !(minimum..=maximum).contains(&value)
        {
            return Err(out_of_range(
                spec,
                cid,
                asked,
                value,
                Some((minimum, maximum)),
            ));
        }
        let control = Control {
            id: cid.id,
            value: Value::Integer(value),
        };
        match contain(|| device.set_control(control)) {
            Ok(Ok(())) => Ok(()),
            Ok(Err(err)) if err.raw_os_error() == Some(ERANGE) => {
                Err(out_of_range(spec, cid, asked, value, range))
            }
            Ok(Err(err)) => Err(device_error(
                path,
                &format!("setting {} ({asked})", cid.macro_name),
                &err,
            )),
            Err(panic) => Err(panic_error(
                path,
                &format!("setting {}", cid.macro_name),
                &panic,
            )),
        }
    }

    fn out_of_range(
        spec: &str,
        cid: Cid,
        asked: &str,
        value: i64,
        range: Option<(i64, i64)>,
    ) -> CaptureError {
        let range = match range {
            Some((minimum, maximum)) if cid.id == EXPOSURE_ABSOLUTE.id => format!(
                " (exposure {}..={} µs)",
                minimum as f64 * EXPOSURE_UNIT_US,
                maximum as f64 * EXPOSURE_UNIT_US
            ),
            Some((minimum, maximum)) => format!(" ({minimum}..={maximum})"),
            None => String::new(),
        };
        CaptureError::Spec {
            spec: spec.to_owned(),
            message: format!(
                "{asked}: {} value {value} is out of the device's range{range}",
                cid.macro_name
            ),
        }
    }

    impl FrameSource for V4lSource {
        fn info(&self) -> &SourceInfo {
            &self.info
        }

        fn grab(&mut self) -> Result<Frame, CaptureError> {
            let path = self.path.clone();
            let stream = self.stream.as_mut().ok_or_else(|| CaptureError::Device {
                device: path.clone(),
                message: "the stream is closed".to_owned(),
            })?;
            let (decoder, format) = (self.decoder, self.format);
            if self.idle.is_stale_at(Instant::now()) {
                // STREAMOFF discards the frames the queued buffers took during the pause; the
                // next `next` queues them all again and streams on.
                call(&path, "restarting the stream after a pause", || {
                    stream.stop()
                })?;
            }
            for _ in 0..=CORRUPT_FRAMES_SKIPPED {
                let outcome = contain(|| {
                    stream.next().map(|(buffer, meta)| {
                        let used = match meta.bytesused as usize {
                            0 => buffer.len(),
                            used => used.min(buffer.len()),
                        };
                        let frame = pixel_format::decode(
                            decoder,
                            &buffer[..used],
                            format.width,
                            format.height,
                            format.stride as usize,
                        );
                        (frame, *meta)
                    })
                });
                let (frame, meta) = match outcome {
                    Ok(Ok(decoded)) => decoded,
                    Ok(Err(err)) if err.kind() == io::ErrorKind::TimedOut => {
                        return Err(CaptureError::Device {
                            device: path,
                            message: format!(
                                "no frame within {} s (is the camera triggered externally?)",
                                FRAME_TIMEOUT.as_secs()
                            ),
                        });
                    }
                    Ok(Err(err)) => return Err(device_error(&path, "capturing", &err)),
                    Err(panic) => return Err(panic_error(&path, "capturing", &panic)),
                };
                if meta.flags.contains(BufferFlags::ERROR) {
                    continue;
                }
                let mut frame = frame.map_err(|err| CaptureError::Device {
                    device: path.clone(),
                    message: format!("frame {}: {err}", meta.sequence),
                })?;
                frame.sequence = Some(u64::from(meta.sequence));
                frame.timestamp = driver_timestamp(meta.timestamp);
                self.idle.frame_returned_at(Instant::now());
                return Ok(frame);
            }
            Err(CaptureError::Device {
                device: path,
                message: format!(
                    "the driver marked {} frames in a row as corrupt",
                    CORRUPT_FRAMES_SKIPPED + 1
                ),
            })
        }
    }

    /// The driver's timestamp (its clock, usually monotonic since boot); `None` when it gave
    /// none (zero) or a negative one.
    fn driver_timestamp(timestamp: v4l::Timestamp) -> Option<Duration> {
        let seconds = u64::try_from(timestamp.sec).ok()?;
        let micros = u32::try_from(timestamp.usec)
            .ok()
            .filter(|us| *us < 1_000_000)?;
        let duration = Duration::new(seconds, micros * 1000);
        (!duration.is_zero()).then_some(duration)
    }

    impl Drop for V4lSource {
        fn drop(&mut self) {
            // v4l panics when a stream cannot be stopped (other than on ENODEV) and when a
            // handle cannot be closed; the frames are with the caller already.
            if let Some(stream) = self.stream.take() {
                let _ = contain(move || drop(stream));
            }
            if let Some(device) = self.device.take() {
                let _ = contain(move || drop(device));
            }
        }
    }

    /// The V4L2 capture devices with the formats they offer and, per format, their sizes.
    ///
    /// # Errors
    ///
    /// Never for a device that cannot be opened or read (it is left out: a busy or metadata
    /// node is no camera to list); the result is empty when there is none.
    pub(crate) fn list() -> Result<Vec<CameraEntry>, CaptureError> {
        let mut nodes: Vec<String> = contain(v4l::context::enum_devices)
            .unwrap_or_default()
            .iter()
            .map(|node| node.path().display().to_string())
            .collect();
        nodes.sort_by_key(|path| {
            let digits: String = path.chars().filter(char::is_ascii_digit).collect();
            (digits.parse::<u64>().unwrap_or(u64::MAX), path.clone())
        });
        Ok(nodes
            .iter()
            .filter_map(|path| describe(path).ok())
            .collect())
    }

    /// One device as `list` shows it; an error for a node that is no capture camera.
    fn describe(path: &str) -> Result<CameraEntry, CaptureError> {
        let (device, card) = open_capture_device(path)?;
        let descriptions = call(path, "listing its formats", || device.enum_formats())?;
        if descriptions.is_empty() {
            return Err(CaptureError::NoCameraAt {
                device: path.to_owned(),
            });
        }
        let formats = descriptions
            .iter()
            .map(|description| {
                let sizes = frame_sizes(&device, path, description.fourcc);
                let decoded = if DECODED.contains(&&description.fourcc.repr) {
                    ""
                } else {
                    " (not decoded)"
                };
                format!("{}{decoded} {sizes}", fourcc_text(&description.fourcc.repr))
            })
            .collect();
        let _ = contain(move || drop(device));
        Ok(CameraEntry {
            backend: "v4l",
            source: format!("v4l:{path}"),
            name: card,
            formats,
        })
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        fn options(text: &str) -> Vec<SpecOption> {
            match SourceSpec::parse(&format!("v4l:/dev/video0,{text}")) {
                Ok(SourceSpec::V4l { options, .. }) => options,
                other => panic!("{other:?}"),
            }
        }

        #[test]
        fn settings_parse_every_key() {
            let settings = parse_settings(
                "s",
                &options("format=y16,size=1280x1024,exposure=2000,gain=-3,bits=12,layout=grey"),
            )
            .unwrap();
            assert_eq!(
                settings,
                Settings {
                    format: Some(FourCC::new(b"Y16 ")),
                    size: Some((1280, 1024)),
                    exposure_us: Some(2000.0),
                    gain: Some(-3),
                    bits: Some(12),
                    layout: Some(PixelLayout::Grey),
                }
            );
        }

        #[test]
        fn bad_settings_name_the_key_and_the_allowed_values() {
            for (text, needle) in [
                (
                    "format=MJPG",
                    "format `MJPG` is not one of GREY, Y16, YUYV, RGB3",
                ),
                ("size=1280", "size `1280` is not WIDTHxHEIGHT"),
                ("size=0x10", "both in 1..=65535"),
                ("exposure=-5", "exposure `-5` is not a time in microseconds"),
                ("exposure=nan", "in (0, 1e9]"),
                ("gain=1.5", "gain `1.5` is not a whole number"),
                ("bits=17", "bits `17` is not a bit depth in 1..=16"),
                ("layout=bgr", "layout `bgr` is not rgb or grey"),
                ("fps=30", "unknown setting `fps`; the keys are format, size"),
            ] {
                let err = parse_settings("v4l:/dev/video0,x", &options(text)).unwrap_err();
                let message = err.to_string();
                assert!(
                    message.starts_with("source `v4l:/dev/video0,x`: "),
                    "{message}"
                );
                assert!(message.contains(needle), "{text}: {message}");
            }
        }

        #[test]
        fn bits_and_layout_apply_only_to_their_format() {
            let y16 = FourCC::new(b"Y16 ");
            let yuyv = FourCC::new(b"YUYV");
            let bits = Settings {
                bits: Some(10),
                ..Settings::default()
            };
            assert_eq!(
                decoder("s", y16, &bits).unwrap(),
                PixelFormat::Y16 { bits: 10 }
            );
            let err = decoder("s", yuyv, &bits).unwrap_err().to_string();
            assert!(
                err.contains("bits applies to format=Y16, not YUYV"),
                "{err}"
            );
            let layout = Settings {
                layout: Some(PixelLayout::Grey),
                ..Settings::default()
            };
            assert_eq!(
                decoder("s", yuyv, &layout).unwrap(),
                PixelFormat::Yuyv {
                    layout: PixelLayout::Grey
                }
            );
            assert!(decoder("s", y16, &layout).is_err());
            let defaults = Settings::default();
            assert_eq!(
                decoder("s", y16, &defaults).unwrap(),
                PixelFormat::Y16 { bits: 16 }
            );
            let mjpg = decoder("s", FourCC::new(b"MJPG"), &defaults)
                .unwrap_err()
                .to_string();
            assert_eq!(
                mjpg,
                "pixel format MJPG is not supported; the v4l backend decodes GREY, Y16, YUYV and RGB3"
            );
        }

        #[test]
        fn errno_maps_to_no_camera_busy_and_disconnected() {
            let path = "/dev/video9";
            let error = |code| device_error(path, "capturing", &io::Error::from_raw_os_error(code));
            assert_eq!(
                error(ENOENT).to_string(),
                "/dev/video9: no camera at this path (`laserprof-capture list` shows the cameras)"
            );
            assert!(matches!(error(EBUSY), CaptureError::Busy { device } if device == path));
            assert!(
                matches!(error(ENODEV), CaptureError::Disconnected { device } if device == path)
            );
            assert!(matches!(error(EIO), CaptureError::Disconnected { .. }));
            assert!(error(EACCES).to_string().contains("permission denied"));
            assert_eq!(
                error(ENOTTY).to_string(),
                "/dev/video9: capturing: not a V4L2 device"
            );
        }

        #[test]
        fn driver_timestamps_keep_microseconds_and_drop_zero() {
            assert_eq!(
                driver_timestamp(v4l::Timestamp::new(12, 345_678)),
                Some(Duration::new(12, 345_678_000))
            );
            assert_eq!(driver_timestamp(v4l::Timestamp::new(0, 0)), None);
            assert_eq!(driver_timestamp(v4l::Timestamp::new(-1, 0)), None);
        }

        #[test]
        fn a_missing_device_is_no_camera_naming_its_path() {
            let dir = tempfile::tempdir().unwrap();
            let missing = dir.path().join("video77");
            let err = open(&missing, &[]).err().unwrap();
            assert!(
                matches!(&err, CaptureError::NoCameraAt { device } if *device == missing.display().to_string()),
                "{err:?}"
            );
            assert!(err.to_string().starts_with(&missing.display().to_string()));
        }

        #[test]
        fn a_file_that_is_no_video_device_says_so() {
            let dir = tempfile::tempdir().unwrap();
            let file = dir.path().join("video0");
            std::fs::write(&file, b"not a device").unwrap();
            let err = open(&file, &[]).err().unwrap().to_string();
            assert_eq!(
                err,
                format!(
                    "{}: querying its capabilities: not a V4L2 device",
                    file.display()
                )
            );
        }

        #[test]
        fn a_bad_setting_fails_before_the_device_is_opened() {
            // The device does not exist, but the setting is checked first.
            let err = open(Path::new("/nonexistent/video0"), &options("fps=30"))
                .err()
                .unwrap()
                .to_string();
            assert!(err.contains("unknown setting `fps`"), "{err}");
        }

        #[test]
        fn list_on_a_machine_without_cameras_is_empty_not_an_error() {
            if !crate::panic_boundary::machine_has_video_node() {
                assert_eq!(list().unwrap(), Vec::new());
            }
        }
    }
}
