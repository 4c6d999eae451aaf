//! Stripe images whose centre per row is known exactly.
//!
//! # Conventions
//!
//! - **Pixel coordinates**: pixel `(0, 0)` is the *centre* of the top-left pixel, `u` to the
//!   right (columns), `v` down (rows). Column `i` covers `u` in `[i - 0.5, i + 0.5]`. A stripe
//!   centre is a `u` coordinate in these units.
//! - **Intensities** are in digital numbers (DN) of a chosen full scale
//!   ([`StripeStyle::full_scale`], 255 by default, so amplitudes and noise read as 8-bit DN).
//!   The encoders map `[0, full_scale]` onto each format's range.
//! - **Beam profile**: the laser line's cross-section is a Gaussian of peak `amplitude` and
//!   standard deviation `sigma_px`, `A exp(-(u - c)^2 / (2 sigma^2))`, so that one row sums to
//!   `A sqrt(2 pi) sigma`.
//!
//! # Pixel integration: along `u`, with the profile constant along `v`
//!
//! Each pixel's value is the profile integrated *exactly* (through `erf`/`erfc`) over the pixel's
//! width in `u`, and taken constant over the pixel's height in `v`, with the centre evaluated at
//! the row's centre `v = row`. Why not integrate along `v` too: a line of local slope `s`
//! (px per row) integrated over a pixel's height is the same `erf` profile convolved with a box of
//! width `|s|` across `u` — still symmetric about `centre(row)`, so no detector's centre moves;
//! only the width grows, by a variance of `s^2 / 12` (8e-4 px^2 at `s = 0.1`, against `sigma^2 >=
//! 1`). Curvature `k` moves the row's mean centre by `k / 12` px (1e-5 px at `k = 1e-4`), which no
//! detector resolves. In exchange every row of a 2-D image is *exactly* the 1-D profile of
//! [`stripe_profile`] at `centre(row)`, so bias tables from the 1-D function carry over to
//! the images, and the truth is unambiguous: `centre(row)` is the centre of the row's light.
//!
//! # API
//!
//! - 1-D: [`pixel_integrated_gaussian`] (one pixel), [`stripe_profile`] (a row, pixel-integrated),
//!   [`sampled_stripe_profile`] (a row, point-sampled, for comparison with sampled-Gaussian
//!   figures in the literature).
//! - 2-D: [`render_stripe`] renders one [`RgbRaster`] from a slice of per-row centres (`None` =
//!   no laser in that row) and a [`StripeStyle`] (width, amplitude, background and its
//!   [`BackgroundTexture`], shot and read noise, clipping at full scale, speckle, a
//!   [`Reflection`], crosstalk of the red laser into green and blue). [`StripeLine`] gives
//!   centres `x0 + slope t + curvature t^2` with `t = row - height / 2`.
//! - Sets: [`StripeSet`] draws a random, seeded [`StripeLine`] per image index and renders it
//!   ([`StripeSet::render`], sequential); [`par_render_set`] maps a function over many indices with
//!   rayon, in index order, with output identical for any thread count because each image's
//!   random stream depends only on `(seed, index)`.
//! - Files: [`encode_raster`] turns a raster into the bytes of an [`ImageFormat`] (8-bit PNG,
//!   16-bit PNG, JPEG, BMP, OpenEXR f32); write them atomically with
//!   `laserprof_cli::write_atomic`. [`write_truth_csv`] writes `file,row,centre`.
//!
//! # Noise model
//!
//! For each pixel and channel, the noise-free signal `S` (DN) gets Gaussian noise of variance
//! `read_noise^2 + shot_noise_gain * S`: read noise plus shot noise in its Gaussian (large-count)
//! form, where `shot_noise_gain` is DN per photo-electron, so a signal of `S` DN holds `S / gain`
//! electrons. Speckle multiplies the laser light (stripe and reflection, not the ambient
//! background) by an independent Gamma-distributed factor per pixel with mean 1 and standard
//! deviation `speckle_contrast` (the law of fully developed speckle integrated over
//! `1 / contrast^2` grains). The result is clipped to `[0, full_scale]`: an amplitude above full
//! scale gives a flat-topped, saturated stripe.
//!
//! ```
//! use laserprof_sim::stripes::{render_stripe, StripeLine, StripeStyle, encode_raster, ImageFormat};
//! let line = StripeLine { x0: 100.25, slope: 0.02, curvature: 0.0 };
//! let centres = line.centres(48);
//! let style = StripeStyle { sigma_px: 2.0, amplitude: 200.0, background: 10.0, ..StripeStyle::default() };
//! let raster = render_stripe(200, 48, &centres, &style, 7).unwrap();
//! // Row 24 is the middle row, t = 0: its centre is x0.
//! assert_eq!(centres[24], Some(100.25));
//! let row = raster.channel_row(0, 24);
//! let peak = (0..200).max_by(|&a, &b| row[a].total_cmp(&row[b])).unwrap();
//! assert_eq!(peak, 100);
//! let png = encode_raster(&raster, ImageFormat::Png8).unwrap();
//! assert_eq!(&png[1..4], b"PNG");
//! ```

