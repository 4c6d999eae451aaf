//! Image files from rendered images, by one encoder path: stripe rasters ([`encode_raster`])
//! and chessboard views ([`encode_view`]) are written as PNG, JPEG or BMP by the same `image`
//! encoders with the same settings; OpenEXR is written from rasters only (f32, unquantised).
//! Feature `images` (on by default).
//!
//! Quantisation: an 8-bit sample is `round(value * 255 / full_scale)`, a 16-bit one
//! `round(value * 65535 / full_scale)`, clamped to the format's range.
//!
//! ```
//! use laserprof_sim::encode::{ImageFormat, encode_raster};
//! use laserprof_sim::stripes::{StripeLine, StripeStyle, render_stripe};
//! let line = StripeLine { x0: 30.0, slope: 0.0, curvature: 0.0 };
//! let raster = render_stripe(64, 8, &line.centres(8), &StripeStyle::default(), 1).unwrap();
//! let png = encode_raster(&raster, ImageFormat::Png8).unwrap();
//! assert_eq!(&png[1..4], b"PNG");
//! assert_eq!(ImageFormat::Jpeg { quality: 90 }.extension(), "jpg");
//! ```

use std::io::Cursor;

use image::DynamicImage;
use serde::{Deserialize, Serialize};

use crate::SimError;
use crate::stripes::RgbRaster;

/// An image file format the encoders write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageFormat {
    /// 8-bit RGB PNG: `round(value * 255 / full_scale)`.
    Png8,
    /// 16-bit RGB PNG: `round(value * 65535 / full_scale)`.
    Png16,
    /// 8-bit RGB baseline JPEG at this quality (1..=100).
    Jpeg {
        /// 1 (worst) to 100 (best).
        quality: u8,
    },
    /// 8-bit RGB BMP.
    Bmp,
    /// OpenEXR, three f32 channels R, G, B holding the raster's values unscaled (DN of
    /// `full_scale`) and unquantised: the noise-bearing signal without 8-bit rounding.
    Exr,
}

impl ImageFormat {
    /// The usual file extension, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            Self::Png8 | Self::Png16 => "png",
            Self::Jpeg { .. } => "jpg",
            Self::Bmp => "bmp",
            Self::Exr => "exr",
        }
    }
}

fn quantise<T: TryFrom<u32> + Default>(value: f64, full_scale: f64, max: u32) -> T {
    let level = (value / full_scale * f64::from(max))
        .round()
        .clamp(0.0, f64::from(max));
    // `level` is an integer in [0, max], which fits T by the caller's choice of `max`.
    T::try_from(level as u32).unwrap_or_default()
}

fn encode_error(format: ImageFormat, err: impl std::fmt::Display) -> SimError {
    SimError::Encode(format!("{format:?}: {err}"))
}

/// How a chessboard view is encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ViewEncoding {
    /// Lossless PNG (8- or 16-bit as rendered).
    Png,
    /// JPEG with a quality 1..=100 (8-bit only).
    Jpeg(u8),
}

impl ViewEncoding {
    /// The file extension.
    pub fn extension(self) -> &'static str {
        match self {
            Self::Png => "png",
            Self::Jpeg(_) => "jpg",
        }
    }
}

/// The file formats both paths share.
enum Codec {
    Png,
    Bmp,
    Jpeg(u8),
}

fn check_jpeg_quality(quality: u8) -> Result<(), SimError> {
    if (1..=100).contains(&quality) {
        Ok(())
    } else {
        Err(SimError::InvalidParameter(format!(
            "JPEG quality {quality}: expected 1..=100"
        )))
    }
}

/// The one encoder path: `image` as the bytes of a PNG, BMP or JPEG file (a JPEG of a grey image
/// is written as three-component YCbCr, as `image` encodes any `DynamicImage`).
fn write_image(image: &DynamicImage, codec: Codec) -> Result<Vec<u8>, image::ImageError> {
    let mut out = Cursor::new(Vec::new());
    match codec {
        Codec::Png => image.write_to(&mut out, image::ImageFormat::Png)?,
        Codec::Bmp => image.write_to(&mut out, image::ImageFormat::Bmp)?,
        Codec::Jpeg(quality) => {
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, quality)
                .encode_image(image)?;
        }
    }
    Ok(out.into_inner())
}

