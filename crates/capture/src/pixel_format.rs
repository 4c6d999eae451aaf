//! The pixel formats the camera backends deliver and their conversion to [`Frame`] samples.
//!
//! Pure functions over a raw buffer: they never panic on a buffer of the wrong size (a short
//! buffer or a stride too small for the width is a [`PixelDataError`]), and odd widths are
//! handled (a YUYV row of odd width ends in a half-used pair).

use std::fmt;

use crate::{Frame, PixelLayout, Samples};

/// A pixel format a backend can decode, with what it needs to know of the sensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelFormat {
    /// V4L2 `GREY`: one byte per pixel.
    Grey,
    /// V4L2 `Y16`: one little-endian 16-bit word per pixel, of which the sensor fills the low
    /// `bits` (10 or 12 on most mono sensors; 16 when the driver already scales to full range).
    Y16 {
        /// Significant bits per sample, 1 to 16.
        bits: u8,
    },
    /// V4L2 `YUYV` (YUV 4:2:2, BT.601 limited range): four bytes per pair of pixels,
    /// `Y0 U Y1 V`; decoded to RGB, or to its luma alone.
    Yuyv {
        /// Grey keeps the luma bytes as coded; RGB converts every pixel.
        layout: PixelLayout,
    },
    /// V4L2 `RGB3`: three bytes per pixel, red, green, blue.
    Rgb3,
    /// Four bytes per pixel in memory order blue, green, red, alpha (or padding).
    Bgra,
    /// Four bytes per pixel in memory order alpha (or padding), red, green, blue.
    Argb,
}

impl PixelFormat {
    /// The V4L2 four-character code of the format; for the 32-bit formats, their byte order.
    pub fn fourcc(self) -> &'static str {
        match self {
            Self::Grey => "GREY",
            Self::Y16 { .. } => "Y16 ",
            Self::Yuyv { .. } => "YUYV",
            Self::Rgb3 => "RGB3",
            Self::Bgra => "BGRA",
            Self::Argb => "ARGB",
        }
    }

    /// Bytes of one row of `width` pixels without padding.
    pub fn packed_row_bytes(self, width: u32) -> usize {
        let width = width as usize;
        match self {
            Self::Grey => width,
            Self::Y16 { .. } => 2 * width,
            Self::Yuyv { .. } => 4 * width.div_ceil(2),
            Self::Rgb3 => 3 * width,
            Self::Bgra | Self::Argb => 4 * width,
        }
    }

    /// The layout of the decoded frame.
    pub fn layout(self) -> PixelLayout {
        match self {
            Self::Grey | Self::Y16 { .. } => PixelLayout::Grey,
            Self::Yuyv { layout } => layout,
            Self::Rgb3 | Self::Bgra | Self::Argb => PixelLayout::Rgb,
        }
    }
}

impl fmt::Display for PixelFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.fourcc().trim_end())
    }
}

/// A raw buffer that does not hold the frame its format and size say.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PixelDataError {
    /// Fewer bytes than the rows need.
    #[error("short frame: {actual} bytes, a {width}x{height} {format} frame needs {needed}")]
    Short {
        /// The format's code.
        format: String,
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        actual: usize,
    },
    /// A row stride smaller than one row of pixels.
    #[error(
        "row stride {stride} bytes is less than the {needed} bytes of a {width}-pixel {format} row"
    )]
    Stride {
        /// The format's code.
        format: String,
        /// Width in pixels.
        width: u32,
        /// The stride given.
        stride: usize,
        /// Bytes of one packed row.
        needed: usize,
    },
    /// A Y16 sample above the range of the bit depth it was declared with.
    #[error(
        "Y16 sample {value} at column {column}, row {row} is above the {bits}-bit range 0..={max}; \
         the driver may already scale to 16 bits (use bits=16)"
    )]
    AboveBitDepth {
        /// The sample.
        value: u16,
        /// Its column.
        column: u32,
        /// Its row.
        row: u32,
        /// The declared bit depth.
        bits: u8,
        /// The largest value of that depth.
        max: u16,
    },
    /// A Y16 bit depth outside 1 to 16.
    #[error("Y16 bit depth {bits} is out of range 1..=16")]
    BitDepth {
        /// The depth given.
        bits: u8,
    },
    /// Width or height zero, or a frame too large to address.
    #[error("frame size {width}x{height} is not a usable size")]
    Size {
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
    },
}

