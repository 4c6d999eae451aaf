//! The default threshold: a row's robust background level and noise.
//!
//! The level is the median of the row's samples (a laser stripe covers a few percent of a row,
//! so the median is the background). The noise standard deviation comes from the first
//! differences `y(i + 1) - y(i)`: a smooth background (slope, texture) barely changes them,
//! white noise of standard deviation `s` gives them `s sqrt 2`, and their median absolute
//! deviation times 1.4826 is a consistent estimate of that which the few large differences on a
//! stripe's flanks do not move. The threshold is `level + NOISE_THRESHOLD_SIGMAS x noise`.

use std::f64::consts::SQRT_2;

/// The default threshold's margin above the row's level, in noise standard deviations.
///
/// 5 sits halfway between the background and a stripe of 10 x the noise, so both errors
/// have the one-sided Gaussian tail probability of 5 sigma per sample, 2.9e-7: on a row of
/// 1024 samples of pure Gaussian noise a false peak appears in about 3 rows in 10,000, and the
/// top of a stripe of 10 x the noise falls below the threshold as rarely.
pub const NOISE_THRESHOLD_SIGMAS: f64 = 5.0;

/// The median absolute deviation of Gaussian data times this is its standard deviation.
const MAD_TO_SIGMA: f64 = 1.4826;

/// A row's robust background level and noise standard deviation, in sample units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RowNoise {
    /// Median of the samples.
    pub(crate) level: f64,
    /// Noise standard deviation (from the first differences), never below one quantum of the
    /// data when the noise is below the data's resolution.
    pub(crate) sigma: f64,
}

impl RowNoise {
    /// Measures the level and noise of `y`, using `scratch` as the selection buffer (its
    /// contents are overwritten; reuse it across rows to avoid allocating).
    pub(crate) fn of(y: &[f64], scratch: &mut Vec<f64>) -> Self {
        scratch.clear();
        scratch.extend_from_slice(y);
        let level = median_in_place(scratch).unwrap_or(0.0);
        scratch.clear();
        scratch.extend(y.windows(2).map(|w| w[1] - w[0]));
        let Some(centre) = median_in_place(scratch) else {
            return Self { level, sigma: 0.0 };
        };
        for d in scratch.iter_mut() {
            *d = (*d - centre).abs();
        }
        let mad = median_in_place(scratch).unwrap_or(0.0);
        let sigma = if mad > 0.0 {
            MAD_TO_SIGMA * mad / SQRT_2
        } else {
            // More than half the differences are exactly equal: the noise is below the data's
            // resolution (8-bit quantisation of a quiet sensor, or noise-free data). The
            // smallest non-zero step is one quantum; noise of one quantum is assumed, so that
            // a quantised row does not put the threshold on its own median.
            scratch
                .iter()
                .copied()
                .filter(|&d| d > 0.0)
                .fold(f64::INFINITY, f64::min)
        };
        Self {
            level,
            sigma: if sigma.is_finite() { sigma } else { 0.0 },
        }
    }

    /// The default threshold: `level + NOISE_THRESHOLD_SIGMAS x sigma`.
    pub(crate) fn threshold(self) -> f64 {
        self.level + self.margin()
    }

    /// How far above its background a peak must stand: `NOISE_THRESHOLD_SIGMAS x sigma`.
    pub(crate) fn margin(self) -> f64 {
        NOISE_THRESHOLD_SIGMAS * self.sigma
    }
}

/// The default threshold of a profile: its median plus [`NOISE_THRESHOLD_SIGMAS`] times its
/// noise standard deviation, estimated from the median absolute deviation of its first
/// differences (see [`crate::DetectorOptions::threshold`]). For valleys, negate the profile
/// and the result.
///
/// ```
/// use laserprof_peak::noise_threshold;
/// // A flat background of 10 with +-1 alternating noise and one stripe.
/// let mut y: Vec<f64> = (0..200).map(|i| if i % 2 == 0 { 9.0 } else { 11.0 }).collect();
/// y[100] = 200.0;
/// let t = noise_threshold(&y);
/// assert!(t > 11.0 && t < 200.0, "{t}");
/// ```
pub fn noise_threshold(samples: &[f64]) -> f64 {
    RowNoise::of(samples, &mut Vec::new()).threshold()
}

/// The median (the upper middle element for an even count) of `values`, reordering them;
/// `None` when empty. O(n) by selection.
pub(crate) fn median_in_place(values: &mut [f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let middle = values.len() / 2;
    Some(*values.select_nth_unstable_by(middle, f64::total_cmp).1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_is_the_middle_element() {
        assert_eq!(median_in_place(&mut []), None);
        assert_eq!(median_in_place(&mut [3.0]), Some(3.0));
        assert_eq!(median_in_place(&mut [5.0, 1.0, 4.0, 2.0, 3.0]), Some(3.0));
        assert_eq!(median_in_place(&mut [4.0, 1.0, 3.0, 2.0]), Some(3.0));
    }

    #[test]
    fn level_and_noise_ignore_a_stripe_and_a_slope() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let noise = Normal::new(0.0, 3.0).unwrap();
        let y: Vec<f64> = (0..1024)
            .map(|i| {
                let stripe = if (500..507).contains(&i) { 150.0 } else { 0.0 };
                50.0 + 0.05 * i as f64 + stripe + noise.sample(&mut rng)
            })
            .collect();
        let found = RowNoise::of(&y, &mut Vec::new());
        // The MAD of 1023 differences has a relative standard error of about 5 %.
        assert!((found.level - 75.6).abs() < 1.0, "{found:?}");
        assert!((found.sigma - 3.0).abs() < 0.3, "{found:?}");
    }

    #[test]
    fn quantised_quiet_rows_get_one_quantum_of_noise() {
        // Mostly constant integers: the MAD of the differences is 0.
        let mut y = vec![40.0; 300];
        for i in (0..300).step_by(17) {
            y[i] = 41.0;
        }
        let noise = RowNoise::of(&y, &mut Vec::new());
        assert_eq!(noise.level, 40.0);
        assert_eq!(noise.sigma, 1.0);
        assert_eq!(noise.threshold(), 40.0 + NOISE_THRESHOLD_SIGMAS);
        // A constant row and an empty one have no noise at all.
        assert_eq!(RowNoise::of(&[7.0; 20], &mut Vec::new()).threshold(), 7.0);
        assert_eq!(RowNoise::of(&[], &mut Vec::new()).threshold(), 0.0);
    }
}