use std::f64::consts::{PI, SQRT_2};
use std::io::{Cursor, Write};
use std::ops::Range;

use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Gamma, StandardNormal};
use rayon::prelude::*;
use statrs::function::erf::{erf, erfc};

use crate::SimError;

/// Beyond `PROFILE_WINDOW_SIGMAS * sigma + 1` px from the centre the renderer leaves the beam out:
/// the neglected light there is below `erfc(12 / sqrt 2) ~ 2e-33` of the row's total.
pub const PROFILE_WINDOW_SIGMAS: f64 = 12.0;

/// Largest width or height [`render_stripe`] accepts (the 16-bit PNG and EXR limits are far
/// beyond; this keeps a typo from allocating gigabytes).
pub const MAX_SIDE_PX: usize = 16_384;

/// The integral of `exp(-x^2 / (2 sigma^2))` over one pixel, `x` in `[offset - 0.5, offset + 0.5]`,
/// where `offset` is the pixel's centre minus the stripe's centre (px).
///
/// Computed from `erf` where the pixel straddles the centre and from differences of `erfc` in the
/// tails, so that the relative accuracy stays near 1e-15 even far from the centre (a difference
/// of two `erf` values near 1 would lose it). The result is exactly symmetric:
/// `pixel_integrated_gaussian(-d, s) == pixel_integrated_gaussian(d, s)` bit for bit. Returns NaN
/// when `sigma` is not positive and finite.
pub fn pixel_integrated_gaussian(offset: f64, sigma: f64) -> f64 {
    if !(sigma > 0.0 && sigma.is_finite()) {
        return f64::NAN;
    }
    let scale = sigma * SQRT_2;
    let lo = (offset - 0.5) / scale;
    let hi = (offset + 0.5) / scale;
    let erf_difference = if lo >= 0.0 {
        erfc(lo) - erfc(hi)
    } else if hi <= 0.0 {
        erfc(-hi) - erfc(-lo)
    } else {
        // Both terms positive; the sum is commutative, which keeps the mirror case bit-identical.
        erf(hi) + erf(-lo)
    };
    // integral = sigma sqrt(pi / 2) (erf(hi) - erf(lo)).
    sigma * (PI / 2.0).sqrt() * erf_difference
}

/// One row of a pixel-integrated Gaussian stripe: sample `i` is
/// `background + amplitude * integral over [i - 0.5, i + 0.5] of exp(-(x - centre)^2 / (2 sigma^2))`.
///
/// Every sample is computed (no truncation), so the samples sum to
/// `len * background + amplitude * sqrt(2 pi) * sigma` less the light outside the row's ends.
///
/// # Errors
/// [`SimError::InvalidParameter`] when `sigma` is not positive and finite, or `centre`,
/// `amplitude` or `background` is not finite.
pub fn stripe_profile(
    len: usize,
    centre: f64,
    sigma: f64,
    amplitude: f64,
    background: f64,
) -> Result<Vec<f64>, SimError> {
    check_profile_parameters(centre, sigma, amplitude, background)?;
    Ok((0..len)
        .map(|i| background + amplitude * pixel_integrated_gaussian(i as f64 - centre, sigma))
        .collect())
}

