//! One channel of a decoded image as `f32` samples scaled to 0..1: what corner detection and
//! the laser-line search read.

use std::path::Path;

use image::{DynamicImage, ImageBuffer, Luma};
use serde::{Deserialize, Serialize};

use crate::CameraError;

/// Which channel of a decoded image a [`ChannelImage`] holds (a grey image gives its grey
/// value for each). Not `laserprof_peak::Channel`: luma here is `image`'s (Rec. 709 weights),
/// and there is no channel index.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ColourChannel {
    /// Luma as `image` computes it (Rec. 709 weights), the default.
    #[default]
    Luma,
    /// Red.
    Red,
    /// Green: the one to use when a red laser line crosses the board.
    Green,
    /// Blue.
    Blue,
}

/// A single-channel image as `f32` scaled to 0..1, row-major (pixel (0, 0) is the centre of
/// the top-left sample).
#[derive(Debug, Clone)]
pub struct ChannelImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Samples, `data[v * width + u]`.
    pub data: Vec<f32>,
}

impl ChannelImage {
    /// One channel of a decoded image (8- or 16-bit, grey or colour), scaled to 0..1.
    pub fn from_dynamic(img: &DynamicImage, channel: ColourChannel) -> Self {
        let (width, height) = (img.width() as usize, img.height() as usize);
        let data = match channel {
            ColourChannel::Luma => img.to_luma32f().into_raw(),
            c => {
                let idx = match c {
                    ColourChannel::Red => 0,
                    ColourChannel::Green => 1,
                    _ => 2,
                };
                img.to_rgb32f().pixels().map(|p| p.0[idx]).collect()
            }
        };
        Self {
            width,
            height,
            data,
        }
    }

    /// Reads and decodes an image file.
    ///
    /// # Errors
    /// [`CameraError::Io`] when the file cannot be read, [`CameraError::ImageDecode`] when it
    /// cannot be decoded.
    pub fn open(path: &Path, channel: ColourChannel) -> Result<Self, CameraError> {
        Ok(Self::from_dynamic(&decode_image_file(path)?, channel))
    }

    /// The sample at an integer position, clamped to the border.
    pub(crate) fn at(&self, u: isize, v: isize) -> f32 {
        let u = u.clamp(0, self.width as isize - 1) as usize;
        let v = v.clamp(0, self.height as isize - 1) as usize;
        self.data[v * self.width + u]
    }

    /// Bilinear sample at a sub-pixel position (clamped at the border).
    pub fn sample(&self, u: f64, v: f64) -> f64 {
        let (u0, v0) = (u.floor(), v.floor());
        let (fu, fv) = (u - u0, v - v0);
        let (i, j) = (u0 as isize, v0 as isize);
        let a = f64::from(self.at(i, j));
        let b = f64::from(self.at(i + 1, j));
        let c = f64::from(self.at(i, j + 1));
        let d = f64::from(self.at(i + 1, j + 1));
        (a * (1.0 - fu) + b * fu) * (1.0 - fv) + (c * (1.0 - fu) + d * fu) * fv
    }

    /// The image smoothed by a Gaussian of `sigma` px.
    pub(crate) fn blurred(&self, sigma: f64) -> Result<Self, CameraError> {
        let buf: ImageBuffer<Luma<f32>, Vec<f32>> =
            ImageBuffer::from_raw(self.width as u32, self.height as u32, self.data.clone())
                .ok_or_else(|| CameraError::InvalidArgument("image buffer size mismatch".into()))?;
        Ok(Self {
            width: self.width,
            height: self.height,
            data: image::imageops::blur(&buf, sigma as f32).into_raw(),
        })
    }
}

/// Reads and decodes an image file of any format `image` knows.
///
/// # Errors
/// [`CameraError::Io`] when the file cannot be read, [`CameraError::ImageDecode`] when it cannot
/// be decoded or is truncated (`image` would pad a JPEG that ends early).
pub(crate) fn decode_image_file(path: &Path) -> Result<image::DynamicImage, CameraError> {
    let io = |source| CameraError::Io {
        path: path.to_path_buf(),
        source,
    };
    let bytes = std::fs::read(path).map_err(io)?;
    if let Some(message) =
        laserprof_peak::image_truncation(&mut std::io::Cursor::new(&bytes)).map_err(io)?
    {
        return Err(CameraError::ImageDecode {
            path: path.to_path_buf(),
            message,
        });
    }
    image::load_from_memory(&bytes).map_err(|e| CameraError::ImageDecode {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}
