//! 1-D sub-pixel peak detectors on a slice of samples.
//!
//! Sample `i` is the value of pixel `i`, whose centre is at coordinate `i` and which covers
//! `[i - 0.5, i + 0.5]`; every location returned is in that coordinate.

use std::fmt;
use std::ops::Range;
use std::str::FromStr;

use crate::PeakError;
use crate::fit::{self, FitRules};
use crate::noise::{NoiseScratch, RowNoise, median_in_place, value_range};

/// The most candidates [`Method::GaussFit`] fits in one profile: the local maxima with the
/// highest samples. A fit costs about 0.1 ms, so a row of noise with a threshold at or below
/// its background (hundreds of local maxima) costs at most ~2 ms rather than tens.
pub const GAUSS_FIT_MAX_CANDIDATES: usize = 16;

/// Half-width (px) of the neighbourhood whose median is the background under a `com` peak
/// with the default threshold: a stripe of sigma up to 5 px (+-4 sigma) fills less than half of
/// its 81 samples, so the median is background, and on a linear slope it is the background at
/// the peak exactly.
const COM_BACKGROUND_REACH: usize = 40;

/// A 1-D peak detector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Method {
    /// NI LabVIEW Peak Detector semantics: a least-squares quadratic over each window of
    /// `width` samples (see the crate docs for the exact rules).
    Ni,
    /// Parabola through the maximum sample and its two neighbours.
    Parabolic3,
    /// Parabola through the logarithms of the maximum sample and its two neighbours (exact on
    /// point-sampled Gaussians); falls back to [`Method::Parabolic3`] when a sample is <= 0.
    Gauss3,
    /// Centre of mass of the run of samples at or above the threshold, weights `y - threshold`.
    /// With the default threshold (from the row's noise), each run's window is cut to the
    /// samples that stand above the background under the run's top (see [`detect`]).
    Com,
    /// Blais & Rioux (1986): zero crossing of the 4th-order derivative filter
    /// `g(i) = y(i-2) + y(i-1) - y(i+1) - y(i+2)`, linearly interpolated.
    BlaisRioux,
    /// Least-squares fit (Levenberg–Marquardt, analytic Jacobian) of a pixel-integrated
    /// Gaussian plus a local background (quadratic over its +-5 sigma window when at least 12
    /// samples are unclipped, linear from 7, constant from 6); samples at or above the
    /// saturation level enter as censored (the model must reach the level there), so it stays
    /// accurate on clipped, flat-topped stripes. The method to use for accuracy.
    GaussFit,
}

impl Method {
    /// Every method, in the order the docs list them.
    pub const ALL: [Method; 6] = [
        Method::Ni,
        Method::Parabolic3,
        Method::Gauss3,
        Method::Com,
        Method::BlaisRioux,
        Method::GaussFit,
    ];

    /// The method's name on the command line and in files (`ni`, `parabolic3`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Method::Ni => "ni",
            Method::Parabolic3 => "parabolic3",
            Method::Gauss3 => "gauss3",
            Method::Com => "com",
            Method::BlaisRioux => "blais-rioux",
            Method::GaussFit => "gauss-fit",
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Method::ALL.iter().map(|m| m.name()).collect();
                format!("unknown method '{s}': expected one of {}", names.join(", "))
            })
    }
}

/// Which of several peaks found in one profile to keep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Selection {
    /// The peak of largest fitted amplitude (the dissertation's choice); for valleys, the deepest.
    #[default]
    MaxAmplitude,
    /// The peak of smallest location.
    First,
    /// The peak of largest location.
    Last,
    /// Every peak, in order of location.
    All,
}

impl Selection {
    /// The selection's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Selection::MaxAmplitude => "max-amplitude",
            Selection::First => "first",
            Selection::Last => "last",
            Selection::All => "all",
        }
    }
}

impl FromStr for Selection {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        [
            Selection::MaxAmplitude,
            Selection::First,
            Selection::Last,
            Selection::All,
        ]
        .into_iter()
        .find(|m| m.name() == s)
        .ok_or_else(|| {
            format!("unknown selection '{s}': expected one of max-amplitude, first, last, all")
        })
    }
}

/// Whether to look for maxima or minima.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Polarity {
    /// Maxima; peaks whose amplitude is below the threshold are ignored.
    #[default]
    Peaks,
    /// Minima; valleys whose amplitude is above the threshold are ignored. Second derivatives
    /// of valleys are positive.
    Valleys,
}

/// Options of the 1-D detector.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectorOptions {
    /// The detector.
    pub method: Method,
    /// Window width of [`Method::Ni`] (coerced to >= 3); the other methods ignore it.
    pub width: usize,
    /// Peaks whose amplitude is below it (valleys: above it) are ignored. `None` (the
    /// default): each profile's own, from its noise: the median of its samples plus
    /// [`crate::NOISE_THRESHOLD_SIGMAS`] (5) noise standard deviations, the noise estimated as
    /// 1.4826 x the median absolute deviation of the first differences / sqrt 2 (valleys: the
    /// median minus the margin). [`Detection::threshold`] reports the level used.
    pub threshold: Option<f64>,
    /// Peaks or valleys.
    pub polarity: Polarity,
    /// Which peaks to keep.
    pub selection: Selection,
    /// The dissertation's fallback for [`Method::Ni`]: when nothing is found, decrement the width
    /// down to 3 and search again. Other methods have no width and ignore it.
    pub fallback: bool,
    /// Samples at or above this level are clipped: [`Method::GaussFit`] leaves them out of
    /// the fit. `None`: nothing is clipped. Raster sources set it to the full scale of
    /// integer images (255, 65535) when it is `None`. Ignored for valleys.
    pub saturation: Option<f64>,
}

impl Default for DetectorOptions {
    /// `ni`, width 5, threshold from each profile's noise, peaks, max-amplitude, fallback on,
    /// no saturation level.
    fn default() -> Self {
        Self {
            method: Method::Ni,
            width: 5,
            threshold: None,
            polarity: Polarity::Peaks,
            selection: Selection::MaxAmplitude,
            fallback: true,
            saturation: None,
        }
    }
}

/// One peak (or valley) in sample coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Fractional sample index of the peak.
    pub location: f64,
    /// The detector's estimate of the profile's value at the peak.
    pub amplitude: f64,
    /// Second derivative of the fitted curve at the peak, per sample squared (dt = 1);
    /// negative for peaks, positive for valleys.
    pub second_derivative: f64,
}

/// What the detector found in one profile.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// The selected peaks, in order of location (one unless the selection is `All`; none when
    /// nothing was found).
    pub peaks: Vec<Peak>,
    /// How many peaks were found before selection.
    pub peaks_found: usize,
    /// The window width that produced the result ([`Method::Ni`] only: the coerced width, or
    /// the smaller width the fallback reached).
    pub width_used: Option<usize>,
    /// The threshold applied, in sample units: [`DetectorOptions::threshold`] when given,
    /// otherwise the one derived from the profile's noise.
    pub threshold: f64,
}