/// Encodes a raster as the bytes of an image file.
///
/// # Errors
/// [`SimError::InvalidParameter`] for a JPEG quality outside 1..=100; [`SimError::Encode`] when
/// the encoder fails.
pub fn encode_raster(raster: &RgbRaster, format: ImageFormat) -> Result<Vec<u8>, SimError> {
    let (w, h, fs) = (raster.width(), raster.height(), raster.full_scale());
    let data = raster.as_slice();
    let dims = (
        u32::try_from(w).map_err(|e| encode_error(format, e))?,
        u32::try_from(h).map_err(|e| encode_error(format, e))?,
    );
    let codec = match format {
        ImageFormat::Png8 | ImageFormat::Png16 => Codec::Png,
        ImageFormat::Bmp => Codec::Bmp,
        ImageFormat::Jpeg { quality } => Codec::Jpeg(quality),
        ImageFormat::Exr => return encode_exr(raster),
    };
    let image = if format == ImageFormat::Png16 {
        let words: Vec<u16> = data.iter().map(|&x| quantise(x, fs, 65_535)).collect();
        DynamicImage::ImageRgb16(
            image::ImageBuffer::from_raw(dims.0, dims.1, words)
                .ok_or_else(|| encode_error(format, "buffer size"))?,
        )
    } else {
        let bytes: Vec<u8> = data.iter().map(|&x| quantise(x, fs, 255)).collect();
        DynamicImage::ImageRgb8(
            image::RgbImage::from_raw(dims.0, dims.1, bytes)
                .ok_or_else(|| encode_error(format, "buffer size"))?,
        )
    };
    if let Codec::Jpeg(quality) = codec {
        check_jpeg_quality(quality)?;
    }
    write_image(&image, codec).map_err(|e| encode_error(format, e))
}

/// OpenEXR, three f32 channels R, G, B, the raster's values unscaled.
fn encode_exr(raster: &RgbRaster) -> Result<Vec<u8>, SimError> {
    use exr::prelude::{Encoding, Image, SpecificChannels, Vec2, WritableImage};
    let (w, h) = (raster.width(), raster.height());
    let data = raster.as_slice();
    let mut out = Cursor::new(Vec::new());
    // Run-length tiles: ZIP took ~10x longer on noisy floats for little size gain.
    let channels = SpecificChannels::rgb(|Vec2(u, v): Vec2<usize>| {
        let i = (v * w + u) * 3;
        (data[i] as f32, data[i + 1] as f32, data[i + 2] as f32)
    });
    Image::from_encoded_channels((w, h), Encoding::FAST_LOSSLESS, channels)
        .write()
        .to_buffered(&mut out)
        .map_err(|e| encode_error(ImageFormat::Exr, e))?;
    Ok(out.into_inner())
}

