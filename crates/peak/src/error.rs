//! The crate's one error type.

use std::path::PathBuf;

/// Everything that can go wrong in laserprof-peak. Every variant that concerns a file names it.
#[derive(Debug, thiserror::Error)]
pub enum PeakError {
    /// A sample of a 1-D profile is NaN or infinite.
    #[error("sample {index} is not a finite number ({value})")]
    NonFinite {
        /// Index of the offending sample.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// An option is out of its domain (for example a band wider than any image).
    #[error("invalid option: {0}")]
    InvalidOption(String),
    /// The file cannot be opened or read.
    #[error("{path}: cannot read: {source}", path = path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The file exists but holds no bytes.
    #[error("{path}: file is empty", path = path.display())]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The file is not an image in a format this crate reads.
    #[error("{path}: unsupported format: {detail}", path = path.display())]
    UnsupportedFormat {
        /// The file.
        path: PathBuf,
        /// What was found instead.
        detail: String,
    },
    /// The file claims to be an image but cannot be decoded (corrupt or truncated).
    #[error("{path}: cannot decode image: {detail}", path = path.display())]
    Decode {
        /// The file.
        path: PathBuf,
        /// The decoder's message.
        detail: String,
    },
    /// A requested row is outside the image.
    #[error("{path}: row {row} is out of range: the image has rows 0..{height}", path = path.display())]
    RowOutOfRange {
        /// The file.
        path: PathBuf,
        /// The requested row.
        row: usize,
        /// The image height.
        height: usize,
    },
    /// A requested channel does not exist in the image.
    #[error("{path}: channel {channel} does not exist: the image has {channels} channel(s)", path = path.display())]
    ChannelMissing {
        /// The file.
        path: PathBuf,
        /// The requested channel, as written on the command line.
        channel: String,
        /// How many channels the image has.
        channels: usize,
    },
    /// An image's background frame cannot be named (its name does not fit the pattern).
    #[error("{path}: no background frame: {detail}", path = path.display())]
    BackgroundName {
        /// The laser image.
        path: PathBuf,
        /// Why the pattern does not apply to its name.
        detail: String,
    },
    /// An image's background frame cannot be read (the message names the frame's file).
    #[error("{path}: background frame: {detail}", path = path.display())]
    Background {
        /// The laser image.
        path: PathBuf,
        /// The reader's error, naming the frame.
        detail: String,
    },
    /// An image's background frame is not of the same size, bit depth and channels.
    #[error("{path}: background frame {background} does not match: {detail}",
            path = path.display(), background = background.display())]
    BackgroundMismatch {
        /// The laser image.
        path: PathBuf,
        /// The background frame.
        background: PathBuf,
        /// What differs.
        detail: String,
    },
    /// The worker thread pool could not be started.
    #[error("cannot start {jobs} worker thread(s): {detail}")]
    ThreadPool {
        /// Requested thread count.
        jobs: usize,
        /// The reason.
        detail: String,
    },
}
