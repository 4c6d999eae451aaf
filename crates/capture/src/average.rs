//! The mean of N frames, as a 16-bit PNG with its metadata.
//!
//! # Scale
//!
//! The mean is kept on the 16-bit scale: an 8-bit sample `x` counts as `257 x` (so 255 maps to
//! 65535 and an 8-bit value is the PNG value / 257, the same mapping as the `image` crate's
//! 8-to-16-bit conversion); a 16-bit sample counts as itself. The PNG holds the mean rounded to
//! the nearest integer, so averaging 8-bit frames keeps the fractional DN that averaging wins.

use std::time::{Duration, SystemTime, UNIX_EPOCH};

use serde::Serialize;

use crate::{CaptureError, Frame, PixelLayout, Samples, SourceInfo};

/// Accumulates frames of one size and layout.
#[derive(Debug, Clone)]
pub struct FrameAverager {
    width: u32,
    height: u32,
    layout: PixelLayout,
    bits: u8,
    sum: Vec<f64>,
    clipped: Vec<bool>,
    sequences: Vec<Option<u64>>,
    timestamps: Vec<Option<Duration>>,
}

/// The mean of N frames on the 16-bit scale (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct AveragedFrame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Grey or RGB.
    pub layout: PixelLayout,
    /// Bits per sample of the frames averaged (8 or 16).
    pub input_bits: u8,
    /// The mean of every sample, 0 ..= 65535.
    pub mean: Vec<f64>,
    /// Samples at full scale in at least one frame (clipped: the mean there is a lower bound).
    pub clipped: Vec<bool>,
    /// Each frame's driver sequence number, when known.
    pub sequences: Vec<Option<u64>>,
    /// Each frame's driver timestamp, when known.
    pub timestamps: Vec<Option<Duration>>,
}

impl FrameAverager {
    /// An empty accumulator for frames like `first` (which is not added).
    pub fn like(first: &Frame) -> Self {
        let len = first.samples.len();
        Self {
            width: first.width,
            height: first.height,
            layout: first.layout,
            bits: first.samples.bits(),
            sum: vec![0.0; len],
            clipped: vec![false; len],
            sequences: Vec::new(),
            timestamps: Vec::new(),
        }
    }

    /// Frames added so far.
    pub fn count(&self) -> usize {
        self.sequences.len()
    }

    /// Adds a frame.
    ///
    /// # Errors
    ///
    /// [`CaptureError::Device`] when the frame's size, layout or depth differ from the first
    /// frame's, or its sample count does not match its size.
    pub fn add(&mut self, frame: &Frame, device: &str) -> Result<(), CaptureError> {
        let same = (
            frame.width,
            frame.height,
            frame.layout,
            frame.samples.bits(),
        ) == (self.width, self.height, self.layout, self.bits);
        if !same || !frame.is_consistent() {
            return Err(CaptureError::Device {
                device: device.to_owned(),
                message: format!(
                    "frame {} is {}x{} {:?} {}-bit ({} samples) where the first was {}x{} {:?} {}-bit",
                    self.count() + 1,
                    frame.width,
                    frame.height,
                    frame.layout,
                    frame.samples.bits(),
                    frame.samples.len(),
                    self.width,
                    self.height,
                    self.layout,
                    self.bits
                ),
            });
        }
        match &frame.samples {
            Samples::U8(values) => accumulate(&mut self.sum, &mut self.clipped, values, 257.0),
            Samples::U16(values) => accumulate(&mut self.sum, &mut self.clipped, values, 1.0),
        }
        self.sequences.push(frame.sequence);
        self.timestamps.push(frame.timestamp);
        Ok(())
    }