/// Detects peaks (or valleys) in `samples`, applies the fallback and the selection.
///
/// ```
/// use laserprof_peak::{detect, DetectorOptions};
/// // A profile that is all peak, no background: a fixed threshold.
/// let y: Vec<f64> = (0..20).map(|i| 100.0 - (i as f64 - 7.25).powi(2)).collect();
/// let options = DetectorOptions { threshold: Some(0.0), ..DetectorOptions::default() };
/// let found = detect(&y, &options).unwrap();
/// assert!((found.peaks[0].location - 7.25).abs() < 1e-9);
/// assert!((found.peaks[0].second_derivative + 2.0).abs() < 1e-9);
/// assert_eq!(found.threshold, 0.0);
/// // A stripe on a noisy background: by default the threshold comes from the noise.
/// let noisy: Vec<f64> = (0..300)
///     .map(|i| 20.0 + [0.0, 2.0, -1.0, 1.0, -2.0][i % 5] + if i == 150 { 90.0 } else { 0.0 })
///     .collect();
/// let found = detect(&noisy, &DetectorOptions::default()).unwrap();
/// assert_eq!(found.peaks_found, 1);
/// assert!(found.threshold > 22.0 && found.threshold < 110.0);
/// ```
///
/// With the default threshold (`None`), [`Method::Com`] takes, for each run of samples at or
/// above the threshold, the median of the samples within 40 px of the run's top as the
/// background there; the run is cut to the samples around the top that stand more than the
/// noise margin above that background (and above the threshold), with weights `y - level`,
/// `level` the larger of the two. A run whose top does not stand that far above its own
/// background (a hump of texture) is no peak.
///
/// # Errors
/// [`PeakError::NonFinite`] when a sample is NaN or infinite.
pub fn detect(samples: &[f64], options: &DetectorOptions) -> Result<Detection, PeakError> {
    detect_reusing(samples, options, &mut NoiseScratch::default())
}

/// [`detect`] with `scratch` as the buffers of the noise estimate (reused across rows).
pub(crate) fn detect_reusing(
    samples: &[f64],
    options: &DetectorOptions,
    scratch: &mut NoiseScratch,
) -> Result<Detection, PeakError> {
    check_finite(samples)?;
    let negated: Vec<f64>;
    let (y, sign, saturation) = match options.polarity {
        Polarity::Peaks => (samples, 1.0, options.saturation),
        Polarity::Valleys => {
            negated = samples.iter().map(|v| -v).collect();
            (negated.as_slice(), -1.0, None)
        }
    };
    // Thresholds are compared with `y`, the negated profile for valleys.
    let (threshold, noise) = match options.threshold {
        Some(t) => (sign * t, None),
        None => {
            let noise = RowNoise::of(y, scratch);
            (noise.threshold(), Some(noise))
        }
    };
    let (mut peaks, width_used) = if options.method == Method::Ni {
        let mut width = options.width.max(3);
        // `check_finite` passed above: the skipping need not scan the samples again.
        let mut peaks = ni_peaks_of(y, width, threshold, true);
        while peaks.is_empty() && options.fallback && width > 3 {
            width -= 1;
            peaks = ni_peaks_of(y, width, threshold, true);
        }
        (peaks, Some(width))
    } else if let (Method::Com, Some(noise)) = (options.method, noise) {
        (
            com_peaks_over_background(y, threshold, noise, &mut scratch.values),
            None,
        )
    } else {
        (find_peaks(y, options.method, threshold, saturation), None)
    };
    let peaks_found = peaks.len();
    peaks = select(peaks, options.selection);
    if options.polarity == Polarity::Valleys {
        for p in &mut peaks {
            p.amplitude = -p.amplitude;
            p.second_derivative = -p.second_derivative;
        }
    }
    Ok(Detection {
        peaks,
        peaks_found,
        width_used,
        threshold: sign * threshold,
    })
}

/// Whether every sample is finite: one branch-free pass of integer operations, which the
/// compiler vectorises with SSE2 alone (a fold of `is_finite`, a float comparison per sample,
/// it did not: 3.8 instructions a sample). A double is not finite when its exponent bits are
/// all ones; adding one to the lowest of them then carries into the sign bit, which no finite
/// double's exponent reaches.
fn all_finite(samples: &[f64]) -> bool {
    const EXPONENT: u64 = 0x7ff0_0000_0000_0000;
    const EXPONENT_ONE: u64 = 1 << 52;
    let carried = samples.iter().fold(0u64, |carried, v| {
        carried | ((v.to_bits() & EXPONENT) + EXPONENT_ONE)
    });
    carried >> 63 == 0
}

/// `Err` naming the first sample that is NaN or infinite.
fn check_finite(samples: &[f64]) -> Result<(), PeakError> {
    // The index is searched for only when something is wrong.
    if !all_finite(samples)
        && let Some((index, &value)) = samples.iter().enumerate().find(|(_, v)| !v.is_finite())
    {
        return Err(PeakError::NonFinite { index, value });
    }
    Ok(())
}

/// A [`Method::GaussFit`] candidate before its fit: the local maximum's sample and its 3-point
/// parabola, a location to within a fraction of a sample at a hundredth of the fit's cost.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Screened {
    /// The local maximum.
    pub(crate) sample: usize,
    /// Its 3-point parabola.
    pub(crate) peak: Peak,
}

/// How far (samples) on each side of a screened candidate its flanks are searched for the
/// background it must stand above: beyond 3 sigma of a stripe of sigma 3 px.
const SCREEN_REACH: usize = 10;

/// The candidates [`detect_reusing`] would fit for [`Method::GaussFit`] peaks, screened instead
/// of fitted, into `out` (cleared first): the local maxima at or above the threshold (none
/// left out for being many) that stand the noise margin ([`crate::NOISE_THRESHOLD_SIGMAS`]
/// noise SDs) above the higher of their two flanks' lowest samples within
/// [`SCREEN_REACH`] samples, each with its 3-point parabola; returns the threshold applied.
/// A maximum of the noise on a background above the threshold (a lit wall, the bright end of
/// a gradient) passes the threshold but not the margin, and its fit would mostly fail after
/// many iterations. [`refine_screened`] fits one candidate as `gauss-fit` would.
/// `options.method` and `options.polarity` are not read: peaks, `gauss-fit`.
///
/// # Errors
/// [`PeakError::NonFinite`] when a sample is NaN or infinite.
pub(crate) fn screen_reusing(
    samples: &[f64],
    options: &DetectorOptions,
    scratch: &mut NoiseScratch,
    out: &mut Vec<Screened>,
) -> Result<f64, PeakError> {
    check_finite(samples)?;
    out.clear();
    let noise = RowNoise::of(samples, scratch);
    let threshold = options.threshold.unwrap_or_else(|| noise.threshold());
    let margin = noise.margin();
    let floor = |range: Range<usize>| samples[range].iter().copied().fold(f64::INFINITY, f64::min);
    out.extend(
        local_maxima(samples, threshold)
            .into_iter()
            .filter(|&c| {
                let left = floor(c.saturating_sub(SCREEN_REACH)..c);
                let right = floor(c + 1..(c + 1 + SCREEN_REACH).min(samples.len()));
                samples[c] - left.max(right) >= margin
            })
            .map(|sample| Screened {
                sample,
                peak: parabolic3_at(samples, sample),
            }),
    );
    Ok(threshold)
}

/// The `gauss-fit` peak of a screened candidate ([`screen_reusing`]) with the rules of
/// [`find_peaks`], except that the fit runs by the rules of rays ([`FitRules::Ray`]): `None`
/// when the fit fails or its amplitude falls below `threshold`.
pub(crate) fn refine_screened(
    samples: &[f64],
    screened: &Screened,
    threshold: f64,
    saturation: Option<f64>,
) -> Option<Peak> {
    fit::gauss_fit_at(samples, screened.sample, saturation, FitRules::Ray)
        .map(|fitted| fitted.peak)
        .filter(|p| p.amplitude >= threshold)
}

/// Keeps the peaks `selection` asks for; `peaks` must be in order of location.
pub fn select(mut peaks: Vec<Peak>, selection: Selection) -> Vec<Peak> {
    let keep = match selection {
        Selection::All => return peaks,
        Selection::First => peaks.first().copied(),
        Selection::Last => peaks.last().copied(),
        // `max_by` keeps the last of equals; the first of equal amplitudes is wanted.
        Selection::MaxAmplitude => peaks.iter().rev().copied().max_by(|a, b| {
            a.amplitude
                .partial_cmp(&b.amplitude)
                .unwrap_or(std::cmp::Ordering::Equal)
        }),
    };
    peaks.clear();
    peaks.extend(keep);
    peaks
}

