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

/// Buffers of the noise estimate, reused across rows so that a row allocates nothing.
#[derive(Debug, Default)]
pub(crate) struct NoiseScratch {
    /// Samples or differences, reordered by selection.
    pub(crate) values: Vec<f64>,
    /// Histogram bins of the counting medians.
    counts: Vec<u32>,
}

/// Widest span of integer values (max - min) whose medians are taken by counting: bins cost
/// less than selection while they are fewer than a few times the samples; 8-bit rows span at
/// most 255, their differences 510.
const MAX_COUNTED_SPAN: f64 = 4096.0;

impl RowNoise {
    /// Measures the level and noise of `y`, using `scratch`'s buffers (overwritten; reuse them
    /// across rows to avoid allocating).
    ///
    /// Rows of integers (8- and 16-bit images without band averaging) of a small span take
    /// their medians from histograms in O(n); others by selection, also O(n) but with a
    /// larger constant. Both give the same element, so the same result to the bit.
    pub(crate) fn of(y: &[f64], scratch: &mut NoiseScratch) -> Self {
        match integer_span(y) {
            Some((low, high)) if high - low <= MAX_COUNTED_SPAN => {
                Self::of_integers(y, low, high, &mut scratch.counts)
            }
            _ => Self::of_by_selection(y, &mut scratch.values),
        }
    }

    /// [`RowNoise::of`] by selection, for any finite samples.
    fn of_by_selection(y: &[f64], scratch: &mut Vec<f64>) -> Self {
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
        Self::from_medians(level, mad, || {
            scratch
                .iter()
                .copied()
                .filter(|&d| d > 0.0)
                .fold(f64::INFINITY, f64::min)
        })
    }

    /// [`RowNoise::of`] by counting, for integer samples in `low..=high` (neither -0.0).
    fn of_integers(y: &[f64], low: f64, high: f64, counts: &mut Vec<u32>) -> Self {
        // Spans are at most MAX_COUNTED_SPAN, so every index below is exact and in range.
        let span = (high - low) as usize;
        counts.clear();
        counts.resize(span + 1, 0);
        for &v in y {
            counts[(v - low) as usize] += 1;
        }
        let level = low + counted_median(counts, y.len()) as f64;
        if y.len() < 2 {
            return Self { level, sigma: 0.0 };
        }
        // Differences lie in -span..=span: bin d + span.
        counts.clear();
        counts.resize(2 * span + 1, 0);
        for w in y.windows(2) {
            counts[(w[1] - w[0] + span as f64) as usize] += 1;
        }
        let differences = y.len() - 1;
        let centre = counted_median(counts, differences);
        // Absolute deviations from the centre bin, 0..=2 span, folded from the same histogram
        // into the second half of the buffer.
        counts.resize(2 * (2 * span + 1), 0);
        let (by_difference, by_deviation) = counts.split_at_mut(2 * span + 1);
        for (bin, &count) in by_difference.iter().enumerate() {
            by_deviation[bin.abs_diff(centre)] += count;
        }
        let mad = counted_median(by_deviation, differences) as f64;
        Self::from_medians(level, mad, || {
            by_deviation
                .iter()
                .skip(1)
                .position(|&c| c > 0)
                .map_or(f64::INFINITY, |k| (k + 1) as f64)
        })
    }

