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

use libm::{erf, erfc};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Gamma, StandardNormal};
use rayon::prelude::*;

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
/// of two `erf` values near 1 would lose it). `erf`/`erfc` are `libm`'s (fdlibm, under 1 ulp);
/// `statrs` 0.19's `erf` was measured off by up to 5e-11 relative for arguments above 0.5, too
/// coarse for 0.001-px bias work. The result is exactly symmetric:
/// `pixel_integrated_gaussian(-d, s) == pixel_integrated_gaussian(d, s)` bit for bit. Returns NaN
/// when `sigma` is not positive and finite.
pub fn pixel_integrated_gaussian(offset: f64, sigma: f64) -> f64 {
    if !(sigma > 0.0 && sigma.is_finite()) {
        return f64::NAN;
    }
    let scale = sigma * SQRT_2;
    let lo = (offset - 0.5) / scale;
    let hi = (offset + 0.5) / scale;
    // In the tails (both ends beyond 0.5 on one side) a difference of erfc keeps the relative
    // accuracy; nearer the centre erf is the better-conditioned of the two.
    let erf_difference = if lo >= 0.5 {
        erfc(lo) - erfc(hi)
    } else if hi <= -0.5 {
        erfc(-hi) - erfc(-lo)
    } else {
        // erf is exactly odd and the sum commutative: the mirror pixel gives the same bits.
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
        (0..height)
            .map(|row| Some(self.centre(row, height)))
            .collect()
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
    if let Some(row) = centres
        .iter()
        .position(|c| c.is_some_and(|c| !c.is_finite()))
    {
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
            c.filter(|&c| (-0.5..=right).contains(&c)).map(|c| (row, c))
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
            let bytes: Vec<u8> = raster.data.iter().map(|&x| quantise(x, fs, 255)).collect();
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
            // Run-length tiles: ZIP took ~10x longer on noisy floats for little size gain.
            let channels = SpecificChannels::rgb(|Vec2(u, v): Vec2<usize>| {
                let i = (v * w + u) * 3;
                (data[i] as f32, data[i + 1] as f32, data[i + 2] as f32)
            });
            Image::from_encoded_channels((w, h), Encoding::FAST_LOSSLESS, channels)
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

    /// Relative error of `pixel_integrated_gaussian` against 50-digit mpmath values, within
    /// `4e-16 (1 + 2 x^2)`, `x = (|d| + 0.5) / (sigma sqrt 2)`: a couple of ulp, times the
    /// condition number `~2 x^2` of `erfc(x)` in the tails, where the argument's own rounding
    /// dominates. Measured: at most 3.5e-16 where x < 1, and within
    /// 3e-16 (1 + 2 x^2) everywhere (1.4e-14 at d = 17.3, sigma = 1.5, a value of 1e-28).
    #[test]
    fn pixel_integral_matches_high_precision_reference() {
        let table = include_str!("../fixtures/stripes/pixel_integral_mpmath.csv");
        let mut checked = 0;
        for line in table.lines().skip(1) {
            let f: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
            let (d, sigma, reference) = (f[0], f[1], f[2]);
            let got = pixel_integrated_gaussian(d, sigma);
            let rel = ((got - reference) / reference).abs();
            let x = (d.abs() + 0.5) / (sigma * SQRT_2);
            let tol = 4e-16 * (1.0 + 2.0 * x * x);
            assert!(
                rel <= tol,
                "d {d} sigma {sigma}: {got:e} vs {reference:e} (rel {rel:e})"
            );
            checked += 1;
        }
        assert!(checked > 90);
    }

    fn wide_style(sigma_px: f64) -> StripeStyle {
        StripeStyle {
            sigma_px,
            amplitude: 180.0,
            background: 12.0,
            ..StripeStyle::default()
        }
    }

    /// On a noise-free, unclipped row the intensity-weighted centroid of (value - background) is
    /// the true centre to within exp(-2 pi^2 sigma^2) / pi (Poisson summation: the box of the
    /// pixel kills every other alias term); at sigma 2 that is ~1e-35, so only rounding remains.
    #[test]
    fn truth_centre_is_the_row_centroid() {
        let line = StripeLine {
            x0: 150.3137,
            slope: 0.071,
            curvature: -2.3e-4,
        };
        let (w, h) = (300, 64);
        let centres = line.centres(h);
        let raster = render_stripe(w, h, &centres, &wide_style(2.0), 3).unwrap();
        for (v, centre) in centres.iter().enumerate() {
            let row = raster.channel_row(0, v);
            let (mut m0, mut m1) = (0.0, 0.0);
            for (u, x) in row.iter().enumerate() {
                m0 += x - 12.0;
                m1 += u as f64 * (x - 12.0);
            }
            let c = centre.unwrap();
            assert!((m1 / m0 - c).abs() < 1e-10, "row {v}: {} vs {c}", m1 / m0);
            // Every row is exactly the 1-D profile at its centre.
            assert_eq!(row, stripe_profile(w, c, 2.0, 180.0, 12.0).unwrap());
        }
        // Green and blue hold only the background without crosstalk.
        assert!(raster.channel_row(1, 5).iter().all(|&x| x == 12.0));
    }

    fn busy_style() -> StripeStyle {
        StripeStyle {
            sigma_px: 1.5,
            amplitude: 220.0,
            background: 20.0,
            texture: Some(BackgroundTexture {
                amplitude: 8.0,
                wavelength_px: 40.0,
            }),
            shot_noise_gain: 0.5,
            read_noise: 2.0,
            speckle_contrast: 0.2,
            reflection: Some(Reflection {
                offset_px: 12.0,
                relative_amplitude: 0.4,
                sigma_px: 2.0,
                rows: 4..12,
            }),
            crosstalk_green: 0.05,
            crosstalk_blue: 0.02,
            ..StripeStyle::default()
        }
    }

    fn small_set(seed: u64) -> StripeSet {
        StripeSet {
            width: 64,
            height: 24,
            x0_px: 20.0..40.0,
            slope: -0.1..0.1,
            curvature: -1e-3..1e-3,
            style: busy_style(),
            seed,
        }
    }

    #[test]
    fn renders_are_reproducible_from_the_seed() {
        let set = small_set(11);
        let a = set.render(3).unwrap();
        let b = set.render(3).unwrap();
        assert_eq!(a, b);
        let other_index = set.render(4).unwrap();
        assert_ne!(a.line, other_index.line);
        let other_seed = small_set(12).render(3).unwrap();
        assert_ne!(a.raster, other_seed.raster);
        // The truth does not depend on the noise: only on (seed, index).
        let mut clean = small_set(11);
        clean.style = StripeStyle::default();
        assert_eq!(clean.render(3).unwrap().centres, a.centres);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(8))]
        #[test]
        fn parallel_render_equals_sequential(seed in proptest::prelude::any::<u64>(), n in 1usize..10) {
            let set = small_set(seed);
            let sequential: Vec<_> = (0..n).map(|i| set.render(i).unwrap()).collect();
            let parallel = par_render_set(&set, 0..n, |_, r| r.unwrap());
            proptest::prop_assert_eq!(sequential, parallel);
            // And on a pool of one thread.
            let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
            let single = pool.install(|| par_render_set(&set, 0..n, |_, r| r.unwrap()));
            let again = par_render_set(&set, 0..n, |_, r| r.unwrap());
            proptest::prop_assert_eq!(single, again);
        }
    }

    #[test]
    fn saturation_gives_flat_tops() {
        let style = StripeStyle {
            sigma_px: 2.0,
            amplitude: 600.0,
            background: 10.0,
            ..StripeStyle::default()
        };
        let raster = render_stripe(100, 1, &[Some(50.3)], &style, 0).unwrap();
        let row = raster.channel_row(0, 0);
        let clipped: Vec<usize> = (0..100).filter(|&u| row[u] == 255.0).collect();
        let over: Vec<usize> = (0..100)
            .filter(|&u| 10.0 + 600.0 * pixel_integrated_gaussian(u as f64 - 50.3, 2.0) >= 255.0)
            .collect();
        assert_eq!(clipped, over);
        assert!(clipped.len() >= 5, "{clipped:?}");
        assert_eq!(clipped.last().unwrap() - clipped[0] + 1, clipped.len());
        let mid = (clipped[0] + clipped.last().unwrap()) as f64 / 2.0;
        assert!((mid - 50.3).abs() <= 0.5);
        assert!(row.iter().all(|&x| (0.0..=255.0).contains(&x)));
    }

    #[test]
    fn noise_speckle_texture_and_crosstalk_have_their_stated_statistics() {
        let (w, h) = (400, 200);
        // Read noise alone, on a flat background.
        let read_only = StripeStyle {
            amplitude: 0.0,
            background: 50.0,
            read_noise: 3.0,
            ..StripeStyle::default()
        };
        let r = render_stripe(w, h, &vec![None; h], &read_only, 5).unwrap();
        let (mean, sd) = mean_sd(r.as_slice());
        // 240,000 samples: the standard errors are 0.006 (mean) and 0.3 % (sd).
        assert!((mean - 50.0).abs() < 0.03, "{mean}");
        assert!((sd / 3.0 - 1.0).abs() < 0.015, "{sd}");
        // Shot noise: variance gain * signal.
        let shot = StripeStyle {
            shot_noise_gain: 0.8,
            read_noise: 0.0,
            ..read_only.clone()
        };
        let (_, sd) = mean_sd(
            render_stripe(w, h, &vec![None; h], &shot, 6)
                .unwrap()
                .as_slice(),
        );
        assert!((sd / (0.8f64 * 50.0).sqrt() - 1.0).abs() < 0.015, "{sd}");
        // Speckle: the ratio to the clean stripe has mean 1 and sd = contrast in the core.
        let clean = StripeStyle {
            sigma_px: 3.0,
            crosstalk_green: 0.1,
            crosstalk_blue: 0.03,
            ..StripeStyle::default()
        };
        let speckled = StripeStyle {
            speckle_contrast: 0.25,
            amplitude: 100.0,
            ..clean.clone()
        };
        let clean = StripeStyle {
            amplitude: 100.0,
            ..clean
        };
        let centres = vec![Some(200.0); h];
        let a = render_stripe(w, h, &centres, &clean, 7).unwrap();
        let b = render_stripe(w, h, &centres, &speckled, 7).unwrap();
        let mut ratios = Vec::new();
        for v in 0..h {
            for u in 197..=203 {
                let (pa, pb) = (a.pixel(u, v).unwrap(), b.pixel(u, v).unwrap());
                ratios.push((pb[0] - 10.0) / (pa[0] - 10.0));
                // Green carries the same speckled light times its crosstalk.
                assert!(((pb[1] - 10.0) - 0.1 * (pb[0] - 10.0)).abs() < 1e-9);
            }
        }
        let (m, sd) = mean_sd(&ratios);
        assert!((m - 1.0).abs() < 0.015, "speckle mean {m}");
        assert!((sd / 0.25 - 1.0).abs() < 0.06, "speckle sd {sd}");
        // Crosstalk on the clean image.
        let p = a.pixel(200, 0).unwrap();
        assert!(((p[2] - 10.0) / (p[0] - 10.0) - 0.03).abs() < 1e-12);
        // Texture: bounded by its amplitude, smooth, not flat.
        let textured = StripeStyle {
            amplitude: 0.0,
            background: 100.0,
            texture: Some(BackgroundTexture {
                amplitude: 10.0,
                wavelength_px: 150.0,
            }),
            ..StripeStyle::default()
        };
        let t = render_stripe(w, h, &vec![None; h], &textured, 8).unwrap();
        let red: Vec<f64> = t.as_slice().iter().step_by(3).copied().collect();
        let (lo, hi) = red
            .iter()
            .fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
        assert!(lo >= 90.0 && hi <= 110.0 && hi - lo > 4.0, "{lo} {hi}");
        let max_step = red
            .windows(2)
            .map(|p| (p[1] - p[0]).abs())
            .fold(0.0, f64::max);
        // Slope at most 10 * 2 pi / (0.7 * 150) ~ 0.6 DN/px (row ends excepted: 100 DN).
        assert!(
            red.chunks(w)
                .all(|row| row.windows(2).all(|p| (p[1] - p[0]).abs() < 0.7)),
            "{max_step}"
        );
    }

    fn mean_sd(x: &[f64]) -> (f64, f64) {
        let n = x.len() as f64;
        let mean = x.iter().sum::<f64>() / n;
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, var.sqrt())
    }

    #[test]
    fn reflection_adds_a_weaker_offset_stripe_over_its_rows_only() {
        let style = StripeStyle {
            reflection: Some(Reflection {
                offset_px: -30.0,
                relative_amplitude: 0.35,
                sigma_px: 2.5,
                rows: 2..5,
            }),
            ..StripeStyle::default()
        };
        let mut centres = vec![Some(60.0); 8];
        centres[3] = None;
        let r = render_stripe(100, 8, &centres, &style, 0).unwrap();
        for v in 0..8 {
            let row = r.channel_row(0, v);
            let expected = match v {
                3 => 10.0,
                2 | 4 => 10.0 + 200.0 * 0.35 * pixel_integrated_gaussian(0.0, 2.5),
                _ => 10.0,
            };
            assert!((row[30] - expected).abs() < 1e-9, "row {v}: {}", row[30]);
        }
    }

    #[test]
    fn truth_keeps_rows_whose_centre_is_inside_the_image() {
        let set = StripeSet {
            width: 50,
            height: 20,
            x0_px: 49.0..49.0,
            slope: 0.1..0.1,
            curvature: 0.0..0.0,
            style: StripeStyle::default(),
            seed: 0,
        };
        let r = set.render(0).unwrap();
        let rows: Vec<usize> = r.truth().map(|(row, _)| row).collect();
        // centre = 49 + 0.1 (row - 10) <= 49.5 for row <= 15.
        assert_eq!(rows, (0..=15).collect::<Vec<_>>());
        let mut out = Vec::new();
        write_truth_csv(&mut out, r.truth().map(|(row, c)| ("a,b.png", row, c))).unwrap();
        let text = String::from_utf8(out).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("file,row,centre"));
        assert_eq!(lines.next(), Some("\"a,b.png\",0,48"));
        assert_eq!(lines.nth(14), Some("\"a,b.png\",15,49.5"));
    }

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
