//! How a stripe image looks: everything but the stripe's centres.

use std::ops::Range;

use super::{check_finite, check_non_negative, check_positive};
use crate::SimError;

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

/// The laser line's cross-section.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum BeamShape {
    /// A Gaussian of standard deviation [`StripeStyle::sigma_px`], integrated exactly over each
    /// pixel (the model `gauss-fit` fits).
    #[default]
    Gaussian,
    /// A top-hat of half-width `half_width_px` blurred by a Gaussian of standard deviation
    /// [`StripeStyle::sigma_px`], `A [Phi((x + a) / sigma) - Phi((x - a) / sigma)]`, rendered
    /// at 8 sub-samples per pixel and box-filtered: a flat-topped beam that no Gaussian detector
    /// models, for measuring the bias of a wrong model.
    TopHat {
        /// Half-width of the flat top (px).
        half_width_px: f64,
    },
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
    /// Ambient light gradient across the image (DN per column), about the middle column: the
    /// ambient level at column `u` is `background + slope d + curvature d^2`, `d = u - width / 2`.
    pub background_slope: f64,
    /// Ambient light curvature across the image (DN per column squared), about the middle column.
    pub background_curvature: f64,
    /// The beam's cross-section.
    pub beam: BeamShape,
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
    /// A clean, noise-free 8-bit stripe: a Gaussian beam of sigma 2 px, amplitude 200, a flat
    /// background of 10, no texture, noise, speckle, reflection or crosstalk.
    fn default() -> Self {
        Self {
            sigma_px: 2.0,
            amplitude: 200.0,
            background: 10.0,
            texture: None,
            background_slope: 0.0,
            background_curvature: 0.0,
            beam: BeamShape::Gaussian,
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
        check_finite("background_slope", self.background_slope)?;
        check_finite("background_curvature", self.background_curvature)?;
        if let BeamShape::TopHat { half_width_px } = self.beam {
            check_non_negative("top-hat half_width_px", half_width_px)?;
        }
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
