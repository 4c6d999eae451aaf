//! One image's channel as a plane of samples (background subtracted, with its clipping), and
//! the bilinear profile along a ray.

use std::ops::Range;

use crate::background::BackgroundFrames;
use crate::{PeakError, PeakOptions};

/// An image's channel, row-major, and which of its samples are clipped.
#[derive(Debug, Clone)]
pub(crate) struct ChannelPlane {
    pub(crate) width: usize,
    pub(crate) height: usize,
    /// The samples in single precision: exact for those of 8- and 16-bit images and of EXR
    /// (half or float), for sums, differences and halves of them (`r-g`, `r-(g+b)/2`) and for
    /// their laser-off differences; other weights (luma) round at 6e-8 of the value, far below
    /// any image's noise. Half the memory of `f64`, so the rays read half as many cache lines
    /// (the sampling waits on them) and a frame maps half as many fresh pages.
    values: Vec<f32>,
    /// Per cell (the four pixels from `(x, y)` to `(x + 1, y + 1)`, at `y * width + x`): one of
    /// its pixels is clipped; empty when no sample is. Made once per image, so that a sample
    /// looks up one flag, not four pixels against their rows' levels.
    clipped_cells: Vec<bool>,
}

/// Where a ray's samples lie: sample `j` of the profile is at distance `first + j * step` from
/// the centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RaySpan {
    pub(crate) first: f64,
    /// The distance at which the ray leaves the image (where it ends), or `None` when it
    /// never enters it.
    pub(crate) exit: Option<f64>,
    /// The lowest profile value among the samples that touch a clipped pixel: the detector's
    /// saturation level for the profile (`None`: none does).
    pub(crate) clip_level: Option<f64>,
}

impl ChannelPlane {
    /// Reads the whole channel of the image at `path`, less its background frame, with the
    /// row reader's channel, background and clipping rules.
    ///
    /// # Errors
    /// As the row reader: a file that cannot be read or decoded, a missing channel, a
    /// missing or mismatched background frame, an image smaller than 2 x 2 pixels.
    pub(crate) fn read(
        path: &std::path::Path,
        options: &PeakOptions,
        backgrounds: &BackgroundFrames,
    ) -> Result<Self, PeakError> {
        // Rows arrive in image order, each with the level at or above which its samples are
        // clipped (the detector's, the image's full scale, or a subtracted row's own).
        let (mut values, mut levels, mut width) = (Vec::new(), Vec::new(), 0);
        let mut row_error = None;
        backgrounds.read_laser_rows(path, options, |_, _, profile, level| match profile {
            Ok(row) => {
                width = row.len();
                values.extend(row.iter().map(|&v| v as f32));
                levels.push(level);
            }
            Err(err) => {
                row_error.get_or_insert(err);
            }
        })?;
        if let Some(err) = row_error {
            return Err(err);
        }
        let height = levels.len();
        if width < 2 || height < 2 {
            return Err(PeakError::Decode {
                path: path.to_path_buf(),
                detail: format!(
                    "image of {width} x {height} pixels: rays need at least 2 x 2 pixels"
                ),
            });
        }
        Ok(Self::with_levels(width, height, values, &levels))
    }