/// Every peak of a non-NI `method` in `y` (maxima only), in order of location. Candidates are
/// the local maxima (the middle of a plateau) with a sample at or above `threshold` and a
/// neighbour on each side; [`Method::Com`] uses runs above the threshold instead.
/// [`Method::GaussFit`] fits at most [`GAUSS_FIT_MAX_CANDIDATES`] of them, those with the
/// highest samples. For [`Method::Ni`] this calls [`ni_peaks`] with width 3.
pub fn find_peaks(y: &[f64], method: Method, threshold: f64, saturation: Option<f64>) -> Vec<Peak> {
    let mut candidates = match method {
        Method::Ni => return ni_peaks(y, 3, threshold),
        Method::Com => return com_peaks(y, threshold),
        _ => local_maxima(y, threshold),
    };
    if method == Method::GaussFit && candidates.len() > GAUSS_FIT_MAX_CANDIDATES {
        candidates
            .select_nth_unstable_by(GAUSS_FIT_MAX_CANDIDATES - 1, |&a, &b| y[b].total_cmp(&y[a]));
        candidates.truncate(GAUSS_FIT_MAX_CANDIDATES);
        candidates.sort_unstable();
    }
    if method == Method::GaussFit {
        let fitted = candidates
            .into_iter()
            .filter_map(|c| fit::gauss_fit_at(y, c, saturation, FitRules::Row))
            .filter(|f| f.peak.amplitude >= threshold)
            .collect();
        return one_peak_per_stripe(fitted);
    }
    candidates
        .into_iter()
        .filter_map(|c| match method {
            Method::Parabolic3 => Some(parabolic3_at(y, c)),
            Method::Gauss3 => Some(gauss3_at(y, c)),
            // `blais-rioux`: `ni`, `com` and `gauss-fit` returned above.
            _ => blais_rioux_at(y, c),
        })
        .filter(|p| p.amplitude >= threshold)
        .collect()
}

/// The `gauss-fit` peaks of a profile's candidates, one per stripe and in order of location.
/// Two candidates on one stripe (speckle or texture gives its top several local maxima), or a
/// candidate whose wide window walks its fit to a brighter stripe beside it, give two fits of
/// the same stripe, a few hundredths of a pixel apart or the same to the bit. Two peaks
/// closer than the larger of their fitted widths (sigma) and of one sample are one stripe: a
/// second Gaussian that near shows no dip between the two (two beams of width `s` need more
/// than `2 s`), and two beams less than a sample apart light the same samples, so neither
/// has a local maximum of its own. The peak of larger amplitude is kept (the first of
/// equals), so the default selection, the largest amplitude, is the same as without the
/// merging.
fn one_peak_per_stripe(mut fitted: Vec<fit::FittedPeak>) -> Vec<Peak> {
    // Stable: of fits at one location, the first candidate's comes first.
    fitted.sort_by(|a, b| a.peak.location.total_cmp(&b.peak.location));
    let mut kept: Vec<fit::FittedPeak> = Vec::with_capacity(fitted.len());
    for f in fitted {
        match kept.last_mut() {
            Some(last)
                if f.peak.location - last.peak.location < last.width.max(f.width).max(1.0) =>
            {
                if f.peak.amplitude > last.peak.amplitude {
                    *last = f;
                }
            }
            _ => kept.push(f),
        }
    }
    kept.into_iter().map(|f| f.peak).collect()
}

/// Indices of local maxima at or above `threshold` with a lower sample on each side; a
/// plateau of equal samples gives its middle index (the left one of two).
fn local_maxima(y: &[f64], threshold: f64) -> Vec<usize> {
    let n = y.len();
    let mut out = Vec::new();
    let mut i = 1;
    while i + 1 < n {
        if y[i] < threshold {
            // No candidate starts below the threshold, and the first sample at or above it
            // after such a run is one the sample-by-sample walk would also stop at.
            i = next_at_or_above(y, i, threshold);
        } else if y[i] > y[i - 1] {
            let mut j = i;
            while j + 1 < n && y[j + 1] == y[i] {
                j += 1;
            }
            if j + 1 < n && y[j + 1] < y[i] && y[i] >= threshold {
                out.push((i + j) / 2);
            }
            i = j + 1;
        } else {
            i += 1;
        }
    }
    out
}

/// The first index from `from` on whose sample is not below `threshold` (NaN counts as not
/// below), or `y.len()`. Eight samples are tested at a time without branching, which the
/// compiler vectorises: most of a row lies below a laser threshold.
fn next_at_or_above(y: &[f64], from: usize, threshold: f64) -> usize {
    const LANES: usize = 8;
    let mut i = from;
    while i + LANES <= y.len() {
        // `!(v < threshold)`, not `v >= threshold`: a NaN threshold stops the skip, as the
        // search after it expects.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        let any = y[i..i + LANES]
            .iter()
            .fold(false, |any, &v| any | !(v < threshold));
        if any {
            break;
        }
        i += LANES;
    }
    while i < y.len() && y[i] < threshold {
        i += 1;
    }
    i
}

/// 3-point parabola through `c - 1`, `c`, `c + 1` (needs `1 <= c <= len - 2`).
fn parabolic3_at(y: &[f64], c: usize) -> Peak {
    let (l, m, r) = (y[c - 1], y[c], y[c + 1]);
    let curvature = l - 2.0 * m + r;
    let delta = if curvature < 0.0 {
        (l - r) / (2.0 * curvature)
    } else {
        0.0
    };
    Peak {
        location: c as f64 + delta,
        amplitude: m - 0.25 * (l - r) * delta,
        second_derivative: curvature,
    }
}

/// 3-point log-parabola (Gaussian) through `c - 1`, `c`, `c + 1`.
fn gauss3_at(y: &[f64], c: usize) -> Peak {
    let (l, m, r) = (y[c - 1], y[c], y[c + 1]);
    if l <= 0.0 || m <= 0.0 || r <= 0.0 {
        return parabolic3_at(y, c);
    }
    let (ll, lm, lr) = (l.ln(), m.ln(), r.ln());
    let curvature = ll - 2.0 * lm + lr;
    if curvature >= 0.0 {
        return parabolic3_at(y, c);
    }
    let delta = (ll - lr) / (2.0 * curvature);
    let amplitude = (lm - 0.25 * (ll - lr) * delta).exp();
    Peak {
        location: c as f64 + delta,
        amplitude,
        // d2/dx2 exp(q(x)) at the vertex of q is exp(q) q''.
        second_derivative: amplitude * curvature,
    }
}

/// The Blais–Rioux zero crossing next to candidate `c`: `g` goes from <= 0 to > 0 between
/// `k` and `k + 1`, with `k` in `c - 1 ..= c`.
fn blais_rioux_at(y: &[f64], c: usize) -> Option<Peak> {
    let n = y.len();
    let g = |k: usize| y[k - 2] + y[k - 1] - y[k + 1] - y[k + 2];
    let k = (c.saturating_sub(1)..=c)
        .find(|&k| k >= 2 && k + 3 < n && g(k) <= 0.0 && g(k + 1) > 0.0)?;
    let (g0, g1) = (g(k), g(k + 1));
    let location = k as f64 - g0 / (g1 - g0);
    let near = location.round() as usize;
    let frac = location - k as f64;
    let second_derivative = if near >= 1 && near + 1 < n {
        y[near - 1] - 2.0 * y[near] + y[near + 1]
    } else {
        0.0
    };
    Some(Peak {
        location,
        amplitude: y[k] + frac * (y[k + 1] - y[k]),
        second_derivative,
    })
}

