//! The rendered image: linear RGB samples in DN of a full scale.

use super::check_positive;
use crate::SimError;

/// Largest width or height [`render_stripe`](super::render_stripe) accepts (the 16-bit PNG and EXR limits are far
/// beyond; this keeps a typo from allocating gigabytes).
pub const MAX_SIDE_PX: usize = 16_384;

/// A linear RGB image in DN of `full_scale`, `f64` per channel, row-major, channels interleaved
/// (red, green, blue).
#[derive(Debug, Clone, PartialEq)]
pub struct RgbRaster {
    width: usize,
    height: usize,
    full_scale: f64,
    data: Vec<f64>,
}

impl RgbRaster {
    /// A raster of `width x height` pixels, all channels at `value`.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] when a side is 0 or above [`MAX_SIDE_PX`], or `full_scale`
    /// is not positive and finite.
    pub fn filled(
        width: usize,
        height: usize,
        full_scale: f64,
        value: f64,
    ) -> Result<Self, SimError> {
        check_size(width, height)?;
        check_positive("full_scale", full_scale)?;
        Ok(Self {
            width,
            height,
            full_scale,
            data: vec![value; width * height * 3],
        })
    }

    /// Columns.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The value the encoders map to the format's maximum (DN).
    pub fn full_scale(&self) -> f64 {
        self.full_scale
    }

    /// All samples, row-major, `[r, g, b]` per pixel.
    pub fn as_slice(&self) -> &[f64] {
        &self.data
    }

    /// All samples, mutable (for callers that draw more on a rendered stripe).
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        &mut self.data
    }

    /// The `[r, g, b]` of pixel `(u, v)`, or `None` outside the image.
    pub fn pixel(&self, u: usize, v: usize) -> Option<[f64; 3]> {
        if u >= self.width || v >= self.height {
            return None;
        }
        let i = (v * self.width + u) * 3;
        Some([self.data[i], self.data[i + 1], self.data[i + 2]])
    }

    /// One channel (0 red, 1 green, 2 blue) of row `v`; empty when `v` or `channel` is out of
    /// range.
    pub fn channel_row(&self, channel: usize, v: usize) -> Vec<f64> {
        if channel >= 3 || v >= self.height {
            return Vec::new();
        }
        let start = v * self.width * 3;
        self.data[start..start + self.width * 3]
            .iter()
            .skip(channel)
            .step_by(3)
            .copied()
            .collect()
    }
}

pub(super) fn check_size(width: usize, height: usize) -> Result<(), SimError> {
    if (1..=MAX_SIDE_PX).contains(&width) && (1..=MAX_SIDE_PX).contains(&height) {
        Ok(())
    } else {
        Err(SimError::InvalidParameter(format!(
            "image size {width}x{height}: expected each side in 1..={MAX_SIDE_PX}"
        )))
    }
}