/// One row of a point-sampled Gaussian stripe: sample `i` is
/// `background + amplitude * exp(-(i - centre)^2 / (2 sigma^2))`.
///
/// Not what a camera sees (see [`stripe_profile`]); provided because published bias figures for
/// sub-pixel detectors are often for sampled Gaussians.
///
/// # Errors
/// As [`stripe_profile`].
pub fn sampled_stripe_profile(
    len: usize,
    centre: f64,
    sigma: f64,
    amplitude: f64,
    background: f64,
) -> Result<Vec<f64>, SimError> {
    check_profile_parameters(centre, sigma, amplitude, background)?;
    Ok((0..len)
        .map(|i| {
            let d = i as f64 - centre;
            background + amplitude * (-d * d / (2.0 * sigma * sigma)).exp()
        })
        .collect())
}

fn check_profile_parameters(
    centre: f64,
    sigma: f64,
    amplitude: f64,
    background: f64,
) -> Result<(), SimError> {
    check_positive("sigma", sigma)?;
    check_finite("centre", centre)?;
    check_finite("amplitude", amplitude)?;
    check_finite("background", background)
}

fn check_finite(name: &str, value: f64) -> Result<(), SimError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(SimError::InvalidParameter(format!(
            "{name} = {value}: expected a finite number"
        )))
    }
}

fn check_positive(name: &str, value: f64) -> Result<(), SimError> {
    if value > 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(SimError::InvalidParameter(format!(
            "{name} = {value}: expected a positive finite number"
        )))
    }
}

fn check_non_negative(name: &str, value: f64) -> Result<(), SimError> {
    if value >= 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(SimError::InvalidParameter(format!(
            "{name} = {value}: expected a finite number >= 0"
        )))
    }
}

/// A laser line whose centre column is a quadratic in the row:
/// `centre(row) = x0 + slope * t + curvature * t^2`, `t = row - height / 2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StripeLine {
    /// Centre column (px) at the middle row, `row = height / 2`.
    pub x0: f64,
    /// Columns per row (px/px); 0 is a vertical line.
    pub slope: f64,
    /// Columns per row squared (px/px^2).
    pub curvature: f64,
}

impl StripeLine {
    /// The centre column of `row` in an image `height` rows tall.
    pub fn centre(&self, row: usize, height: usize) -> f64 {
        let t = row as f64 - height as f64 / 2.0;
        self.x0 + self.slope * t + self.curvature * t * t
    }

    /// The centre of every row of an image `height` rows tall (all `Some`).
    pub fn centres(&self, height: usize) -> Vec<Option<f64>> {
        (0..height).map(|row| Some(self.centre(row, height))).collect()
    }
}

/// A smooth background texture: the mean of three plane cosine waves with random directions,
/// phases and wavelengths (0.7 to 1.4 times `wavelength_px`), scaled to `amplitude`, so it spans
/// at most `+/- amplitude` DN around the background level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BackgroundTexture {
    /// Peak deviation from the background level (DN).
    pub amplitude: f64,
    /// Typical wavelength (px); a few hundred gives gentle shading.
    pub wavelength_px: f64,
}

/// A spurious secondary stripe (a reflection): a weaker copy of the laser line, offset across the
/// rows, over a band of rows. It is not part of the truth.
#[derive(Debug, Clone, PartialEq)]
pub struct Reflection {
    /// Offset of the reflection's centre from the stripe's centre (px, + is to the right).
    pub offset_px: f64,
    /// Its amplitude as a fraction of the stripe's amplitude.
    pub relative_amplitude: f64,
    /// Its beam standard deviation (px).
    pub sigma_px: f64,
    /// The rows where it appears (rows past the image's end are ignored); only rows where the
    /// stripe itself is present get a reflection.
    pub rows: Range<usize>,
}