/// Centre of mass of each maximal run of samples at or above `threshold`, weights
/// `y - threshold`; amplitude is the run's largest sample, second derivative the 3-point
/// second difference there (0 at the ends of the profile).
fn com_peaks(y: &[f64], threshold: f64) -> Vec<Peak> {
    runs_at_or_above(y, threshold)
        .filter_map(|(run, top)| centre_of_mass(y, run, threshold, top))
        .collect()
}

/// [`Method::Com`] with the threshold from the profile's noise: each run at or above
/// `threshold` is cut to the samples around its top that stand more than the noise margin
/// above the median of the samples within [`COM_BACKGROUND_REACH`] of the top, weights
/// `y - level` (`level` that background plus the margin, at least `threshold`). A run whose
/// top does not stand above its level is no peak.
fn com_peaks_over_background(
    y: &[f64],
    threshold: f64,
    noise: RowNoise,
    scratch: &mut Vec<f64>,
) -> Vec<Peak> {
    runs_at_or_above(y, threshold)
        .filter_map(|(run, top)| {
            let near = top.saturating_sub(COM_BACKGROUND_REACH)
                ..(top + COM_BACKGROUND_REACH + 1).min(y.len());
            scratch.clear();
            scratch.extend_from_slice(&y[near]);
            let background = median_in_place(scratch)?;
            let level = threshold.max(background + noise.margin());
            if y[top] <= level {
                return None;
            }
            let (mut left, mut right) = (top, top);
            while left > run.start && y[left - 1] > level {
                left -= 1;
            }
            while right + 1 < run.end && y[right + 1] > level {
                right += 1;
            }
            centre_of_mass(y, left..right + 1, level, top)
        })
        .collect()
}

/// Each maximal run of samples at or above `threshold`, with the index of its (first)
/// largest sample.
fn runs_at_or_above(y: &[f64], threshold: f64) -> impl Iterator<Item = (Range<usize>, usize)> {
    let mut i = 0;
    std::iter::from_fn(move || {
        while i < y.len() && y[i] < threshold {
            i += 1;
        }
        if i == y.len() {
            return None;
        }
        let (start, mut top) = (i, i);
        while i < y.len() && y[i] >= threshold {
            if y[i] > y[top] {
                top = i;
            }
            i += 1;
        }
        Some((start..i, top))
    })
}

/// Centre of mass of `y[window]`, weights `y - level`; amplitude `y[top]`, second derivative
/// the 3-point second difference at `top` (0 at the ends of the profile). `None` when the
/// weights sum to zero.
fn centre_of_mass(y: &[f64], window: Range<usize>, level: f64, top: usize) -> Option<Peak> {
    let (mut moment, mut mass) = (0.0, 0.0);
    for i in window {
        let w = y[i] - level;
        moment += w * i as f64;
        mass += w;
    }
    if mass <= 0.0 {
        return None;
    }
    let second_derivative = if top >= 1 && top + 1 < y.len() {
        y[top - 1] - 2.0 * y[top] + y[top + 1]
    } else {
        0.0
    };
    Some(Peak {
        location: moment / mass,
        amplitude: y[top],
        second_derivative,
    })
}

/// One window's least-squares quadratic `a0 + a1 t + a2 t^2`, `t` measured from the
/// window's centre.
#[derive(Debug, Clone, Copy)]
struct WindowFit {
    centre: f64,
    a0: f64,
    a1: f64,
    a2: f64,
}

/// Windows between exact recomputations of the sliding sums. A rounding error in the O(1)
/// update of the zeroth moment reaches the second moment multiplied by the square of the steps
/// taken since (the update is a unipotent 3 x 3 recurrence), so the sums are recomputed every
/// 16 windows: errors stay below ~1e-12 of the samples' magnitude (integer samples are exact).
const SLIDING_SUM_REFRESH: usize = 16;

/// The least-squares quadratics of the windows of `width` consecutive samples of a profile.
///
/// The design matrix `[1, t, t^2]` of a window is the same for every window; its QR
/// factorisation is the discrete orthogonal (Gram) polynomial basis `1, t, t^2 - mean(t^2)`,
/// so each coefficient is a projection onto one basis vector — no normal equations. The
/// projections come from the moments `sum k^p y(s + k)`, `p = 0, 1, 2`, updated in O(1) per
/// window and recomputed exactly at every multiple of [`SLIDING_SUM_REFRESH`], so a run of
/// windows started at such a multiple gives the same fits, to the bit, as one pass from 0.
struct WindowSums<'a> {
    y: &'a [f64],
    width: usize,
    half: f64,
    norm_t: f64,
    mean_t2: f64,
    norm_p2: f64,
}

impl<'a> WindowSums<'a> {
    /// `None` when there is no window (`width < 3` or the profile is shorter than `width`).
    fn new(y: &'a [f64], width: usize) -> Option<Self> {
        if width < 3 || y.len() < width {
            return None;
        }
        let w = width as f64;
        let half = (w - 1.0) / 2.0;
        let norm_t: f64 = (0..width).map(|k| (k as f64 - half).powi(2)).sum();
        let mean_t2 = norm_t / w;
        let norm_p2: f64 = (0..width)
            .map(|k| ((k as f64 - half).powi(2) - mean_t2).powi(2))
            .sum();
        Some(Self {
            y,
            width,
            half,
            norm_t,
            mean_t2,
            norm_p2,
        })
    }

    /// How many windows the profile has.
    fn count(&self) -> usize {
        self.y.len() - self.width + 1
    }

    fn moments(&self, s: usize) -> (f64, f64, f64) {
        self.y[s..s + self.width].iter().enumerate().fold(
            (0.0, 0.0, 0.0),
            |(m0, m1, m2), (k, &v)| {
                let k = k as f64;
                (m0 + v, m1 + k * v, m2 + k * k * v)
            },
        )
    }

    /// The fits of windows `start..end`; `start` must be a multiple of
    /// [`SLIDING_SUM_REFRESH`], `end` at most [`WindowSums::count`].
    fn fits(&self, start: usize, end: usize) -> impl Iterator<Item = WindowFit> + '_ {
        debug_assert!(start.is_multiple_of(SLIDING_SUM_REFRESH) && end <= self.count());
        let w = self.width as f64;
        let half = self.half;
        let (mut m0, mut m1, mut m2) = (0.0, 0.0, 0.0);
        (start..end).map(move |s| {
            if s % SLIDING_SUM_REFRESH == 0 {
                (m0, m1, m2) = self.moments(s);
            } else {
                // Slide by one: drop y[s - 1] (local index 0), add y[s + width - 1].
                let (out, inc) = (self.y[s - 1], self.y[s + self.width - 1]);
                let n0 = m0 - out + inc;
                let n1 = m1 + w * inc - n0;
                let n2 = m2 + w * w * inc - 2.0 * (m1 + w * inc) + n0;
                (m0, m1, m2) = (n0, n1, n2);
            }
            let c1 = m1 - half * m0;
            let t2y = m2 - 2.0 * half * m1 + half * half * m0;
            let a2 = (t2y - self.mean_t2 * m0) / self.norm_p2;
            WindowFit {
                centre: s as f64 + half,
                a0: m0 / w - a2 * self.mean_t2,
                a1: c1 / self.norm_t,
                a2,
            }
        })
    }

    /// A bound `L` on how far a window's quadratic can rise above its samples anywhere within
    /// half a width of its centre: the fitted value there is `sum h_k(t) y_k` with
    /// `sum h_k = 1`, so it is at most `min + (max - min) sum |h_k(t)|`, and `L` bounds that
    /// sum term by term (so it is at least 1).
    fn overshoot(&self) -> f64 {
        let reach = self.width as f64 / 2.0;
        let reach_p2 = self.mean_t2.max(reach * reach - self.mean_t2);
        (0..self.width)
            .map(|k| {
                let t = k as f64 - self.half;
                1.0 / self.width as f64
                    + t.abs() * reach / self.norm_t
                    + (t * t - self.mean_t2).abs() * reach_p2 / self.norm_p2
            })
            .sum()
    }
}

