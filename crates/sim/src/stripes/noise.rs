//! The noise of a stripe image: sensor noise (read and shot) on every sample, speckle on the
//! laser light (the model is in the [`stripes`](super) module documentation).

use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Gamma, StandardNormal};

use super::style::StripeStyle;
use crate::SimError;

/// Read noise plus shot noise in its Gaussian form: variance `read_noise^2 + gain * signal`.
pub(super) struct SensorNoise {
    read_variance: f64,
    shot_noise_gain: f64,
}

impl SensorNoise {
    /// The style's sensor noise; `None` when it has neither read nor shot noise.
    pub(super) fn of(style: &StripeStyle) -> Option<Self> {
        (style.read_noise > 0.0 || style.shot_noise_gain > 0.0).then_some(Self {
            read_variance: style.read_noise * style.read_noise,
            shot_noise_gain: style.shot_noise_gain,
        })
    }

    /// `signal` (DN) plus one draw of its noise.
    pub(super) fn add(&self, signal: f64, rng: &mut ChaCha8Rng) -> f64 {
        let variance = self.read_variance + self.shot_noise_gain * signal.max(0.0);
        let z: f64 = StandardNormal.sample(rng);
        signal + variance.sqrt() * z
    }
}

/// Fully developed speckle: a Gamma factor of mean 1 and standard deviation `contrast` per
/// sample of laser light.
pub(super) struct Speckle(Gamma<f64>);

impl Speckle {
    /// The style's speckle; `None` when its contrast is 0.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] when the Gamma law cannot be built from the contrast.
    pub(super) fn of(style: &StripeStyle) -> Result<Option<Self>, SimError> {
        if style.speckle_contrast <= 0.0 {
            return Ok(None);
        }
        let c2 = style.speckle_contrast * style.speckle_contrast;
        Gamma::new(1.0 / c2, c2)
            .map(|gamma| Some(Self(gamma)))
            .map_err(|e| {
                SimError::InvalidParameter(format!(
                    "speckle_contrast = {}: {e}",
                    style.speckle_contrast
                ))
            })
    }

    /// Multiplies every sample of `light` by its own speckle factor.
    pub(super) fn apply(&self, light: &mut [f64], rng: &mut ChaCha8Rng) {
        for value in light {
            *value *= self.0.sample(rng);
        }
    }
}
