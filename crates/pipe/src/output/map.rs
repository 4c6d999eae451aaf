//! The unrolled radius map (the "strip profile"): one row per stop (in scan order, top row
//! first), one column per angular stop (angle increasing to the right), one map per head.
//! Values are radii in inches, NaN where a point has no value.
//!
//! As OpenEXR: one layer, 32-bit float channels `front` and `rear`. As PNG: the two heads side
//! by side (front left), coloured by deviation from nominal (see [`super::deviation_colour`]),
//! grey where there is no value, each pixel scaled up to `scale` x `scale`.

use std::io::Cursor;

use super::{Frame, deviation_colour};
use crate::error::Error;
use crate::ring::Head;
use crate::scan::SeriesResult;

/// Radius maps of both heads.
#[derive(Debug, Clone, PartialEq)]
pub struct RadiusMap {
    /// Columns: angular stops.
    pub width: usize,
    /// Rows: stops.
    pub height: usize,
    /// Front head radii, row-major.
    pub front: Vec<f32>,
    /// Rear head radii, row-major.
    pub rear: Vec<f32>,
}

impl RadiusMap {
    /// The maps of a series in `frame` (radius from the head, or from the pipe axis).
    pub fn of(series: &SeriesResult, frame: Frame) -> Self {
        let width = series.stops.first().map_or(0, |s| s.rings[0].points.len());
        let height = series.stops.len();
        let mut front = vec![f32::NAN; width * height];
        let mut rear = vec![f32::NAN; width * height];
        for (row, stop) in series.stops.iter().enumerate() {
            for ring in &stop.rings {
                let target = match ring.head {
                    Head::Front => &mut front,
                    Head::Rear => &mut rear,
                };
                for (col, p) in ring.points.iter().enumerate().take(width) {
                    let r = match frame {
                        Frame::Uncorrected => p.radius,
                        Frame::Corrected => p.corrected_radius(),
                    };
                    target[row * width + col] = r.map_or(f32::NAN, |r| r as f32);
                }
            }
        }
        Self {
            width,
            height,
            front,
            rear,
        }
    }

    /// The map as OpenEXR bytes.
    ///
    /// # Errors
    /// [`Error::Output`] for an empty map or an encoder failure.
    pub fn to_exr(&self) -> Result<Vec<u8>, Error> {
        use exr::prelude::*;
        if self.width == 0 || self.height == 0 {
            return Err(crate::error::Error::Output {
                what: "radius map EXR".into(),
                message: "the map is empty (no stops or no angular stops)".into(),
            });
        }
        let w = self.width;
        let channels = SpecificChannels::build()
            .with_channel("front")
            .with_channel("rear")
            .with_pixel_fn(|p: Vec2<usize>| {
                let i = p.y() * w + p.x();
                (self.front[i], self.rear[i])
            });
        let image = Image::from_channels((self.width, self.height), channels);
        let mut bytes = Cursor::new(Vec::new());
        image
            .write()
            .to_buffered(&mut bytes)
            .map_err(|e| crate::error::Error::Output {
                what: "radius map EXR".into(),
                message: e.to_string(),
            })?;
        Ok(bytes.into_inner())
    }

    /// The map as a colour PNG, both heads side by side with a 2-pixel gap.
    ///
    /// # Errors
    /// [`Error::Output`] for an empty map or an encoder failure.
    pub fn to_png(&self, nominal: f64, range: f64, scale: u32) -> Result<Vec<u8>, Error> {
        let fail = |message: String| Error::Output {
            what: "radius map PNG".into(),
            message,
        };
        if self.width == 0 || self.height == 0 {
            return Err(fail(
                "the map is empty (no stops or no angular stops)".into(),
            ));
        }
        let scale = scale.max(1);
        let gap = 2;
        let w = u32::try_from(self.width).map_err(|e| fail(e.to_string()))?;
        let h = u32::try_from(self.height).map_err(|e| fail(e.to_string()))?;
        let mut img =
            image::RgbImage::from_pixel((2 * w + gap) * scale, h * scale, image::Rgb([0, 0, 0]));
        for (panel, data) in [&self.front, &self.rear].into_iter().enumerate() {
            let x0 = panel as u32 * (w + gap);
            for row in 0..h {
                for col in 0..w {
                    let v = data[(row * w + col) as usize];
                    let colour = deviation_colour(f64::from(v) - nominal, range);
                    for dy in 0..scale {
                        for dx in 0..scale {
                            img.put_pixel(
                                (x0 + col) * scale + dx,
                                row * scale + dy,
                                image::Rgb(colour),
                            );
                        }
                    }
                }
            }
        }
        let mut bytes = Cursor::new(Vec::new());
        img.write_to(&mut bytes, image::ImageFormat::Png)
            .map_err(|e| fail(e.to_string()))?;
        Ok(bytes.into_inner())
    }
}