/// The least-squares quadratic of every window of `width` consecutive samples, in one pass.
#[cfg(test)]
fn window_fits(y: &[f64], width: usize) -> Vec<WindowFit> {
    WindowSums::new(y, width).map_or_else(Vec::new, |sums| sums.fits(0, sums.count()).collect())
}

/// The NI detector's walk over the window fits, one window at a time (rules 3-5 of the crate
/// docs): a range of windows opens at a positive slope (or at the first window, until a slope
/// is seen), takes the zero slopes after it, and closes at a negative slope, which accepts the
/// best window of the range.
struct NiWalk {
    /// A positive slope not yet followed by a negative one.
    rising: bool,
    /// Some window had a non-zero slope.
    seen_slope: bool,
    /// The window of the open range with negative curvature whose vertex lies nearest its
    /// centre (the first of equals), and that vertex.
    best: Option<(WindowFit, f64)>,
    threshold: f64,
    last_sample: f64,
    half_span: f64,
    peaks: Vec<Peak>,
}

impl NiWalk {
    /// No range is open: windows can only matter again after a positive slope.
    fn closed(&self) -> bool {
        !self.rising && self.seen_slope
    }

    fn consider(&mut self, f: WindowFit) {
        if f.a2 < 0.0 {
            let vertex = -f.a1 / (2.0 * f.a2);
            // Strictly nearer replaces (NaN never does): the first of equals stays.
            if self.best.is_none_or(|(_, best)| best.abs() > vertex.abs()) {
                self.best = Some((f, vertex));
            }
        }
    }

    fn accept(&mut self) {
        if let Some((f, vertex)) = self.best.take() {
            let location = f.centre + vertex;
            let amplitude = f.a0 - f.a1 * f.a1 / (4.0 * f.a2);
            if vertex.abs() <= self.half_span
                && (0.0..=self.last_sample).contains(&location)
                && amplitude >= self.threshold
            {
                self.peaks.push(Peak {
                    location,
                    amplitude,
                    second_derivative: 2.0 * f.a2,
                });
            }
        }
    }

    fn step(&mut self, f: WindowFit) {
        if f.a1 > 0.0 {
            self.rising = true;
            self.seen_slope = true;
            self.best = None;
            self.consider(f);
        } else if f.a1 < 0.0 {
            // A falling first slope: the peak may lie in the first half-window.
            if self.rising || !self.seen_slope {
                self.consider(f);
                self.accept();
            }
            self.best = None;
            self.rising = false;
            self.seen_slope = true;
        } else if !self.closed() {
            self.consider(f);
        }
    }

    /// A rising last slope: the peak may lie in the last half-window; when every slope is
    /// exactly zero (one symmetric window, or flat data), every window is tested.
    fn finish(mut self) -> Vec<Peak> {
        if !self.closed() {
            self.accept();
        }
        self.peaks
    }
}

/// Every peak of `y` found with NI Peak Detector semantics (width coerced to >= 3), in order
/// of location. The rules are in the crate docs, "The NI detector".
///
/// Only the windows that can matter are fitted: blocks of [`SLIDING_SUM_REFRESH`] windows
/// whose samples cannot give a fitted amplitude at the threshold
/// ([`WindowSums::overshoot`]) are skipped (a range open into one is walked until it
/// closes), so a row with a high threshold costs little more than a scan of its samples. The
/// peaks are those of fitting every window, to the bit.
///
/// ```
/// use laserprof_peak::ni_peaks;
/// let y = [0.0, 1.0, 4.0, 9.0, 4.0, 1.0, 0.0, 3.0, 5.0, 3.0, 0.0];
/// let peaks = ni_peaks(&y, 3, 4.5);
/// assert_eq!(peaks.len(), 2);
/// assert!((peaks[0].location - 3.0).abs() < 1e-12);
/// assert!((peaks[1].amplitude - 5.0).abs() < 1e-12);
/// ```
pub fn ni_peaks(y: &[f64], width: usize, threshold: f64) -> Vec<Peak> {
    ni_peaks_of(y, width, threshold, all_finite(y))
}