/// Encodes a rendered chessboard view.
///
/// # Errors
/// [`SimError::InvalidParameter`] for JPEG of a 16-bit image or a quality outside 1..=100;
/// [`SimError::Encode`] when the encoder fails.
pub fn encode_view(image: &DynamicImage, encoding: ViewEncoding) -> Result<Vec<u8>, SimError> {
    match encoding {
        ViewEncoding::Png => {
            write_image(image, Codec::Png).map_err(|e| SimError::Encode(format!("PNG: {e}")))
        }
        ViewEncoding::Jpeg(quality) => {
            check_jpeg_quality(quality)?;
            if matches!(
                image,
                DynamicImage::ImageLuma16(_) | DynamicImage::ImageRgb16(_)
            ) {
                return Err(SimError::InvalidParameter(
                    "JPEG cannot hold a 16-bit image".into(),
                ));
            }
            write_image(image, Codec::Jpeg(quality))
                .map_err(|e| SimError::Encode(format!("JPEG: {e}")))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stripes::StripeSet;
    use crate::stripes::fixtures::small_set;

    fn decode_exr(bytes: &[u8]) -> Vec<(String, Vec<f32>)> {
        use exr::prelude::*;
        let image = read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .first_valid_layer()
            .all_attributes()
            .from_buffered(Cursor::new(bytes))
            .unwrap();
        image
            .layer_data
            .channel_data
            .list
            .into_iter()
            .map(|c| {
                let FlatSamples::F32(samples) = c.sample_data else {
                    panic!("channel {} is not f32", c.name);
                };
                (c.name.to_string(), samples)
            })
            .collect()
    }

    fn mean_abs_diff(a: &[u8], b: &[u8]) -> f64 {
        let total: f64 = a
            .iter()
            .zip(b)
            .map(|(&x, &y)| f64::from(x.abs_diff(y)))
            .sum();
        total / a.len() as f64
    }

    #[test]
    fn every_format_round_trips() {
        let set = StripeSet {
            width: 48,
            height: 20,
            ..small_set(21)
        };
        let raster = set.render(0).unwrap().raster;
        let fs = raster.full_scale();
        let expect8: Vec<u8> = raster
            .as_slice()
            .iter()
            .map(|&x| quantise(x, fs, 255))
            .collect();
        for format in [ImageFormat::Png8, ImageFormat::Bmp] {
            let decoded =
                image::load_from_memory(&encode_raster(&raster, format).unwrap()).unwrap();
            let image::DynamicImage::ImageRgb8(img) = decoded else {
                panic!("{format:?} did not decode as 8-bit RGB");
            };
            assert_eq!(img.dimensions(), (48, 20));
            assert_eq!(img.into_raw(), expect8, "{format:?}");
        }
        let decoded =
            image::load_from_memory(&encode_raster(&raster, ImageFormat::Png16).unwrap()).unwrap();
        let image::DynamicImage::ImageRgb16(img) = decoded else {
            panic!("16-bit PNG did not decode as 16-bit RGB");
        };
        let expect16: Vec<u16> = raster
            .as_slice()
            .iter()
            .map(|&x| quantise(x, fs, 65_535))
            .collect();
        assert_eq!(img.into_raw(), expect16);
        // 16 bits keep the signal to 1/65535 of full scale.
        let back: Vec<f64> = expect16
            .iter()
            .map(|&q| f64::from(q) * fs / 65_535.0)
            .collect();
        assert!(
            back.iter()
                .zip(raster.as_slice())
                .all(|(a, b)| (a - b).abs() <= 0.5 * fs / 65_535.0 + 1e-12)
        );
        // JPEG is lossy (and this raster is noisy): at quality 95 the mean error stays under
        // 4 DN, and lower quality loses more.
        let jpeg = encode_raster(&raster, ImageFormat::Jpeg { quality: 95 }).unwrap();
        let img = image::load_from_memory(&jpeg).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (48, 20));
        let mean_err = mean_abs_diff(img.as_raw(), &expect8);
        assert!(mean_err < 4.0, "{mean_err}");
        let rough = encode_raster(&raster, ImageFormat::Jpeg { quality: 20 }).unwrap();
        let img = image::load_from_memory(&rough).unwrap().to_rgb8();
        let rough_err = mean_abs_diff(img.as_raw(), &expect8);
        assert!(rough_err > mean_err, "{rough_err} vs {mean_err}");
        assert!(encode_raster(&raster, ImageFormat::Jpeg { quality: 0 }).is_err());
        // EXR keeps f32 values, unscaled.
        let channels = decode_exr(&encode_raster(&raster, ImageFormat::Exr).unwrap());
        let names: Vec<&str> = channels.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["B", "G", "R"]);
        for (name, samples) in &channels {
            let c = ["R", "G", "B"].iter().position(|n| n == name).unwrap();
            let expect: Vec<f32> = raster
                .as_slice()
                .iter()
                .skip(c)
                .step_by(3)
                .map(|&x| x as f32)
                .collect();
            assert_eq!(samples, &expect, "channel {name}");
        }
    }
}