/// How a stripe image looks: everything but the stripe's centres.
#[derive(Debug, Clone, PartialEq)]
pub struct StripeStyle {
    /// Beam standard deviation across the line (px).
    pub sigma_px: f64,
    /// Peak of the continuous beam profile (DN), before speckle and clipping.
    pub amplitude: f64,
    /// Ambient level in every channel (DN).
    pub background: f64,
    /// Smooth shading added to the ambient level, if any.
    pub texture: Option<BackgroundTexture>,
    /// Saturation level (DN): values are clipped to `[0, full_scale]`; the encoders map it to the
    /// format's maximum (255, 65535).
    pub full_scale: f64,
    /// Shot noise: DN per photo-electron (noise variance `gain * signal`); 0 disables it.
    pub shot_noise_gain: f64,
    /// Read noise standard deviation (DN); 0 disables it.
    pub read_noise: f64,
    /// Speckle contrast: the standard deviation of the multiplicative speckle factor (mean 1) on
    /// the laser light; 0 disables it.
    pub speckle_contrast: f64,
    /// A spurious secondary stripe, if any.
    pub reflection: Option<Reflection>,
    /// Fraction of the (red) laser light that reaches the green channel.
    pub crosstalk_green: f64,
    /// Fraction of the (red) laser light that reaches the blue channel.
    pub crosstalk_blue: f64,
}

impl Default for StripeStyle {
    /// A clean, noise-free 8-bit stripe: sigma 2 px, amplitude 200, background 10, no texture,
    /// noise, speckle, reflection or crosstalk.
    fn default() -> Self {
        Self {
            sigma_px: 2.0,
            amplitude: 200.0,
            background: 10.0,
            texture: None,
            full_scale: 255.0,
            shot_noise_gain: 0.0,
            read_noise: 0.0,
            speckle_contrast: 0.0,
            reflection: None,
            crosstalk_green: 0.0,
            crosstalk_blue: 0.0,
        }
    }
}

impl StripeStyle {
    /// Checks every field.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] naming the first field out of range.
    pub fn validate(&self) -> Result<(), SimError> {
        check_positive("sigma_px", self.sigma_px)?;
        check_non_negative("amplitude", self.amplitude)?;
        check_finite("background", self.background)?;
        check_positive("full_scale", self.full_scale)?;
        check_non_negative("shot_noise_gain", self.shot_noise_gain)?;
        check_non_negative("read_noise", self.read_noise)?;
        check_non_negative("speckle_contrast", self.speckle_contrast)?;
        check_non_negative("crosstalk_green", self.crosstalk_green)?;
        check_non_negative("crosstalk_blue", self.crosstalk_blue)?;
        if let Some(texture) = &self.texture {
            check_non_negative("texture amplitude", texture.amplitude)?;
            check_positive("texture wavelength_px", texture.wavelength_px)?;
        }
        if let Some(reflection) = &self.reflection {
            check_finite("reflection offset_px", reflection.offset_px)?;
            check_non_negative(
                "reflection relative_amplitude",
                reflection.relative_amplitude,
            )?;
            check_positive("reflection sigma_px", reflection.sigma_px)?;
        }
        Ok(())
    }
}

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

fn check_size(width: usize, height: usize) -> Result<(), SimError> {
    if (1..=MAX_SIDE_PX).contains(&width) && (1..=MAX_SIDE_PX).contains(&height) {
        Ok(())
    } else {
        Err(SimError::InvalidParameter(format!(
            "image size {width}x{height}: expected each side in 1..={MAX_SIDE_PX}"
        )))
    }
}

/// One plane wave of the background texture, `cos(ku u + kv v + phase)`.
struct TextureWave {
    ku: f64,
    kv: f64,
    phase: f64,
}