    /// The plane of `values` (`width x height`, at least 2 x 2) whose row `y` is clipped at or
    /// above `levels[y]` (the row reader's level, [`BackgroundFrames::read_laser_rows`]).
    fn with_levels(width: usize, height: usize, values: Vec<f32>, levels: &[Option<f64>]) -> Self {
        // Whether each pixel of a row is clipped; `None` for a row without a level.
        fn clipped(row: &[f32], level: Option<f64>) -> Option<impl Iterator<Item = bool> + '_> {
            level.map(|l| row.iter().map(move |&v| f64::from(v) >= l))
        }
        let rows = || values.chunks_exact(width).zip(levels.iter().copied());
        // Most frames have no clipped sample: one pass that finds none (a fold, without the
        // early exit, which the compiler vectorises), and no flags.
        let any_clipped = rows().any(|(row, level)| {
            clipped(row, level).is_some_and(|flags| flags.fold(false, |a, f| a | f))
        });
        let mut clipped_cells = Vec::new();
        if any_clipped {
            let mut pixels = Vec::with_capacity(width * height);
            for (row, level) in rows() {
                match clipped(row, level) {
                    Some(flags) => pixels.extend(flags),
                    None => pixels.resize(pixels.len() + width, false),
                }
            }
            clipped_cells.resize(width * height, false);
            for y in 0..height - 1 {
                let (row, next) = pixels[y * width..(y + 2) * width].split_at(width);
                for x in 0..width - 1 {
                    clipped_cells[y * width + x] = row[x] | row[x + 1] | next[x] | next[x + 1];
                }
            }
        }
        Self {
            width,
            height,
            values,
            clipped_cells,
        }
    }

    /// A plane of `values` (row-major, `width x height`, at least 2 x 2), nothing clipped.
    #[cfg(test)]
    pub(crate) fn from_values(width: usize, height: usize, values: Vec<f64>) -> Self {
        assert!(width >= 2 && height >= 2 && values.len() == width * height);
        Self {
            width,
            height,
            values: values.into_iter().map(|v| v as f32).collect(),
            clipped_cells: Vec::new(),
        }
    }

    /// The distances along the ray from `centre` in direction `(du, dv)` (a unit vector)
    /// between which it lies inside the image's sample grid, `[0, width - 1] x [0, height -
    /// 1]`, from `start` on; `None` when it never does.
    fn inside(&self, centre: (f64, f64), (du, dv): (f64, f64), start: f64) -> Option<(f64, f64)> {
        let mut lo = start;
        let mut hi = f64::INFINITY;
        for (c, d, size) in [(centre.0, du, self.width), (centre.1, dv, self.height)] {
            let max = (size - 1) as f64;
            if d.abs() < 1e-12 {
                if !(0.0..=max).contains(&c) {
                    return None;
                }
            } else {
                let (a, b) = ((0.0 - c) / d, (max - c) / d);
                lo = lo.max(a.min(b));
                hi = hi.min(a.max(b));
            }
        }
        (lo <= hi).then_some((lo, hi))
    }

    /// Samples the plane bilinearly along the rays from `centre` at `angles` (radians,
    /// counter-clockwise as seen: direction `(cos a, -sin a)`), each at the distances
    /// `j * step` (`j >= 1`) that lie inside the image, appended to `profiles` ray after ray:
    /// `spans` (cleared first) holds each ray's span and the range of its samples there.
    pub(crate) fn sample_rays(
        &self,
        centre: (f64, f64),
        angles: &[f64],
        step: f64,
        profiles: &mut Vec<f64>,
        spans: &mut Vec<(RaySpan, Range<usize>)>,
    ) {
        spans.clear();
        for &angle in angles {
            let (sin, cos) = angle.sin_cos();
            let direction = (cos, -sin);
            let start = profiles.len();
            let Some((lo, hi)) = self.inside(centre, direction, step) else {
                let span = RaySpan {
                    first: 0.0,
                    exit: None,
                    clip_level: None,
                };
                spans.push((span, start..start));
                continue;
            };
            // A hair of slack so that a sample on the last pixel centre is kept despite
            // rounding.
            let first_index = (lo / step - 1e-9).ceil();
            let last_index = (hi / step + 1e-9).floor();
            let count = (last_index - first_index + 1.0).max(0.0) as usize;
            let first = first_index * step;
            profiles.resize(start + count, 0.0);
            let span = RaySpan {
                first,
                exit: Some(hi),
                clip_level: self.sample_ray(centre, direction, first, step, &mut profiles[start..]),
            };
            spans.push((span, start..start + count));
        }
    }

    /// Fills `out` with the samples at distances `first + j step` along the ray from `centre`
    /// in `direction`, and gives the lowest of those that touch a clipped pixel. Out of line,
    /// so that its loop keeps its few values in registers.
    #[inline(never)]
    fn sample_ray(
        &self,
        centre: (f64, f64),
        direction: (f64, f64),
        first: f64,
        step: f64,
        out: &mut [f64],
    ) -> Option<f64> {
        // The index as a float counter: exact (below 2^53), and no integer conversion per
        // sample.
        let at = |index: f64| {
            let r = first + index * step;
            self.sample(centre.0 + r * direction.0, centre.1 + r * direction.1)
        };
        let mut index = 0.0;
        if self.clipped_cells.is_empty() {
            // Most frames: no flag to look up.
            for out in out.iter_mut() {
                *out = at(index).0;
                index += 1.0;
            }
            return None;
        }
        let mut lowest = f64::INFINITY;
        for out in out.iter_mut() {
            let (value, cell) = at(index);
            index += 1.0;
            *out = value;
            if self.clipped_cells[cell] && value < lowest {
                lowest = value;
            }
        }
        (lowest < f64::INFINITY).then_some(lowest)
    }

    /// The bilinear sample at `(u, v)` (clamped to the grid of pixel centres), and its cell's
    /// index (of its top-left pixel) in the plane.
    #[inline(always)]
    fn sample(&self, u: f64, v: f64) -> (f64, usize) {
        let (max_u, max_v) = ((self.width - 1) as f64, (self.height - 1) as f64);
        // `clamp` without its check of the bounds' order on every sample.
        let within = |x: f64, max: f64| {
            if x < 0.0 {
                0.0
            } else if x > max {
                max
            } else {
                x
            }
        };
        let (u, v) = (within(u, max_u), within(v, max_v));
        // The cell's top-left pixel; the last cell of a row or column ends on its pixel.
        // Through i64, whose conversions from and to f64 are single instructions (those of
        // usize are not); the values are the same, in 0..size.
        let x = (u as i64).min(self.width as i64 - 2);
        let y = (v as i64).min(self.height as i64 - 2);
        let (fx, fy) = (u - x as f64, v - y as f64);
        let (at, w) = (y as usize * self.width + x as usize, self.width);
        // The cell's four pixels in one slice: one bounds check, not four.
        let cell = &self.values[at..at + w + 2];
        let value = |i: usize| f64::from(cell[i]);
        let top = value(0) + fx * (value(1) - value(0));
        let below = value(w) + fx * (value(w + 1) - value(w));
        (top + fy * (below - top), at)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One ray's samples into `profile`, and its span.
    fn sample_ray(
        plane: &ChannelPlane,
        centre: (f64, f64),
        angle: f64,
        step: f64,
        profile: &mut Vec<f64>,
    ) -> RaySpan {
        let mut spans = Vec::new();
        profile.clear();
        plane.sample_rays(centre, &[angle], step, profile, &mut spans);
        spans[0].0
    }

    #[test]
    fn bilinear_samples_reproduce_a_linear_image_and_stay_inside() {
        let (w, h) = (7, 5);
        let values = (0..w * h)
            .map(|i| 2.0 * (i % w) as f64 + 10.0 * (i / w) as f64)
            .collect();
        let plane = ChannelPlane::from_values(w, h, values);
        let mut profile = Vec::new();
        let angle = 30f64.to_radians();
        let span = sample_ray(&plane, (1.5, 3.25), angle, 0.5, &mut profile);
        assert!(!profile.is_empty());
        for (j, value) in profile.iter().enumerate() {
            let r = span.first + j as f64 * 0.5;
            let (u, v) = (1.5 + r * angle.cos(), 3.25 - r * angle.sin());
            assert!(
                (0.0..=6.0).contains(&u) && (0.0..=4.0).contains(&v),
                "{u},{v}"
            );
            assert!((value - (2.0 * u + 10.0 * v)).abs() < 1e-9);
        }
        // The ray leaves through the last column, u = 6, at r = 4.5 / cos 30 = 5.196 (before
        // the top edge at 6.5): samples at 0.5, 1.0, ..., 5.0.
        assert!((span.exit.unwrap() - 4.5 / angle.cos()).abs() < 1e-9);
        assert_eq!((span.first, profile.len()), (0.5, 10));
        // A ray pointing away from an image it starts outside of never enters it.
        let away = sample_ray(&plane, (-5.0, 2.0), std::f64::consts::PI, 1.0, &mut profile);
        assert_eq!((away.exit, profile.len()), (None, 0));
        // Along the last column exactly.
        let edge = sample_ray(
            &plane,
            (6.0, 0.0),
            -std::f64::consts::FRAC_PI_2,
            1.0,
            &mut profile,
        );
        assert_eq!(profile, vec![22.0, 32.0, 42.0, 52.0]);
        assert_eq!(edge.first, 1.0);
    }

    #[test]
    fn rays_sampled_together_are_the_rays_sampled_one_by_one() {
        // A textured plane with clipped pixels; rays from inside and from outside the image,
        // of different lengths, one that misses it.
        let (w, h) = (23, 17);
        let values: Vec<f32> = (0..w * h)
            .map(|i| ((i * 37 % 101) as f32) * 2.5 + (i / w) as f32)
            .collect();
        // Row 3 is never clipped (its level is None), the others at 240.
        let levels: Vec<Option<f64>> = (0..h).map(|y| (y != 3).then_some(240.0)).collect();
        let clipped_pixel =
            |x: usize, y: usize| levels[y].is_some_and(|l| f64::from(values[y * w + x]) >= l);
        // Each sample's clipping by its four pixels, as the clip level of its ray is defined.
        let expected_clip_level =
            |centre: (f64, f64), angle: f64, span: &RaySpan, profile: &[f64]| {
                let (sin, cos) = f64::sin_cos(angle);
                profile
                    .iter()
                    .enumerate()
                    .filter(|&(j, _)| {
                        let r = span.first + j as f64 * 0.7;
                        let u = (centre.0 + r * cos).clamp(0.0, (w - 1) as f64);
                        let v = (centre.1 - r * sin).clamp(0.0, (h - 1) as f64);
                        let (x, y) = ((u as usize).min(w - 2), (v as usize).min(h - 2));
                        clipped_pixel(x, y)
                            || clipped_pixel(x + 1, y)
                            || clipped_pixel(x, y + 1)
                            || clipped_pixel(x + 1, y + 1)
                    })
                    .map(|(_, &value)| value)
                    .reduce(f64::min)
            };
        let plane = ChannelPlane::with_levels(w, h, values.clone(), &levels);
        for centre in [(11.3, 8.6), (-4.0, 3.0)] {
            let angles: Vec<f64> = (0..40).map(|k| f64::from(k) * 0.157).collect();
            let (mut together, mut spans) = (Vec::new(), Vec::new());
            plane.sample_rays(centre, &angles, 0.7, &mut together, &mut spans);
            assert_eq!(spans.len(), angles.len());
            let mut one = Vec::new();
            let mut clipped_rays = 0;
            for (&angle, (span, range)) in angles.iter().zip(&spans) {
                assert_eq!(sample_ray(&plane, centre, angle, 0.7, &mut one), *span);
                assert_eq!(one[..], together[range.clone()]);
                assert_eq!(
                    span.clip_level,
                    expected_clip_level(centre, angle, span, &one),
                    "angle {angle}"
                );
                clipped_rays += usize::from(span.clip_level.is_some());
            }
            assert!(clipped_rays > 0, "the test should cross clipped pixels");
            assert!(spans.iter().any(|(s, _)| s.exit.is_none()) == (centre.0 < 0.0));
        }
    }
}
