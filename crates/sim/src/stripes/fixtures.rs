//! Test sets shared by the stripe and encoder tests.

use super::{BackgroundTexture, Reflection, StripeSet, StripeStyle};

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

pub(crate) fn small_set(seed: u64) -> StripeSet {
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
