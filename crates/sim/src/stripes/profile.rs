//! The 1-D stripe profile: the beam integrated over one pixel, a row of it, and the laser
//! line's centre per row.

use std::f64::consts::{PI, SQRT_2};

use libm::{erf, erfc};

use super::{check_finite, check_positive};
use crate::SimError;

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

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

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
        let table = include_str!("../../fixtures/stripes/pixel_integral_mpmath.csv");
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
}