/// Renders a stripe image: the laser line's centre in row `v` is `centres[v]` (`None`: no laser
/// in that row), its look is `style`, its noise stream is `ChaCha8Rng::seed_from_u64(seed)`.
///
/// See the module documentation for the pixel-integration, noise and clipping model. The same
/// arguments give the same raster on every platform.
///
/// # Errors
/// [`SimError::InvalidParameter`] when the size is out of range, `centres.len() != height`, a
/// centre is not finite, or the style is invalid ([`StripeStyle::validate`]).
pub fn render_stripe(
    width: usize,
    height: usize,
    centres: &[Option<f64>],
    style: &StripeStyle,
    seed: u64,
) -> Result<RgbRaster, SimError> {
    check_size(width, height)?;
    style.validate()?;
    if centres.len() != height {
        return Err(SimError::InvalidParameter(format!(
            "{} centres for an image of {height} rows: expected one per row",
            centres.len()
        )));
    }
    if let Some(row) = centres.iter().position(|c| c.is_some_and(|c| !c.is_finite())) {
        return Err(SimError::InvalidParameter(format!(
            "centre of row {row} is not finite"
        )));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let waves = texture_waves(style.texture.as_ref(), &mut rng);
    let speckle = if style.speckle_contrast > 0.0 {
        let c2 = style.speckle_contrast * style.speckle_contrast;
        Some(Gamma::new(1.0 / c2, c2).map_err(|e| {
            SimError::InvalidParameter(format!(
                "speckle_contrast = {}: {e}",
                style.speckle_contrast
            ))
        })?)
    } else {
        None
    };
    let texture_amplitude = style.texture.map_or(0.0, |t| t.amplitude);
    // Texture by rows of cos/sin tables: cos(a + b) = cos a cos b - sin a sin b keeps the
    // per-pixel cost to a few multiplications.
    let wave_u: Vec<Vec<(f64, f64)>> = waves
        .iter()
        .map(|w| (0..width).map(|u| (w.ku * u as f64).sin_cos()).collect())
        .collect();

    let mut raster = RgbRaster::filled(width, height, style.full_scale, 0.0)?;
    let mut laser = vec![0.0; width];
    let crosstalk = [1.0, style.crosstalk_green, style.crosstalk_blue];
    let noisy = style.read_noise > 0.0 || style.shot_noise_gain > 0.0;
    let read_variance = style.read_noise * style.read_noise;
    for (v, centre) in centres.iter().enumerate() {
        laser.fill(0.0);
        let mut lit = 0..0;
        if let Some(c) = *centre {
            lit = add_beam(&mut laser, c, style.sigma_px, style.amplitude);
            if let Some(r) = &style.reflection
                && r.rows.contains(&v)
            {
                let reflected = add_beam(
                    &mut laser,
                    c + r.offset_px,
                    r.sigma_px,
                    style.amplitude * r.relative_amplitude,
                );
                lit = union(lit, reflected);
            }
            if let Some(gamma) = &speckle {
                for value in &mut laser[lit.clone()] {
                    *value *= gamma.sample(&mut rng);
                }
            }
        }
        let wave_v: Vec<(f64, f64)> = waves
            .iter()
            .map(|w| (w.kv * v as f64 + w.phase).sin_cos())
            .collect();
        let row = &mut raster.data[v * width * 3..(v + 1) * width * 3];
        for (u, pixel) in row.chunks_exact_mut(3).enumerate() {
            let mut ambient = style.background;
            if !waves.is_empty() {
                let sum: f64 = wave_u
                    .iter()
                    .zip(&wave_v)
                    .map(|(wu, &(sin_b, cos_b))| {
                        let (sin_a, cos_a) = wu[u];
                        cos_a * cos_b - sin_a * sin_b
                    })
                    .sum();
                ambient += texture_amplitude * sum / waves.len() as f64;
            }
            for (sample, gain) in pixel.iter_mut().zip(crosstalk) {
                let mut s = ambient + gain * laser[u];
                if noisy {
                    let variance = read_variance + style.shot_noise_gain * s.max(0.0);
                    let z: f64 = StandardNormal.sample(&mut rng);
                    s += variance.sqrt() * z;
                }
                *sample = s.clamp(0.0, style.full_scale);
            }
        }
    }
    Ok(raster)
}

fn texture_waves(texture: Option<&BackgroundTexture>, rng: &mut ChaCha8Rng) -> Vec<TextureWave> {
    let Some(texture) = texture else {
        return Vec::new();
    };
    (0..3)
        .map(|_| {
            let direction = rng.random_range(0.0..2.0 * PI);
            let wavelength = texture.wavelength_px * rng.random_range(0.7..1.4);
            let k = 2.0 * PI / wavelength;
            TextureWave {
                ku: k * direction.cos(),
                kv: k * direction.sin(),
                phase: rng.random_range(0.0..2.0 * PI),
            }
        })
        .collect()
}

/// Adds `amplitude * pixel_integrated_gaussian(u - centre, sigma)` to `row` over the window where
/// it is not negligible; returns that window.
fn add_beam(row: &mut [f64], centre: f64, sigma: f64, amplitude: f64) -> Range<usize> {
    let reach = PROFILE_WINDOW_SIGMAS * sigma + 1.0;
    let lo = (centre - reach).ceil().max(0.0);
    let hi = (centre + reach).floor() + 1.0;
    if hi <= 0.0 || lo >= row.len() as f64 {
        return 0..0;
    }
    // Both bounds are now within [0, len] and integral-valued.
    let range = lo as usize..(hi as usize).min(row.len());
    for (u, value) in row.iter_mut().enumerate().take(range.end).skip(range.start) {
        *value += amplitude * pixel_integrated_gaussian(u as f64 - centre, sigma);
    }
    range
}

fn union(a: Range<usize>, b: Range<usize>) -> Range<usize> {
    if a.is_empty() {
        b
    } else if b.is_empty() {
        a
    } else {
        a.start.min(b.start)..a.end.max(b.end)
    }
}

/// A seeded family of stripe images: image `index` gets a line with `x0`, `slope` and
/// `curvature` drawn uniformly from the ranges, from a random stream that depends only on
/// `(seed, index)` (ChaCha8 seeded with `seed`, stream `index`).
#[derive(Debug, Clone, PartialEq)]
pub struct StripeSet {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Range of the centre column at the middle row (px); an empty range (`a..a`) fixes it.
    pub x0_px: Range<f64>,
    /// Range of the slope (px per row).
    pub slope: Range<f64>,
    /// Range of the curvature (px per row^2).
    pub curvature: Range<f64>,
    /// The look of every image.
    pub style: StripeStyle,
    /// The set's seed.
    pub seed: u64,
}

/// One rendered image of a [`StripeSet`] with its truth.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderedStripe {
    /// The image's index in the set.
    pub index: usize,
    /// The line drawn for it.
    pub line: StripeLine,
    /// The true centre of every row.
    pub centres: Vec<Option<f64>>,
    /// The image.
    pub raster: RgbRaster,
}