    /// The mean of the frames added.
    ///
    /// # Errors
    ///
    /// [`CaptureError::Device`] when no frame was added.
    pub fn finish(self, device: &str) -> Result<AveragedFrame, CaptureError> {
        let n = self.count();
        if n == 0 {
            return Err(CaptureError::Device {
                device: device.to_owned(),
                message: "no frame to average".to_owned(),
            });
        }
        let scale = 1.0 / n as f64;
        Ok(AveragedFrame {
            width: self.width,
            height: self.height,
            layout: self.layout,
            input_bits: self.bits,
            mean: self.sum.into_iter().map(|s| s * scale).collect(),
            clipped: self.clipped,
            sequences: self.sequences,
            timestamps: self.timestamps,
        })
    }
}

fn accumulate<T: Copy + Into<f64> + PartialEq + Bounded>(
    sum: &mut [f64],
    clipped: &mut [bool],
    values: &[T],
    scale: f64,
) {
    for ((s, c), &v) in sum.iter_mut().zip(clipped.iter_mut()).zip(values) {
        *s += v.into() * scale;
        *c |= v == T::MAX;
    }
}

/// The full-scale value of a sample type.
trait Bounded {
    const MAX: Self;
}
impl Bounded for u8 {
    const MAX: Self = u8::MAX;
}
impl Bounded for u16 {
    const MAX: Self = u16::MAX;
}

/// Grabs `frames` frames from `source` and averages them.
///
/// # Errors
///
/// The source's error on any grab (nothing is averaged then), or frames that change size.
pub fn grab_average(
    source: &mut dyn crate::FrameSource,
    frames: usize,
) -> Result<AveragedFrame, CaptureError> {
    let device = source.info().device.clone();
    let first = source.grab()?;
    let mut averager = FrameAverager::like(&first);
    averager.add(&first, &device)?;
    for _ in 1..frames {
        averager.add(&source.grab()?, &device)?;
    }
    averager.finish(&device)
}

impl AveragedFrame {
    /// The mean of one channel along row `row` (grey: the grey value; RGB: `channel` 0, 1, 2
    /// for red, green, blue), and which of its samples were clipped; `None` past the image.
    pub fn row(&self, row: u32, channel: usize) -> Option<(Vec<f64>, Vec<bool>)> {
        let channels = self.layout.channels();
        if row >= self.height || channel >= channels {
            return None;
        }
        let start = row as usize * self.width as usize * channels;
        let end = start + self.width as usize * channels;
        let pick = |values: &[f64]| {
            values
                .iter()
                .skip(channel)
                .step_by(channels)
                .copied()
                .collect()
        };
        let clipped = self.clipped[start..end]
            .iter()
            .skip(channel)
            .step_by(channels)
            .copied()
            .collect();
        Some((pick(&self.mean[start..end]), clipped))
    }

    /// The mean rounded to 16-bit samples.
    pub fn samples_u16(&self) -> Vec<u16> {
        self.mean
            .iter()
            .map(|&m| m.round().clamp(0.0, 65535.0) as u16)
            .collect()
    }

    /// The 16-bit PNG of the mean, with every field of `metadata` in a text chunk.
    ///
    /// # Errors
    ///
    /// [`CaptureError::Image`] (naming `name`) when the encoder fails.
    pub fn to_png(
        &self,
        metadata: &CaptureMetadata,
        name: &std::path::Path,
    ) -> Result<Vec<u8>, CaptureError> {
        let fail = |e: png::EncodingError| CaptureError::Image {
            path: name.to_path_buf(),
            message: format!("cannot encode the PNG: {e}"),
        };
        let mut bytes = Vec::new();
        {
            let mut encoder = png::Encoder::new(&mut bytes, self.width, self.height);
            encoder.set_color(match self.layout {
                PixelLayout::Grey => png::ColorType::Grayscale,
                PixelLayout::Rgb => png::ColorType::Rgb,
            });
            encoder.set_depth(png::BitDepth::Sixteen);
            encoder
                .add_text_chunk("Software".to_owned(), metadata.software.clone())
                .map_err(fail)?;
            for (key, value) in metadata.text_fields() {
                encoder.add_itxt_chunk(key, value).map_err(fail)?;
            }
            let mut writer = encoder.write_header().map_err(fail)?;
            let data: Vec<u8> = self
                .samples_u16()
                .iter()
                .flat_map(|v| v.to_be_bytes())
                .collect();
            writer.write_image_data(&data).map_err(fail)?;
            writer.finish().map_err(fail)?;
        }
        Ok(bytes)
    }
}