/// Decodes one raw frame of `format` into a [`Frame`] (no sequence, no timestamp: the backend
/// adds what its driver gives).
///
/// `stride` is the distance in bytes from one row to the next (V4L2's `bytesperline`); `0`
/// means packed rows. Bytes after the last row are ignored (drivers round buffers up to pages).
///
/// # Errors
///
/// [`PixelDataError`] when the buffer is shorter than the rows need, the stride is smaller
/// than a row, a Y16 sample is above its declared bit depth, or the size is zero.
pub fn decode(
    format: PixelFormat,
    data: &[u8],
    width: u32,
    height: u32,
    stride: usize,
) -> Result<Frame, PixelDataError> {
    let rows = rows(format, data, width, height, stride)?;
    let pixels = width as usize * height as usize;
    let samples = match format {
        PixelFormat::Grey => {
            let mut out = Vec::with_capacity(pixels);
            for row in rows {
                out.extend_from_slice(row);
            }
            Samples::U8(out)
        }
        PixelFormat::Y16 { bits } => Samples::U16(y16_samples(rows, width, bits)?),
        PixelFormat::Yuyv { layout } => Samples::U8(yuyv_samples(rows, width, layout, pixels)),
        PixelFormat::Rgb3 => {
            let mut out = Vec::with_capacity(3 * pixels);
            for row in rows {
                out.extend_from_slice(row);
            }
            Samples::U8(out)
        }
        PixelFormat::Bgra | PixelFormat::Argb => {
            let mut out = Vec::with_capacity(3 * pixels);
            for row in rows {
                for pixel in row.chunks_exact(4) {
                    let &[first, second, third, fourth] = pixel else {
                        continue;
                    };
                    out.extend(match format {
                        PixelFormat::Bgra => [third, second, first],
                        _ => [second, third, fourth],
                    });
                }
            }
            Samples::U8(out)
        }
    };
    Ok(Frame {
        width,
        height,
        layout: format.layout(),
        samples,
        sequence: None,
        timestamp: None,
    })
}

/// The rows of pixel bytes of a raw buffer (each exactly one packed row long), checked
/// against the size, the stride and the buffer's length.
fn rows(
    format: PixelFormat,
    data: &[u8],
    width: u32,
    height: u32,
    stride: usize,
) -> Result<impl Iterator<Item = &[u8]>, PixelDataError> {
    let row_bytes = format.packed_row_bytes(width);
    let size_error = PixelDataError::Size { width, height };
    if width == 0 || height == 0 {
        return Err(size_error);
    }
    let stride = if stride == 0 { row_bytes } else { stride };
    if stride < row_bytes {
        return Err(PixelDataError::Stride {
            format: format.to_string(),
            width,
            stride,
            needed: row_bytes,
        });
    }
    let needed = (height as usize - 1)
        .checked_mul(stride)
        .and_then(|bytes| bytes.checked_add(row_bytes))
        .ok_or(size_error)?;
    if data.len() < needed {
        return Err(PixelDataError::Short {
            format: format.to_string(),
            width,
            height,
            needed,
            actual: data.len(),
        });
    }
    Ok((0..height as usize).map(move |row| &data[row * stride..row * stride + row_bytes]))
}

/// Y16 words shifted from `bits` significant bits to full 16-bit scale.
fn y16_samples<'a>(
    rows: impl Iterator<Item = &'a [u8]>,
    width: u32,
    bits: u8,
) -> Result<Vec<u16>, PixelDataError> {
    if !(1..=16).contains(&bits) {
        return Err(PixelDataError::BitDepth { bits });
    }
    let shift = 16 - u32::from(bits);
    let max = u16::MAX >> shift;
    let mut out = Vec::new();
    for (row, bytes) in rows.enumerate() {
        for (column, word) in bytes.chunks_exact(2).enumerate() {
            let value = u16::from_le_bytes([word[0], word[1]]);
            if value > max {
                return Err(PixelDataError::AboveBitDepth {
                    value,
                    column: u32::try_from(column).unwrap_or(width),
                    row: u32::try_from(row).unwrap_or(u32::MAX),
                    bits,
                    max,
                });
            }
            out.push(value << shift);
        }
    }
    Ok(out)
}

/// YUYV rows as luma bytes or as RGB triples.
fn yuyv_samples<'a>(
    rows: impl Iterator<Item = &'a [u8]>,
    width: u32,
    layout: PixelLayout,
    pixels: usize,
) -> Vec<u8> {
    let width = width as usize;
    let mut out = Vec::with_capacity(pixels * layout.channels());
    for row in rows {
        for (pair_index, pair) in row.chunks_exact(4).enumerate() {
            let [y0, u, y1, v] = [pair[0], pair[1], pair[2], pair[3]];
            // The last pair of an odd-width row holds one pixel.
            let lumas: &[u8] = if 2 * pair_index + 1 < width {
                &[y0, y1]
            } else {
                &[y0]
            };
            for &y in lumas {
                match layout {
                    PixelLayout::Grey => out.push(y),
                    PixelLayout::Rgb => out.extend(bt601_limited_to_rgb(y, u, v)),
                }
            }
        }
    }
    out
}