impl RenderedStripe {
    /// The truth rows `(row, centre)`: rows whose stripe centre lies inside the image
    /// (`-0.5 <= centre <= width - 0.5`).
    pub fn truth(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        let right = self.raster.width() as f64 - 0.5;
        self.centres.iter().enumerate().filter_map(move |(row, c)| {
            c.filter(|&c| (-0.5..=right).contains(&c))
                .map(|c| (row, c))
        })
    }
}

fn draw(rng: &mut ChaCha8Rng, range: &Range<f64>) -> f64 {
    if range.is_empty() {
        range.start
    } else {
        rng.random_range(range.clone())
    }
}

impl StripeSet {
    /// Checks the size, ranges and style.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] naming what is out of range.
    pub fn validate(&self) -> Result<(), SimError> {
        check_size(self.width, self.height)?;
        for (name, range) in [
            ("x0_px", &self.x0_px),
            ("slope", &self.slope),
            ("curvature", &self.curvature),
        ] {
            check_finite(name, range.start)?;
            check_finite(name, range.end)?;
            if range.end < range.start {
                return Err(SimError::InvalidParameter(format!(
                    "{name} range {}..{}: expected start <= end",
                    range.start, range.end
                )));
            }
        }
        self.style.validate()
    }

    /// The line of image `index` and the seed of its noise.
    pub fn line(&self, index: usize) -> (StripeLine, u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(index as u64);
        let line = StripeLine {
            x0: draw(&mut rng, &self.x0_px),
            slope: draw(&mut rng, &self.slope),
            curvature: draw(&mut rng, &self.curvature),
        };
        (line, rng.next_u64())
    }

