//! The one error type of laserprof-capture.

use std::path::PathBuf;

/// Everything that can go wrong while opening a source or grabbing a frame.
///
/// Every backend turns its failures (including a panic inside a camera library) into one of
/// these; no source panics.
#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    /// No camera is connected (or none the backend can see).
    #[error("no camera found")]
    NoCamera,
    /// No camera at the device path a source names (`v4l:/dev/video7` without that node).
    #[error("{device}: no camera at this path (`laserprof-capture list` shows the cameras)")]
    NoCameraAt {
        /// The device path.
        device: String,
    },
    /// The device delivers a pixel format this backend cannot decode.
    #[error("pixel format {format} is not supported{hint}", hint = hint_suffix(hint))]
    UnsupportedFormat {
        /// The device's format, as its four-character code (`MJPG`, `Y10B`).
        format: String,
        /// What to do instead (`use --source v4l:/dev/video0,format=GREY`); empty when none.
        hint: String,
    },
    /// Another program holds the device.
    #[error("{device}: the device is busy (another program is using it)")]
    Busy {
        /// The device.
        device: String,
    },
    /// The device went away (unplugged, powered off) while it was open.
    #[error("{device}: the device was disconnected")]
    Disconnected {
        /// The device.
        device: String,
    },
    /// Any other failure the device or its driver reports.
    #[error("{device}: {message}")]
    Device {
        /// The device.
        device: String,
        /// The driver's or backend's message.
        message: String,
    },
    /// The source needs a backend this build does not contain.
    #[error(
        "this build has no {backend} backend: rebuild with --features laserprof-capture/{feature}"
    )]
    BackendNotBuilt {
        /// The backend named in the source (`v4l`, `kamera`).
        backend: &'static str,
        /// The Cargo feature that builds it.
        feature: &'static str,
    },
    /// A `--source` text that does not parse, or a key out of its range.
    #[error("source `{spec}`: {message}")]
    Spec {
        /// The source text as given.
        spec: String,
        /// What is wrong, with the allowed values.
        message: String,
    },
    /// A replay folder has no image left.
    #[error("{}: end of the replay folder after {count} image(s)", dir.display())]
    EndOfReplay {
        /// The folder.
        dir: PathBuf,
        /// How many images it gave.
        count: usize,
    },
    /// An image file that cannot be decoded, or a frame that cannot be rendered or averaged.
    #[error("{}: {message}", path.display())]
    Image {
        /// The file (or the source text for a rendered frame).
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A plan or session file that cannot be used.
    #[error("{}: {message}", path.display())]
    Session {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A jig position whose frames kept being refused.
    #[error(
        "position {index}: {reason} ({attempts} attempt(s)); the frames already saved are kept, run again to resume"
    )]
    Refused {
        /// Row of the plan.
        index: usize,
        /// Attempts made.
        attempts: usize,
        /// Why the last frame was refused.
        reason: String,
    },
    /// A file or folder could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
}

fn hint_suffix(hint: &str) -> String {
    if hint.is_empty() {
        String::new()
    } else {
        format!("; {hint}")
    }
}