/// What is recorded with a saved frame: in the PNG's text chunks (one per field) and in the
/// JSON sidecar (`<frame>.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CaptureMetadata {
    /// `laserprof/capture-frame`.
    pub format: &'static str,
    /// Version of this layout (1).
    pub version: u32,
    /// The source text (`sim:seed=3`, `v4l:/dev/video0,format=GREY`).
    pub source: String,
    /// The device.
    pub device: String,
    /// The device's pixel format (`GREY`, `Y16`, `RGB3` ...).
    pub pixel_format: String,
    /// Frame width in pixels.
    pub width: u32,
    /// Frame height in pixels.
    pub height: u32,
    /// Bits per sample of the frames averaged.
    pub input_bits: u8,
    /// How the PNG's 16-bit values relate to the device's samples.
    pub scale: String,
    /// Exposure in microseconds, when the device reports it.
    pub exposure_us: Option<f64>,
    /// Gain in the device's units, when the device reports it.
    pub gain: Option<f64>,
    /// Frames averaged.
    pub frames: usize,
    /// Each frame's driver sequence number (null when the driver gives none).
    pub sequences: Vec<Option<u64>>,
    /// Each frame's driver timestamp in seconds on the driver's clock (null when none).
    pub timestamps_s: Vec<Option<f64>>,
    /// When the capture finished, seconds since the Unix epoch, on this computer's clock.
    pub saved_unix_s: f64,
    /// `laserprof-capture <version>`.
    pub software: String,
}

impl CaptureMetadata {
    /// The metadata of `frame`, averaged from `info`'s source.
    pub fn new(info: &SourceInfo, frame: &AveragedFrame) -> Self {
        let scale = if frame.input_bits == 8 {
            "png = round(mean of 8-bit samples x 257); 8-bit value = png / 257"
        } else {
            "png = round(mean of 16-bit samples)"
        };
        Self {
            format: "laserprof/capture-frame",
            version: 1,
            source: info.source.clone(),
            device: info.device.clone(),
            pixel_format: info.format.clone(),
            width: frame.width,
            height: frame.height,
            input_bits: frame.input_bits,
            scale: scale.to_owned(),
            exposure_us: info.exposure_us,
            gain: info.gain,
            frames: frame.sequences.len(),
            sequences: frame.sequences.clone(),
            timestamps_s: frame
                .timestamps
                .iter()
                .map(|t| t.map(|t| t.as_secs_f64()))
                .collect(),
            saved_unix_s: SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0.0, |t| t.as_secs_f64()),
            software: format!("laserprof-capture {}", env!("CARGO_PKG_VERSION")),
        }
    }

    /// Every field as a (keyword, text) pair for the PNG's text chunks: the JSON value of each
    /// field of the sidecar, under the same name.
    pub fn text_fields(&self) -> Vec<(String, String)> {
        match serde_json::to_value(self) {
            Ok(serde_json::Value::Object(fields)) => fields
                .into_iter()
                .map(|(key, value)| {
                    let text = match value {
                        serde_json::Value::String(s) => s,
                        other => other.to_string(),
                    };
                    (key, text)
                })
                .collect(),
            _ => Vec::new(),
        }
    }

    /// The JSON sidecar, pretty-printed with a final newline.
    pub fn to_json(&self) -> String {
        let mut text = serde_json::to_string_pretty(self).unwrap_or_default();
        text.push('\n');
        text
    }
}