    /// Renders image `index` (the sequential building block of [`par_render_set`]).
    ///
    /// # Errors
    /// As [`StripeSet::validate`].
    pub fn render(&self, index: usize) -> Result<RenderedStripe, SimError> {
        self.validate()?;
        let (line, noise_seed) = self.line(index);
        let centres = line.centres(self.height);
        let raster = render_stripe(self.width, self.height, &centres, &self.style, noise_seed)?;
        Ok(RenderedStripe {
            index,
            line,
            centres,
            raster,
        })
    }
}

/// Renders images `indices` of `set` in parallel (rayon) and maps each through `each` (encode,
/// write, keep the truth ...), returning the results in index order. Each image depends only on
/// `(set, index)`, so the output is the same for any thread count; at most one raster per rayon
/// thread is alive at a time when `each` drops it.
pub fn par_render_set<T, F>(set: &StripeSet, indices: Range<usize>, each: F) -> Vec<T>
where
    T: Send,
    F: Fn(usize, Result<RenderedStripe, SimError>) -> T + Sync + Send,
{
    indices
        .into_par_iter()
        .map(|index| each(index, set.render(index)))
        .collect()
}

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

/// Encodes a raster as the bytes of an image file.
///
/// # Errors
/// [`SimError::InvalidParameter`] for a JPEG quality outside 1..=100; [`SimError::Encode`] when
/// the encoder fails.
pub fn encode_raster(raster: &RgbRaster, format: ImageFormat) -> Result<Vec<u8>, SimError> {
    let (w, h, fs) = (raster.width, raster.height, raster.full_scale);
    let dims = (
        u32::try_from(w).map_err(|e| encode_error(format, e))?,
        u32::try_from(h).map_err(|e| encode_error(format, e))?,
    );
    let mut out = Cursor::new(Vec::new());
    match format {
        ImageFormat::Png8 | ImageFormat::Bmp | ImageFormat::Jpeg { .. } => {
            let bytes: Vec<u8> = raster
                .data
                .iter()
                .map(|&x| quantise(x, fs, 255))
                .collect();
            let buffer = image::RgbImage::from_raw(dims.0, dims.1, bytes)
                .ok_or_else(|| encode_error(format, "buffer size"))?;
            match format {
                ImageFormat::Jpeg { quality } => {
                    if !(1..=100).contains(&quality) {
                        return Err(SimError::InvalidParameter(format!(
                            "JPEG quality {quality}: expected 1..=100"
                        )));
                    }
                    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, quality)
                        .encode_image(&buffer)
                        .map_err(|e| encode_error(format, e))?;
                }
                ImageFormat::Bmp => buffer
                    .write_to(&mut out, image::ImageFormat::Bmp)
                    .map_err(|e| encode_error(format, e))?,
                _ => buffer
                    .write_to(&mut out, image::ImageFormat::Png)
                    .map_err(|e| encode_error(format, e))?,
            }
        }
        ImageFormat::Png16 => {
            let words: Vec<u16> = raster
                .data
                .iter()
                .map(|&x| quantise(x, fs, 65_535))
                .collect();
            let buffer = image::ImageBuffer::<image::Rgb<u16>, _>::from_raw(dims.0, dims.1, words)
                .ok_or_else(|| encode_error(format, "buffer size"))?;
            buffer
                .write_to(&mut out, image::ImageFormat::Png)
                .map_err(|e| encode_error(format, e))?;
        }
        ImageFormat::Exr => {
            use exr::prelude::{Encoding, Image, SpecificChannels, Vec2, WritableImage};
            let data = &raster.data;
            let channels = SpecificChannels::rgb(|Vec2(u, v): Vec2<usize>| {
                let i = (v * w + u) * 3;
                (data[i] as f32, data[i + 1] as f32, data[i + 2] as f32)
            });
            Image::from_encoded_channels((w, h), Encoding::SMALL_LOSSLESS, channels)
                .write()
                .to_buffered(&mut out)
                .map_err(|e| encode_error(format, e))?;
        }
    }
    Ok(out.into_inner())
}