/// [`ni_peaks`] of samples known to be all finite (`finite`) or not.
fn ni_peaks_of(y: &[f64], width: usize, threshold: f64, finite: bool) -> Vec<Peak> {
    let width = width.max(3);
    let mut walk = NiWalk {
        rising: false,
        seen_slope: false,
        best: None,
        threshold,
        last_sample: y.len() as f64 - 1.0,
        half_span: width as f64 / 2.0,
        peaks: Vec::new(),
    };
    let Some(sums) = WindowSums::new(y, width) else {
        return walk.finish();
    };
    let windows = sums.count();
    let block = SLIDING_SUM_REFRESH;
    let blocks = windows.div_ceil(block);
    let block_windows = |b: usize| b * block..((b + 1) * block).min(windows);
    // Skipping needs finite samples and threshold (the bound says nothing about NaN).
    let may_skip = threshold.is_finite() && finite;
    let overshoot = sums.overshoot();
    let cold = |b: usize| {
        // Every block has samples, all finite when skipping.
        let covered = &y[b * block..((b + 1) * block + width - 1).min(y.len())];
        let Some((low, high)) = value_range(covered) else {
            return false;
        };
        // The margin covers the rounding of the fits (far below 1e-6 of the samples).
        let bound = low + (high - low) * overshoot + 1e-6 * (low.abs() + high.abs());
        bound < threshold
    };
    let has_slope = |b: usize| {
        let range = block_windows(b);
        sums.fits(range.start, range.end).any(|f| f.a1.abs() > 0.0)
    };
    // The first block skipped since the last one walked.
    let mut skipped_from: Option<usize> = None;
    for b in 0..blocks {
        if may_skip && cold(b) {
            if walk.closed() {
                skipped_from.get_or_insert(b);
                continue;
            }
            // A range open into a cold block: one of its windows may still be the range's
            // best, so the block is walked until the range closes (in noise, a window or
            // two), and the rest skipped like a cold block.
            let range = block_windows(b);
            let mut walked = range.start;
            for f in sums.fits(range.start, range.end) {
                walk.step(f);
                walked += 1;
                if walk.closed() {
                    break;
                }
            }
            if walked < range.end {
                skipped_from = Some(b);
            }
            continue;
        }
        if let Some(first) = skipped_from.take() {
            // A range may have opened in the skipped blocks and reached this one over zero
            // slopes: walk again from the last skipped block with a non-zero slope (ranges
            // that close inside skipped blocks have no window at the threshold; the windows
            // of a block walked until a range closed are walked again, which changes nothing
            // for the same reason).
            if let Some(from) = (first..b).rev().find(|&p| has_slope(p)) {
                for f in sums.fits(from * block, b * block) {
                    walk.step(f);
                }
            }
        }
        let range = block_windows(b);
        for f in sums.fits(range.start, range.end) {
            walk.step(f);
        }
    }
    walk.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quadratic(n: usize, x0: f64, top: f64, a: f64) -> Vec<f64> {
        (0..n).map(|i| top - a * (i as f64 - x0).powi(2)).collect()
    }

    fn point_gaussian(n: usize, x0: f64, sigma: f64, height: f64) -> Vec<f64> {
        (0..n)
            .map(|i| height * (-(i as f64 - x0).powi(2) / (2.0 * sigma * sigma)).exp())
            .collect()
    }

    #[test]
    fn all_finite_finds_every_non_finite_sample_wherever_it_is() {
        let finite = [
            0.0,
            -0.0,
            1.0,
            -3.5,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            5e-324,
        ];
        for n in [1, 2, 3, 7, 8, 9, 31, 64] {
            let clean: Vec<f64> = (0..n).map(|i| finite[i % finite.len()]).collect();
            assert!(all_finite(&clean));
            for bad in [f64::NAN, -f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                for at in 0..n {
                    let mut y = clean.clone();
                    y[at] = bad;
                    assert!(!all_finite(&y), "{bad} at {at} of {n}");
                }
            }
        }
        assert!(all_finite(&[]));
    }

    #[test]
    fn ni_is_exact_on_quadratics_for_every_width() {
        for width in [3, 4, 5, 7, 8, 11] {
            for x0 in [9.0, 9.3, 9.5, 9.77] {
                let y = quadratic(21, x0, 50.0, 0.5);
                let peaks = ni_peaks(&y, width, 0.0);
                assert_eq!(peaks.len(), 1, "width {width} x0 {x0}");
                assert!(
                    (peaks[0].location - x0).abs() < 1e-9,
                    "width {width} x0 {x0}"
                );
                assert!((peaks[0].amplitude - 50.0).abs() < 1e-9);
                assert!((peaks[0].second_derivative + 1.0).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn sliding_window_fits_match_a_qr_least_squares_fit_of_each_window() {
        // Pseudo-random floats with an offset, longer than the refresh period.
        let y: Vec<f64> = (0..700)
            .map(|i| 1000.0 + 50.0 * (i as f64 * 0.37).sin() + ((i * 7919) % 101) as f64 / 7.0)
            .collect();
        for width in [3, 4, 5, 8, 13] {
            let fits = window_fits(&y, width);
            assert_eq!(fits.len(), y.len() - width + 1);
            for (s, f) in fits.iter().enumerate().step_by(7) {
                let half = (width - 1) as f64 / 2.0;
                let design =
                    nalgebra::DMatrix::from_fn(width, 3, |k, p| (k as f64 - half).powi(p as i32));
                let rhs = nalgebra::DVector::from_column_slice(&y[s..s + width]);
                let qr = design.qr();
                let coef = qr
                    .r()
                    .solve_upper_triangular(&(qr.q().transpose() * rhs))
                    .unwrap();
                // 1e-9 of samples near 1000 (1e-12 relative): far below any location error
                // that matters, and far above the O(1) update's rounding (see its constant).
                assert!((f.a0 - coef[0]).abs() < 1e-9, "width {width} window {s}");
                assert!((f.a1 - coef[1]).abs() < 1e-9, "width {width} window {s}");
                assert!((f.a2 - coef[2]).abs() < 1e-9, "width {width} window {s}");
                assert_eq!(f.centre, s as f64 + half);
            }
        }
    }

    /// The NI detector as first written: every window fitted into a vector, then the walk over
    /// slices of it. The reference the windowed search must match to the bit.
    fn ni_peaks_fitting_every_window(y: &[f64], width: usize, threshold: f64) -> Vec<Peak> {
        let width = width.max(3);
        let fits = window_fits(y, width);
        let mut out = Vec::new();
        let last_sample = y.len() as f64 - 1.0;
        let half_span = width as f64 / 2.0;
        let mut accept = |range: &[WindowFit]| {
            let best = range
                .iter()
                .filter(|f| f.a2 < 0.0)
                .map(|f| (f, -f.a1 / (2.0 * f.a2)))
                .min_by(|a, b| {
                    a.1.abs()
                        .partial_cmp(&b.1.abs())
                        .unwrap_or(std::cmp::Ordering::Equal)
                });
            if let Some((f, vertex)) = best {
                let location = f.centre + vertex;
                let amplitude = f.a0 - f.a1 * f.a1 / (4.0 * f.a2);
                if vertex.abs() <= half_span
                    && (0.0..=last_sample).contains(&location)
                    && amplitude >= threshold
                {
                    out.push(Peak {
                        location,
                        amplitude,
                        second_derivative: 2.0 * f.a2,
                    });
                }
            }
        };
        let mut rising: Option<usize> = None;
        let mut seen_slope = false;
        for (s, f) in fits.iter().enumerate() {
            if f.a1 > 0.0 {
                rising = Some(s);
                seen_slope = true;
            } else if f.a1 < 0.0 {
                match rising.take() {
                    Some(r) => accept(&fits[r..=s]),
                    None if !seen_slope => accept(&fits[..=s]),
                    None => {}
                }
                seen_slope = true;
            }
        }
        if let Some(r) = rising {
            accept(&fits[r..]);
        } else if !seen_slope && !fits.is_empty() {
            accept(&fits);
        }
        out
    }

    /// The candidate search as first written: every sample visited.
    fn local_maxima_sample_by_sample(y: &[f64], threshold: f64) -> Vec<usize> {
        let n = y.len();
        let mut out = Vec::new();
        let mut i = 1;
        while i + 1 < n {
            if y[i] > y[i - 1] {
                let mut j = i;
                while j + 1 < n && y[j + 1] == y[i] {
                    j += 1;
                }
                if j + 1 < n && y[j + 1] < y[i] && y[i] >= threshold {
                    out.push((i + j) / 2);
                }
                i = j + 1;
            } else {
                i += 1;
            }
        }
        out
    }

    /// A laser-like profile from a seed: a background with a slope and noise, a few stripes
    /// (some clipped flat at `clip`), flat runs (exact zero slopes), integer or not.
    fn random_profile(seed: u64, len: usize, clip: f64, integer: bool) -> Vec<f64> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let background = rng.random_range(0.0..60.0);
        let slope = rng.random_range(-0.05..0.05);
        let noise = rng.random_range(0.0..6.0);
        let stripes: Vec<(f64, f64, f64)> = (0..rng.random_range(0..4))
            .map(|_| {
                (
                    rng.random_range(-5.0..len as f64 + 5.0),
                    rng.random_range(0.5..6.0),
                    rng.random_range(5.0..400.0),
                )
            })
            .collect();
        let mut y: Vec<f64> = (0..len)
            .map(|i| {
                let x = i as f64;
                let stripe: f64 = stripes
                    .iter()
                    .map(|&(c, s, a)| a * (-(x - c).powi(2) / (2.0 * s * s)).exp())
                    .sum();
                let v = background + slope * x + stripe + noise * rng.random_range(-1.0..1.0);
                v.clamp(0.0, clip)
            })
            .collect();
        for _ in 0..rng.random_range(0..3) {
            let start = rng.random_range(0..len.max(1));
            let level = y.get(start).copied().unwrap_or(0.0);
            let end = (start + rng.random_range(1..40)).min(len);
            y[start..end].fill(level);
        }
        if integer {
            for v in &mut y {
                *v = v.round();
            }
        }
        y
    }

    /// Thresholds that put the skipping to work: a sample's value (ties), just beside one, far
    /// below and above everything.
    fn thresholds_for(y: &[f64], pick: usize) -> [f64; 5] {
        let v = y.get(pick % y.len().max(1)).copied().unwrap_or(0.0);
        let top = y.iter().copied().fold(0.0, f64::max);
        [v, v + 0.25, v - 1e-9, -1e9, 0.6 * top]
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(400))]

        #[test]
        fn windowed_ni_search_gives_the_peaks_of_fitting_every_window(
            seed in proptest::prelude::any::<u64>(),
            len in 0usize..400,
            width in 0usize..14,
            integer in proptest::prelude::any::<bool>(),
            pick in proptest::prelude::any::<usize>(),
        ) {
            let y = random_profile(seed, len, 255.0, integer);
            for threshold in thresholds_for(&y, pick) {
                proptest::prop_assert_eq!(
                    ni_peaks(&y, width, threshold),
                    ni_peaks_fitting_every_window(&y, width, threshold),
                    "width {} threshold {}", width, threshold
                );
            }
        }

        #[test]
        fn candidate_search_skipping_the_low_samples_finds_the_same_maxima(
            seed in proptest::prelude::any::<u64>(),
            len in 0usize..400,
            integer in proptest::prelude::any::<bool>(),
            pick in proptest::prelude::any::<usize>(),
        ) {
            let y = random_profile(seed, len, 255.0, integer);
            for threshold in thresholds_for(&y, pick).into_iter().chain([f64::NAN]) {
                proptest::prop_assert_eq!(
                    local_maxima(&y, threshold),
                    local_maxima_sample_by_sample(&y, threshold),
                    "threshold {}", threshold
                );
            }
        }
    }

    #[test]
    fn ni_skips_nothing_it_should_not_on_flat_tops_and_long_zero_slopes() {
        // A saturated plateau (every window inside it has slope exactly 0) preceded by a long
        // flat run below the threshold: the range opens far from the samples at the threshold.
        let mut y = vec![10.0; 300];
        for (i, v) in y.iter_mut().enumerate().take(240).skip(100) {
            *v = if (150..200).contains(&i) {
                255.0
            } else {
                10.0 + (i as f64 - 100.0) * 0.01
            };
        }
        for width in [3, 5, 8] {
            for threshold in [20.0, 200.0, 255.0, 256.0] {
                assert_eq!(
                    ni_peaks(&y, width, threshold),
                    ni_peaks_fitting_every_window(&y, width, threshold),
                    "width {width} threshold {threshold}"
                );
            }
        }
        // Non-finite samples are never skipped over.
        let mut z = y.clone();
        z[20] = f64::NAN;
        assert_eq!(
            ni_peaks(&z, 5, 200.0).len(),
            ni_peaks_fitting_every_window(&z, 5, 200.0).len()
        );
    }

    #[test]
    fn ni_coerces_width_to_three() {
        let y = quadratic(9, 3.4, 10.0, 1.0);
        for w in [0, 1, 2] {
            assert_eq!(ni_peaks(&y, w, 0.0), ni_peaks(&y, 3, 0.0));
        }
        let d = detect(
            &y,
            &DetectorOptions {
                width: 1,
                ..DetectorOptions::default()
            },
        )
        .unwrap();
        assert_eq!(d.width_used, Some(3));
    }

    #[test]
    fn ni_threshold_rejects_low_fitted_amplitudes() {
        let mut y = point_gaussian(40, 10.2, 2.0, 100.0);
        for (i, v) in point_gaussian(40, 28.6, 2.0, 40.0).iter().enumerate() {
            y[i] += v;
        }
        let all = ni_peaks(&y, 5, 0.0);
        assert_eq!(all.len(), 2);
        let high = ni_peaks(&y, 5, 50.0);
        assert_eq!(high.len(), 1);
        assert!((high[0].location - 10.2).abs() < 0.05);
        // The fitted amplitude, not the sample, is tested: a threshold just above the fitted
        // amplitude of the small peak removes it.
        let small = all[1].amplitude;
        assert_eq!(ni_peaks(&y, 5, small + 1e-9).len(), 1);
        assert_eq!(ni_peaks(&y, 5, small - 1e-9).len(), 2);
    }

    #[test]
    fn ni_finds_several_peaks_each_once_and_valleys() {
        let centres = [5.3, 17.8, 30.5, 44.1];
        let mut y = vec![0.0; 50];
        for (k, c) in centres.iter().enumerate() {
            for (i, v) in point_gaussian(50, *c, 1.8, 50.0 + 10.0 * k as f64)
                .iter()
                .enumerate()
            {
                y[i] += v;
            }
        }
        for width in [3, 5, 7] {
            let peaks = ni_peaks(&y, width, 10.0);
            assert_eq!(peaks.len(), 4, "width {width}");
            for (p, c) in peaks.iter().zip(centres) {
                assert!((p.location - c).abs() < 0.15, "{} vs {c}", p.location);
                assert!(p.second_derivative < 0.0);
            }
        }
        let inverted: Vec<f64> = y.iter().map(|v| 100.0 - v).collect();
        let valleys = detect(
            &inverted,
            &DetectorOptions {
                polarity: Polarity::Valleys,
                threshold: Some(90.0),
                selection: Selection::All,
                ..DetectorOptions::default()
            },
        )
        .unwrap();
        let peaks = ni_peaks(&y, 5, 10.0);
        assert_eq!(valleys.peaks.len(), 4);
        for (v, p) in valleys.peaks.iter().zip(&peaks) {
            assert!((v.location - p.location).abs() < 1e-12);
            assert!((v.amplitude - (100.0 - p.amplitude)).abs() < 1e-9);
            assert!(v.second_derivative > 0.0);
        }
        // The dissertation's selection keeps the deepest valley (the tallest peak).
        let deepest = detect(
            &inverted,
            &DetectorOptions {
                polarity: Polarity::Valleys,
                threshold: Some(90.0),
                ..DetectorOptions::default()
            },
        )
        .unwrap();
        assert_eq!(deepest.peaks_found, 4);
        assert!((deepest.peaks[0].location - 44.1).abs() < 0.15);
    }

    #[test]
    fn ni_reports_peaks_at_the_edges_but_not_outside() {
        // Vertex in the first half-window.
        let y = quadratic(12, 0.7, 20.0, 1.0);
        let p = ni_peaks(&y, 5, -1e9);
        assert_eq!(p.len(), 1);
        assert!((p[0].location - 0.7).abs() < 1e-9);
        // Vertex in the last half-window.
        let y = quadratic(12, 10.6, 20.0, 1.0);
        let p = ni_peaks(&y, 5, -1e9);
        assert_eq!(p.len(), 1);
        assert!((p[0].location - 10.6).abs() < 1e-9);
        // Vertex outside the data: nothing.
        let y = quadratic(12, -1.5, 20.0, 1.0);
        assert!(ni_peaks(&y, 5, -1e9).is_empty());
        let y = quadratic(12, 12.5, 20.0, 1.0);
        assert!(ni_peaks(&y, 5, -1e9).is_empty());
        // Flat and too short.
        assert!(ni_peaks(&[3.0; 10], 3, 0.0).is_empty());
        assert!(ni_peaks(&[1.0, 2.0], 3, 0.0).is_empty());
        assert!(ni_peaks(&[], 3, 0.0).is_empty());
    }

    #[test]
    fn fallback_decrements_the_width_and_records_it() {
        // A narrow peak on 7 samples: no window of 9 fits, so width 9 finds nothing.
        let y = [0.0, 1.0, 6.0, 10.0, 6.0, 1.0, 0.0];
        // Seven samples are all stripe, no background to measure noise on: a fixed threshold.
        let opts = DetectorOptions {
            width: 9,
            threshold: Some(0.0),
            ..DetectorOptions::default()
        };
        let d = detect(&y, &opts).unwrap();
        assert_eq!(d.width_used, Some(7));
        assert_eq!(d.peaks.len(), 1);
        assert!((d.peaks[0].location - 3.0).abs() < 1e-12);
        let off = detect(
            &y,
            &DetectorOptions {
                fallback: false,
                ..opts
            },
        )
        .unwrap();
        assert!(off.peaks.is_empty());
        assert_eq!(off.width_used, Some(9));
        assert_eq!(off.peaks_found, 0);
    }

    #[test]
    fn three_point_methods_are_exact_on_their_models() {
        for x0 in [10.0, 10.2, 10.5, 10.81] {
            let q = quadratic(21, x0, 80.0, 2.0);
            let p = find_peaks(&q, Method::Parabolic3, 0.0, None);
            assert_eq!(p.len(), 1);
            assert!((p[0].location - x0).abs() < 1e-12);
            assert!((p[0].amplitude - 80.0).abs() < 1e-9);
            assert!((p[0].second_derivative + 4.0).abs() < 1e-9);
            let b = find_peaks(&q, Method::BlaisRioux, 0.0, None);
            assert_eq!(b.len(), 1);
            assert!((b[0].location - x0).abs() < 1e-12, "blais-rioux {x0}");
            let g = point_gaussian(21, x0, 1.3, 200.0);
            let p = find_peaks(&g, Method::Gauss3, 1.0, None);
            assert_eq!(p.len(), 1);
            assert!((p[0].location - x0).abs() < 1e-12);
            assert!((p[0].amplitude - 200.0).abs() < 1e-9);
            assert!((p[0].second_derivative + 200.0 / 1.69).abs() < 1e-6);
        }
    }

    #[test]
    fn gauss3_falls_back_to_parabola_on_non_positive_samples() {
        let y = [0.0, 0.0, 5.0, 8.0, 0.0, 0.0];
        let g = find_peaks(&y, Method::Gauss3, 0.0, None);
        let p = find_peaks(&y, Method::Parabolic3, 0.0, None);
        assert_eq!(g, p);
        assert_eq!(g.len(), 1);
    }

    #[test]
    fn com_is_exact_on_symmetric_profiles() {
        // The sampled centre of mass is exact when the profile's Fourier transform vanishes
        // at the non-zero integers: a triangle of integer half-width, and (to 1e-9) a
        // Gaussian of sigma >= 1.
        for x0 in [7.0, 7.25, 7.5, 7.9] {
            let tri: Vec<f64> = (0..16)
                .map(|i| (2.0 - (i as f64 - x0).abs()).max(0.0))
                .collect();
            let p = find_peaks(&tri, Method::Com, 0.0, None);
            assert_eq!(p.len(), 1);
            assert!((p[0].location - x0).abs() < 1e-12);
            let g = point_gaussian(30, x0 + 5.0, 1.5, 100.0);
            let p = find_peaks(&g, Method::Com, 0.0, None);
            assert!((p[0].location - x0 - 5.0).abs() < 1e-6);
        }
        // Two runs above the threshold are two peaks.
        let y = [0.0, 5.0, 7.0, 5.0, 0.0, 0.0, 6.0, 6.0, 0.0];
        let p = find_peaks(&y, Method::Com, 1.0, None);
        assert_eq!(p.len(), 2);
        assert!((p[0].location - 2.0).abs() < 1e-12);
        assert!((p[1].location - 6.5).abs() < 1e-12);
    }

    #[test]
    fn gauss_fit_fits_only_the_highest_candidates() {
        // 30 separate stripes of rising height: at threshold 0 gauss-fit keeps the 16 highest,
        // the cheap methods every one.
        let mut y = vec![10.0; 600];
        for k in 0..30 {
            let stripe = point_gaussian(600, 10.0 + 20.0 * k as f64, 1.5, 50.0 + 5.0 * k as f64);
            for (v, s) in y.iter_mut().zip(stripe) {
                *v += s;
            }
        }
        let fitted = find_peaks(&y, Method::GaussFit, 0.0, None);
        assert_eq!(fitted.len(), GAUSS_FIT_MAX_CANDIDATES);
        for (p, k) in fitted.iter().zip(30 - GAUSS_FIT_MAX_CANDIDATES..30) {
            assert!(
                (p.location - (10.0 + 20.0 * k as f64)).abs() < 0.05,
                "{p:?}"
            );
        }
        assert_eq!(find_peaks(&y, Method::Parabolic3, 0.0, None).len(), 30);
    }

    #[test]
    fn gauss_fit_gives_one_peak_per_stripe_in_order_of_location() {
        // A wide stripe whose top a speckle dip splits into two local maxima (samples 99 and
        // 101), and a narrow stripe 14 px beside it: three candidates, two stripes.
        let mut y = vec![10.0; 200];
        for (x0, sigma, height) in [(100.2, 3.0, 200.0), (114.0, 1.5, 120.0)] {
            for (v, s) in y.iter_mut().zip(point_gaussian(200, x0, sigma, height)) {
                *v += s;
            }
        }
        y[100] -= 20.0;
        assert_eq!(local_maxima(&y, 50.0), [99, 101, 114]);
        let peaks = find_peaks(&y, Method::GaussFit, 50.0, None);
        assert_eq!(peaks.len(), 2, "{peaks:?}");
        // The dip pulls the wide stripe's centre (0.2 px); the wide stripe's flank under the
        // narrow one's window pulls that (0.06 px).
        assert!((peaks[0].location - 100.2).abs() < 0.3, "{peaks:?}");
        assert!((peaks[1].location - 114.0).abs() < 0.1, "{peaks:?}");
        // The wide stripe's two fits (from windows about either maximum) lie 0.15 px apart,
        // within their widths; the brighter is kept, so the default selection is the one it
        // would be without the merging.
        let fit_at = |c| fit::gauss_fit_at(&y, c, None, FitRules::Row).unwrap();
        let (left, right) = (fit_at(99), fit_at(101));
        let apart = (left.peak.location - right.peak.location).abs();
        assert!(
            apart > 0.01 && apart < left.width.min(right.width),
            "{left:?} {right:?}"
        );
        let brighter = if right.peak.amplitude > left.peak.amplitude {
            right
        } else {
            left
        };
        assert_eq!(peaks[0], brighter.peak);
    }

    #[test]
    fn default_com_cuts_the_run_to_the_peak_over_its_background() {
        // A stripe on top of a broad hump that is all above the row's threshold: com with
        // a fixed threshold weighs the hump too; the default weighs only the stripe.
        let y: Vec<f64> = (0..400)
            .map(|i| {
                let x = i as f64;
                let hump = 60.0 * (-(x - 150.0).powi(2) / (2.0 * 40.0 * 40.0)).exp();
                let ripple = [0.0, 1.0, -1.0, 0.5, -0.5][i % 5];
                20.0 + hump + ripple + point_gaussian(400, 170.4, 2.0, 120.0)[i]
            })
            .collect();
        let com = |threshold| {
            let options = DetectorOptions {
                method: Method::Com,
                threshold,
                ..DetectorOptions::default()
            };
            detect(&y, &options).unwrap()
        };
        let default = com(None);
        assert_eq!(default.peaks_found, 1);
        assert!(
            (default.peaks[0].location - 170.4).abs() < 0.2,
            "{default:?}"
        );
        let fixed = com(Some(default.threshold));
        assert!((fixed.peaks[0].location - 170.4).abs() > 5.0, "{fixed:?}");
    }

    #[test]
    fn selection_picks_as_documented() {
        let mk = |l, a| Peak {
            location: l,
            amplitude: a,
            second_derivative: -1.0,
        };
        let peaks = vec![mk(1.0, 5.0), mk(2.0, 9.0), mk(3.0, 9.0), mk(4.0, 2.0)];
        assert_eq!(
            select(peaks.clone(), Selection::MaxAmplitude),
            vec![mk(2.0, 9.0)]
        );
        assert_eq!(select(peaks.clone(), Selection::First), vec![mk(1.0, 5.0)]);
        assert_eq!(select(peaks.clone(), Selection::Last), vec![mk(4.0, 2.0)]);
        assert_eq!(select(peaks.clone(), Selection::All), peaks);
        assert!(select(Vec::new(), Selection::MaxAmplitude).is_empty());
    }

    #[test]
    fn non_finite_samples_are_an_error_naming_the_index() {
        let err = detect(&[1.0, f64::NAN, 2.0], &DetectorOptions::default()).unwrap_err();
        assert!(err.to_string().contains("sample 1"), "{err}");
    }

    #[test]
    fn names_round_trip() {
        for m in Method::ALL {
            assert_eq!(m.name().parse::<Method>().unwrap(), m);
        }
        assert!("bogus".parse::<Method>().unwrap_err().contains("gauss-fit"));
        assert_eq!("all".parse::<Selection>().unwrap(), Selection::All);
    }
}