/// Writes the PNG of `frame` at `path` and its JSON sidecar beside it (`path` with extension
/// `json`), each atomically (laserprof-cli's output files: a temporary file, then a rename), the
/// sidecar first so that a PNG never exists without its metadata.
///
/// # Errors
///
/// [`CaptureError::Io`] naming the file that cannot be written; the encoder's error.
pub fn save_frame(
    path: &std::path::Path,
    frame: &AveragedFrame,
    metadata: &CaptureMetadata,
) -> Result<(), CaptureError> {
    let png = frame.to_png(metadata, path)?;
    let sidecar = path.with_extension("json");
    let io = |path: &std::path::Path| {
        let path = path.to_path_buf();
        move |source| CaptureError::Io { path, source }
    };
    laserprof_cli::write_atomic(&sidecar, metadata.to_json().as_bytes()).map_err(io(&sidecar))?;
    laserprof_cli::write_atomic(path, &png).map_err(io(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grey(values: Vec<u8>) -> Frame {
        Frame {
            width: values.len() as u32,
            height: 1,
            layout: PixelLayout::Grey,
            samples: Samples::U8(values),
            sequence: Some(4),
            timestamp: Some(Duration::from_millis(1500)),
        }
    }

    #[test]
    fn the_mean_of_8_bit_frames_is_kept_on_the_16_bit_scale() {
        let mut averager = FrameAverager::like(&grey(vec![0; 3]));
        averager.add(&grey(vec![10, 255, 0]), "d").unwrap();
        averager.add(&grey(vec![11, 200, 1]), "d").unwrap();
        let mean = averager.finish("d").unwrap();
        assert_eq!(mean.mean, [10.5 * 257.0, 227.5 * 257.0, 0.5 * 257.0]);
        assert_eq!(mean.clipped, [false, true, false]);
        assert_eq!(mean.samples_u16()[0], 2699); // 10.5 DN survives: 2698.5 rounds up
    }

    #[test]
    fn a_frame_of_another_size_is_refused() {
        let mut averager = FrameAverager::like(&grey(vec![0; 3]));
        let err = averager
            .add(&grey(vec![0; 4]), "cam")
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("cam: frame 1 is 4x1"), "{err}");
        assert!(
            FrameAverager::like(&grey(vec![0; 3]))
                .finish("cam")
                .is_err()
        );
    }

    #[test]
    fn the_png_reads_back_with_its_values_and_metadata() {
        let dir = tempfile::tempdir().unwrap();
        let mut averager = FrameAverager::like(&grey(vec![0; 3]));
        averager.add(&grey(vec![1, 2, 255]), "d").unwrap();
        let mean = averager.finish("d").unwrap();
        let info = SourceInfo {
            source: "sim".into(),
            device: "simulated camera".into(),
            format: "GREY".into(),
            width: 3,
            height: 1,
            exposure_us: Some(2000.0),
            gain: None,
        };
        let metadata = CaptureMetadata::new(&info, &mean);
        let path = dir.path().join("frame.png");
        save_frame(&path, &mean, &metadata).unwrap();

        let decoder =
            png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
        let mut reader = decoder.read_info().unwrap();
        let text: Vec<(String, String)> = reader
            .info()
            .utf8_text
            .iter()
            .map(|chunk| (chunk.keyword.clone(), chunk.get_text().unwrap()))
            .collect();
        let field = |key: &str| text.iter().find(|(k, _)| k == key).map(|(_, v)| v.clone());
        assert_eq!(field("device").as_deref(), Some("simulated camera"));
        assert_eq!(field("exposure_us").as_deref(), Some("2000.0"));
        assert_eq!(field("timestamps_s").as_deref(), Some("[1.5]"));
        let mut data = vec![0; reader.output_buffer_size().unwrap()];
        reader.next_frame(&mut data).unwrap();
        let values: Vec<u16> = data
            .chunks(2)
            .map(|b| u16::from_be_bytes([b[0], b[1]]))
            .collect();
        assert_eq!(values, [257, 514, 65535]);

        let sidecar: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("frame.json")).unwrap())
                .unwrap();
        assert_eq!(sidecar["format"], "laserprof/capture-frame");
        assert_eq!(sidecar["frames"], 1);
        assert_eq!(sidecar["sequences"][0], 4);
        assert_eq!(sidecar["pixel_format"], "GREY");
    }
}