/// Writes a truth table `file,row,centre` (header row first), centres in the shortest decimal
/// form that reads back to the same `f64`.
///
/// # Errors
/// [`SimError::Io`] (with an empty path: the caller knows the file) when writing fails.
pub fn write_truth_csv<'a, W: Write>(
    writer: W,
    rows: impl IntoIterator<Item = (&'a str, usize, f64)>,
) -> Result<(), SimError> {
    let io_error = |source: std::io::Error| SimError::Io {
        path: std::path::PathBuf::new(),
        source,
    };
    let mut csv = csv::Writer::from_writer(writer);
    csv.write_record(["file", "row", "centre"])
        .map_err(|e| io_error(e.into()))?;
    for (file, row, centre) in rows {
        csv.write_record([file, &row.to_string(), &centre.to_string()])
            .map_err(|e| io_error(e.into()))?;
    }
    csv.flush().map_err(io_error)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profile_sums_to_amplitude_sqrt_two_pi_sigma() {
        for &(sigma, centre) in &[(0.5, 40.3), (1.0, 50.0), (1.5, 49.77), (3.0, 60.5)] {
            let p = stripe_profile(120, centre, sigma, 200.0, 0.0).unwrap();
            let sum: f64 = p.iter().sum();
            let expected = 200.0 * (2.0 * PI).sqrt() * sigma;
            assert!(
                (sum - expected).abs() <= 1e-13 * expected,
                "sigma {sigma}: sum {sum} vs {expected}"
            );
        }
    }

    #[test]
    fn pixel_integral_is_exactly_symmetric() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..10_000 {
            let d: f64 = rng.random_range(-40.0..40.0);
            let s: f64 = rng.random_range(0.3..5.0);
            assert_eq!(
                pixel_integrated_gaussian(d, s).to_bits(),
                pixel_integrated_gaussian(-d, s).to_bits(),
                "d {d} sigma {s}"
            );
        }
        // A profile centred on a pixel or between two mirrors bit for bit.
        for centre in [30.0, 30.5] {
            let p = stripe_profile(62, centre, 1.7, 100.0, 5.0).unwrap();
            let mirror = (2.0 * centre) as usize;
            for i in 0..=mirror {
                assert_eq!(p[i], p[mirror - i], "centre {centre}, pixel {i}");
            }
        }
    }

    #[test]
    fn bad_parameters_are_errors() {
        assert!(stripe_profile(5, 2.0, 0.0, 1.0, 0.0).is_err());
        assert!(stripe_profile(5, f64::NAN, 1.0, 1.0, 0.0).is_err());
        assert!(pixel_integrated_gaussian(0.0, -1.0).is_nan());
        let style = StripeStyle::default();
        assert!(render_stripe(10, 4, &[Some(1.0); 3], &style, 0).is_err());
        assert!(render_stripe(0, 4, &[], &style, 0).is_err());
        assert!(render_stripe(10, 2, &[Some(1.0), Some(f64::INFINITY)], &style, 0).is_err());
        let bad = StripeStyle {
            read_noise: -1.0,
            ..StripeStyle::default()
        };
        let err = render_stripe(10, 1, &[None], &bad, 0).unwrap_err();
        assert!(err.to_string().contains("read_noise"), "{err}");
    }
}