    /// The noise from the median absolute deviation of the differences, or `quantum()` (the
    /// smallest non-zero deviation) when more than half the differences are exactly equal.
    fn from_medians(level: f64, mad: f64, quantum: impl FnOnce() -> f64) -> Self {
        let sigma = if mad > 0.0 {
            MAD_TO_SIGMA * mad / SQRT_2
        } else {
            // More than half the differences are exactly equal: the noise is below the data's
            // resolution (8-bit quantisation of a quiet sensor, or noise-free data). The
            // smallest non-zero step is one quantum; noise of one quantum is assumed, so that
            // a quantised row does not put the threshold on its own median.
            quantum()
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
    RowNoise::of(samples, &mut NoiseScratch::default()).threshold()
}

/// `(min, max)` of `y` when every sample is an integer (and none is -0.0, which selection
/// orders apart from 0.0); `None` otherwise or when empty.
fn integer_span(y: &[f64]) -> Option<(f64, f64)> {
    // A round trip through i64, not `fract`, which is a call per sample on x86-64 without
    // SSE4.1; NaN, infinities and values beyond i64 fail it (the last go to the selection,
    // which gives the same result). A ray's bilinear profile fails at its first samples.
    let integral = |v: f64| (v as i64) as f64 == v && !(v == 0.0 && v.is_sign_negative());
    if !y.iter().all(|&v| integral(v)) {
        return None;
    }
    value_range(y)
}

/// The element of rank `len / 2` (the upper middle, as [`median_in_place`]) of `len` values
/// counted in `bins`, as its bin index; `len` must be the sum of the counts and non-zero.
fn counted_median(bins: &[u32], len: usize) -> usize {
    let rank = len / 2;
    let mut below = 0usize;
    for (bin, &count) in bins.iter().enumerate() {
        below += count as usize;
        if below > rank {
            return bin;
        }
    }
    bins.len() - 1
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

/// The least and greatest of finite `samples`, `None` when there are none. Four running
/// extremes, compared with `<`: the compiler makes them vector min and max instructions, where
/// a fold of `f64::min` (with its NaN rule) stays one sample at a time. (A NaN would be passed
/// over: the callers know their samples finite.)
#[inline]
pub(crate) fn value_range(samples: &[f64]) -> Option<(f64, f64)> {
    let mut low = [f64::INFINITY; 4];
    let mut high = [f64::NEG_INFINITY; 4];
    let (quads, rest) = samples.as_chunks::<4>();
    for quad in quads {
        for k in 0..4 {
            low[k] = if quad[k] < low[k] { quad[k] } else { low[k] };
            high[k] = if quad[k] > high[k] { quad[k] } else { high[k] };
        }
    }
    for (k, &v) in rest.iter().enumerate() {
        low[k] = if v < low[k] { v } else { low[k] };
        high[k] = if v > high[k] { v } else { high[k] };
    }
    // The lanes hold no NaN (a comparison with one is false), so `<` reduces them as
    // `f64::min` would, without its NaN handling.
    let lowest = |a: f64, b: f64| if b < a { b } else { a };
    let highest = |a: f64, b: f64| if b > a { b } else { a };
    let low = lowest(lowest(low[0], low[1]), lowest(low[2], low[3]));
    let high = highest(highest(high[0], high[1]), highest(high[2], high[3]));
    (!samples.is_empty()).then_some((low, high))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_range_is_the_fold_of_min_and_max() {
        let y: Vec<f64> = (0..23).map(|i| f64::from((i * 37) % 11) - 4.5).collect();
        for len in 0..y.len() {
            let part = &y[..len];
            let folded = part
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                    (l.min(v), h.max(v))
                });
            assert_eq!(value_range(part), (len > 0).then_some(folded), "len {len}");
        }
    }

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
        let found = RowNoise::of(&y, &mut NoiseScratch::default());
        // The MAD of 1023 differences has a relative standard error of about 5 %.
        assert!((found.level - 75.6).abs() < 1.0, "{found:?}");
        assert!((found.sigma - 3.0).abs() < 0.3, "{found:?}");
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(500))]

        #[test]
        fn counting_medians_give_the_selection_result_to_the_bit(
            base in 0u32..70_000,
            spread in 0u32..300,
            quiet in 0usize..4,
            samples in proptest::collection::vec(proptest::prelude::any::<u32>(), 0..600),
        ) {
            // Integer rows of every span the counting takes, some mostly constant (the MAD of
            // their differences is 0, the quantum path).
            let y: Vec<f64> = samples
                .iter()
                .map(|&r| {
                    let jitter = if spread == 0 || r % 4 < quiet as u32 { 0 } else { r % (spread + 1) };
                    f64::from(base + jitter)
                })
                .collect();
            let counted = RowNoise::of(&y, &mut NoiseScratch::default());
            let selected = RowNoise::of_by_selection(&y, &mut Vec::new());
            proptest::prop_assert_eq!(counted.level.to_bits(), selected.level.to_bits());
            proptest::prop_assert_eq!(counted.sigma.to_bits(), selected.sigma.to_bits());
        }
    }

    #[test]
    fn rows_that_are_not_small_integers_take_the_selection() {
        let halves: Vec<f64> = (0..50).map(|i| f64::from(i % 7) + 0.5).collect();
        assert_eq!(integer_span(&halves), None);
        assert_eq!(integer_span(&[3.0, -0.0, 4.0]), None);
        assert_eq!(integer_span(&[]), None);
        assert_eq!(integer_span(&[3.0, 0.0, -4.0]), Some((-4.0, 3.0)));
        // A span too wide to count is measured by selection, with the same result.
        let wide: Vec<f64> = (0..300).map(|i| f64::from((i * 7919) % 60_000)).collect();
        let mut scratch = NoiseScratch::default();
        assert_eq!(
            RowNoise::of(&wide, &mut scratch),
            RowNoise::of_by_selection(&wide, &mut Vec::new())
        );
        assert!(scratch.counts.is_empty(), "the wide row was counted");
    }

    #[test]
    fn quantised_quiet_rows_get_one_quantum_of_noise() {
        // Mostly constant integers: the MAD of the differences is 0.
        let mut y = vec![40.0; 300];
        for i in (0..300).step_by(17) {
            y[i] = 41.0;
        }
        let noise = RowNoise::of(&y, &mut NoiseScratch::default());
        assert_eq!(noise.level, 40.0);
        assert_eq!(noise.sigma, 1.0);
        assert_eq!(noise.threshold(), 40.0 + NOISE_THRESHOLD_SIGMAS);
        // A constant row and an empty one have no noise at all.
        assert_eq!(
            RowNoise::of(&[7.0; 20], &mut NoiseScratch::default()).threshold(),
            7.0
        );
        assert_eq!(
            RowNoise::of(&[], &mut NoiseScratch::default()).threshold(),
            0.0
        );
    }
}