/// One Y'CbCr sample (BT.601, limited range: Y' 16–235, Cb/Cr 16–240) as 8-bit R'G'B', in the
/// integer form of ITU-R BT.601 with rounding.
pub fn bt601_limited_to_rgb(y: u8, u: u8, v: u8) -> [u8; 3] {
    let c = 298 * (i32::from(y) - 16);
    let d = i32::from(u) - 128;
    let e = i32::from(v) - 128;
    let clamp = |value: i32| ((value + 128) >> 8).clamp(0, 255) as u8;
    [
        clamp(c + 409 * e),
        clamp(c - 100 * d - 208 * e),
        clamp(c + 516 * d),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn u8_samples(frame: &Frame) -> &[u8] {
        match &frame.samples {
            Samples::U8(values) => values,
            Samples::U16(_) => panic!("expected 8-bit samples"),
        }
    }

    #[test]
    fn grey_drops_the_stride_padding_of_an_odd_width() {
        // 3x2, stride 4: the fourth byte of each row is padding.
        let data = [1, 2, 3, 99, 4, 5, 6, 99];
        let frame = decode(PixelFormat::Grey, &data, 3, 2, 4).unwrap();
        assert_eq!(frame.layout, PixelLayout::Grey);
        assert_eq!(u8_samples(&frame), &[1, 2, 3, 4, 5, 6]);
        assert!(frame.is_consistent());
    }

    #[test]
    fn y16_is_little_endian_and_scaled_from_its_bit_depth() {
        // 12-bit samples 0x0ABC and 0x0FFF (full scale) and 1.
        let data = [0xBC, 0x0A, 0xFF, 0x0F, 0x01, 0x00];
        let frame = decode(PixelFormat::Y16 { bits: 12 }, &data, 3, 1, 0).unwrap();
        assert_eq!(frame.samples, Samples::U16(vec![0xABC0, 0xFFF0, 0x0010]));
        let full = decode(PixelFormat::Y16 { bits: 16 }, &data, 3, 1, 0).unwrap();
        assert_eq!(full.samples, Samples::U16(vec![0x0ABC, 0x0FFF, 0x0001]));
    }

    #[test]
    fn y16_above_its_bit_depth_names_the_pixel() {
        // Second row, first column: 0x1000 does not fit 12 bits.
        let data = [0, 0, 0, 0x10];
        let err = decode(PixelFormat::Y16 { bits: 12 }, &data, 1, 2, 0).unwrap_err();
        assert_eq!(
            err,
            PixelDataError::AboveBitDepth {
                value: 0x1000,
                column: 0,
                row: 1,
                bits: 12,
                max: 0x0FFF,
            }
        );
        assert!(err.to_string().contains("bits=16"), "{err}");
        for bits in [0, 17] {
            let err = decode(PixelFormat::Y16 { bits }, &data, 1, 2, 0).unwrap_err();
            assert_eq!(err, PixelDataError::BitDepth { bits });
        }
    }

    #[test]
    fn bt601_limited_range_black_white_grey_and_primaries() {
        assert_eq!(bt601_limited_to_rgb(16, 128, 128), [0, 0, 0]);
        assert_eq!(bt601_limited_to_rgb(235, 128, 128), [255, 255, 255]);
        // (298 * 110 + 128) >> 8 = 128.
        assert_eq!(bt601_limited_to_rgb(126, 128, 128), [128, 128, 128]);
        // BT.601 limited-range red, green and blue (Y', Cb, Cr).
        assert_eq!(bt601_limited_to_rgb(81, 90, 240), [255, 0, 0]);
        // Green's 8-bit coding rounds to a blue of 1.
        assert_eq!(bt601_limited_to_rgb(145, 54, 34), [0, 255, 1]);
        assert_eq!(bt601_limited_to_rgb(41, 240, 110), [0, 0, 255]);
    }

    /// A second generator: colours coded by BT.601's defining equations in floating point
    /// (not the integer form the decoder uses), two pixels of a colour per YUYV pair, decode
    /// back within two levels over a grid of the whole RGB cube.
    #[test]
    fn colours_coded_by_the_bt601_definition_decode_back_within_two_levels() {
        let code = |rgb: [u8; 3]| {
            let [r, g, b] = rgb.map(|c| f64::from(c) / 255.0);
            let y = 16.0 + 219.0 * (0.299 * r + 0.587 * g + 0.114 * b);
            let cb = 128.0 + 224.0 * (-0.168_736 * r - 0.331_264 * g + 0.5 * b);
            let cr = 128.0 + 224.0 * (0.5 * r - 0.418_688 * g - 0.081_312 * b);
            [y, cb, cr].map(|value| value.round() as u8)
        };
        let levels: Vec<u8> = (0..=255).step_by(5).collect();
        let mut colours = Vec::new();
        let mut data = Vec::new();
        for &r in &levels {
            for &g in &levels {
                for &b in &levels {
                    let [y, u, v] = code([r, g, b]);
                    colours.push([r, g, b]);
                    data.extend([y, u, y, v]);
                }
            }
        }
        let width = u32::try_from(2 * colours.len()).unwrap();
        let yuyv = PixelFormat::Yuyv {
            layout: PixelLayout::Rgb,
        };
        let frame = decode(yuyv, &data, width, 1, 0).unwrap();
        let decoded = u8_samples(&frame);
        let mut worst = 0;
        for (index, colour) in colours.iter().enumerate() {
            for pixel in [2 * index, 2 * index + 1] {
                for channel in 0..3 {
                    let error = decoded[3 * pixel + channel].abs_diff(colour[channel]);
                    worst = worst.max(error);
                }
            }
        }
        assert!(worst <= 2, "worst error {worst} levels");
    }

    #[test]
    fn yuyv_odd_width_uses_the_first_luma_of_the_last_pair() {
        // 3x1: pairs (Y0 U Y1 V) = (16 128 235 128), (126 128 [unused 200] 128).
        let data = [16, 128, 235, 128, 126, 128, 200, 128];
        let grey = decode(
            PixelFormat::Yuyv {
                layout: PixelLayout::Grey,
            },
            &data,
            3,
            1,
            0,
        )
        .unwrap();
        assert_eq!(u8_samples(&grey), &[16, 235, 126]);
        let rgb = decode(
            PixelFormat::Yuyv {
                layout: PixelLayout::Rgb,
            },
            &data,
            3,
            1,
            0,
        )
        .unwrap();
        assert_eq!(rgb.layout, PixelLayout::Rgb);
        assert_eq!(u8_samples(&rgb), &[0, 0, 0, 255, 255, 255, 128, 128, 128]);
        assert!(rgb.is_consistent());
    }

    #[test]
    fn yuyv_chroma_is_shared_by_the_pair() {
        // One pair coding red twice: both pixels red.
        let data = [81, 90, 81, 240];
        let rgb = decode(
            PixelFormat::Yuyv {
                layout: PixelLayout::Rgb,
            },
            &data,
            2,
            1,
            0,
        )
        .unwrap();
        assert_eq!(u8_samples(&rgb), &[255, 0, 0, 255, 0, 0]);
    }

    #[test]
    fn rgb3_bgra_and_argb_give_rgb_triples() {
        let rgb3 = decode(PixelFormat::Rgb3, &[1, 2, 3, 4, 5, 6], 2, 1, 0).unwrap();
        assert_eq!(u8_samples(&rgb3), &[1, 2, 3, 4, 5, 6]);
        // BGRA: blue 10, green 20, red 30, alpha 255.
        let frame = decode(
            PixelFormat::Bgra,
            &[10, 20, 30, 255, 11, 21, 31, 255],
            2,
            1,
            0,
        )
        .unwrap();
        assert_eq!(u8_samples(&frame), &[30, 20, 10, 31, 21, 11]);
        let frame = decode(PixelFormat::Argb, &[255, 30, 20, 10], 1, 1, 0).unwrap();
        assert_eq!(u8_samples(&frame), &[30, 20, 10]);
    }

    #[test]
    fn short_buffers_and_small_strides_are_errors_not_panics() {
        let yuyv = PixelFormat::Yuyv {
            layout: PixelLayout::Rgb,
        };
        for (format, width, height, stride, len, needed) in [
            (PixelFormat::Grey, 4, 3, 0, 11, 12),
            (PixelFormat::Grey, 3, 2, 8, 10, 11),
            (PixelFormat::Y16 { bits: 10 }, 3, 1, 0, 5, 6),
            (yuyv, 3, 2, 0, 15, 16),
            (PixelFormat::Rgb3, 2, 2, 0, 0, 12),
        ] {
            let data = vec![0u8; len];
            let err = decode(format, &data, width, height, stride).unwrap_err();
            assert_eq!(
                err,
                PixelDataError::Short {
                    format: format.to_string(),
                    width,
                    height,
                    needed,
                    actual: len,
                },
                "{format} {width}x{height}"
            );
        }
        let err = decode(PixelFormat::Rgb3, &[0; 64], 4, 2, 11).unwrap_err();
        assert_eq!(
            err.to_string(),
            "row stride 11 bytes is less than the 12 bytes of a 4-pixel RGB3 row"
        );
        assert_eq!(
            decode(PixelFormat::Grey, &[0; 4], 0, 4, 0).unwrap_err(),
            PixelDataError::Size {
                width: 0,
                height: 4
            }
        );
    }

    #[test]
    fn trailing_bytes_after_the_last_row_are_ignored() {
        let frame = decode(PixelFormat::Grey, &[7, 8, 0, 0, 0], 2, 1, 0).unwrap();
        assert_eq!(u8_samples(&frame), &[7, 8]);
    }
}
