//! One captured image and what is known of the source that took it.

use std::time::Duration;

/// How the samples of a pixel are laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelLayout {
    /// One sample per pixel.
    Grey,
    /// Three samples per pixel, red, green, blue.
    Rgb,
}

impl PixelLayout {
    /// Samples per pixel.
    pub fn channels(self) -> usize {
        match self {
            Self::Grey => 1,
            Self::Rgb => 3,
        }
    }
}

/// The samples of a frame, row by row, pixel by pixel, channel by channel.
#[derive(Debug, Clone, PartialEq)]
pub enum Samples {
    /// 8-bit samples, full scale 255.
    U8(Vec<u8>),
    /// 16-bit samples, full scale 65535 (a 10- or 12-bit sensor's values shifted to the top bits,
    /// as V4L2's Y16 delivers them).
    U16(Vec<u16>),
}

impl Samples {
    /// Number of samples.
    pub fn len(&self) -> usize {
        match self {
            Self::U8(values) => values.len(),
            Self::U16(values) => values.len(),
        }
    }

    /// True when there is no sample.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The largest value a sample can take (255 or 65535).
    pub fn full_scale(&self) -> u16 {
        match self {
            Self::U8(_) => u16::from(u8::MAX),
            Self::U16(_) => u16::MAX,
        }
    }

    /// Bits per sample (8 or 16).
    pub fn bits(&self) -> u8 {
        match self {
            Self::U8(_) => 8,
            Self::U16(_) => 16,
        }
    }
}

/// One image from a [`crate::FrameSource`].
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Grey or RGB.
    pub layout: PixelLayout,
    /// `width * height * layout.channels()` samples.
    pub samples: Samples,
    /// The driver's frame sequence number, when the backend keeps it.
    pub sequence: Option<u64>,
    /// The driver's capture time (on the driver's clock, usually monotonic since boot), when
    /// the backend keeps it.
    pub timestamp: Option<Duration>,
}

impl Frame {
    /// Number of samples a frame of this size and layout holds.
    pub fn expected_len(width: u32, height: u32, layout: PixelLayout) -> usize {
        width as usize * height as usize * layout.channels()
    }

    /// True when the sample count matches the size and layout.
    pub fn is_consistent(&self) -> bool {
        self.samples.len() == Self::expected_len(self.width, self.height, self.layout)
    }
}

/// What a source is and how it is set up, recorded with every saved frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SourceInfo {
    /// The source text it was opened from (`sim:distance=30`, `v4l:/dev/video0`).
    pub source: String,
    /// The device (`/dev/video0`, a camera's name, a replay folder, `simulated`).
    pub device: String,
    /// The pixel format (`GREY`, `Y16`, `YUYV`, `RGB3`, `PNG` ...).
    pub format: String,
    /// Frame width in pixels.
    pub width: u32,
    /// Frame height in pixels.
    pub height: u32,
    /// Exposure time in microseconds, when known.
    pub exposure_us: Option<f64>,
    /// Gain in the device's own units, when known.
    pub gain: Option<f64>,
}
