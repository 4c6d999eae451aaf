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
//!   [`BackgroundTexture`], an ambient gradient and curvature across the image, the
//!   [`BeamShape`] (Gaussian, or a blurred top-hat that is not the Gaussian detectors' model), shot and read noise, clipping at full scale, speckle, a
//!   [`Reflection`], crosstalk of the red laser into green and blue). [`StripeLine`] gives
//!   centres `x0 + slope t + curvature t^2` with `t = row - height / 2`.
//! - Sets: [`StripeSet`] draws a random, seeded [`StripeLine`] per image index and renders it
//!   ([`StripeSet::render`], sequential); [`par_render_set`] maps a function over many indices with
//!   rayon, in index order, with output identical for any thread count because each image's
//!   random stream depends only on `(seed, index)`.
//! - Files (feature `images`, on by default): [`crate::encode::encode_raster`] turns a raster
//!   into the bytes of an [`crate::encode::ImageFormat`] (8-bit PNG, 16-bit PNG, JPEG, BMP,
//!   OpenEXR f32); write them atomically with `laserprof_cli::write_atomic`.
//!   `write_truth_csv` writes `file,row,centre`.
//!
//! # Layout
//!
//! Private submodules, everything re-exported here: `profile` (the 1-D maths and the line),
//! `style` (the look), `raster` (the image type), `render` (the renderer) with `noise` (its
//! noise model), `set` (seeded sets and their truth table).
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
//! use laserprof_sim::stripes::{render_stripe, StripeLine, StripeStyle};
//! let line = StripeLine { x0: 100.25, slope: 0.02, curvature: 0.0 };
//! let centres = line.centres(48);
//! let style = StripeStyle { sigma_px: 2.0, amplitude: 200.0, background: 10.0, ..StripeStyle::default() };
//! let raster = render_stripe(200, 48, &centres, &style, 7).unwrap();
//! // Row 24 is the middle row, t = 0: its centre is x0.
//! assert_eq!(centres[24], Some(100.25));
//! let row = raster.channel_row(0, 24);
//! let peak = (0..200).max_by(|&a, &b| row[a].total_cmp(&row[b])).unwrap();
//! assert_eq!(peak, 100);
//! ```

use crate::SimError;

#[cfg(test)]
pub(crate) mod fixtures;
mod noise;
mod profile;
mod raster;
mod render;
mod set;
mod style;

pub use profile::{StripeLine, pixel_integrated_gaussian, sampled_stripe_profile, stripe_profile};
pub use raster::{MAX_SIDE_PX, RgbRaster};
pub use render::{PROFILE_WINDOW_SIGMAS, render_stripe};
#[cfg(feature = "images")]
pub use set::write_truth_csv;
pub use set::{RenderedStripe, StripeSet, par_render_set};
pub use style::{BackgroundTexture, BeamShape, Reflection, StripeStyle};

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
