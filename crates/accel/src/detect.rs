//! Automatic detection of static intervals in a continuous log.
//!
//! The moving variance (sum of the three axes' variances over a centred window) is compared
//! with thresholds that are multiples of the log's noise floor, the 10th percentile of the
//! moving variance (so at least a tenth of the log must be static). A run of samples below the
//! threshold at least `min_samples` long is a static interval; since each window is centred,
//! samples whose window reaches into a move are excluded. Every threshold is tried and
//! reported; the chosen one is the smallest whose interval count equals the next one's
//! (the count has stopped changing: tighter thresholds split or drop static intervals, looser
//! ones eventually swallow moves), or, if the count never settles, the one with the most
//! intervals.

use std::ops::Range;

use serde::{Deserialize, Serialize};

use crate::error::{AccelError, Result};
use crate::readings::Sample;

/// Parameters of the detector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectionParams {
    /// Width of the centred moving-variance window, samples (odd; an even value is rounded up).
    pub window: usize,
    /// Shortest static interval accepted, samples.
    pub min_samples: usize,
    /// Thresholds to try, as multiples of the noise floor, ascending.
    pub factors: Vec<f64>,
}

impl Default for DetectionParams {
    fn default() -> Self {
        Self {
            window: 21,
            min_samples: 50,
            factors: vec![1.5, 2.0, 3.0, 5.0, 8.0, 13.0, 20.0, 50.0, 100.0],
        }
    }
}

/// One threshold tried.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ThresholdTrial {
    /// The multiple of the noise floor.
    pub factor: f64,
    /// The moving-variance threshold (reading units squared).
    pub threshold: f64,
    /// The number of static intervals it gave.
    pub intervals: usize,
}

/// The outcome of the detection.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StaticDetection {
    /// The parameters used.
    pub params: DetectionParams,
    /// The noise floor (10th percentile of the moving variance).
    pub noise_floor: f64,
    /// Every threshold tried, in order.
    pub trials: Vec<ThresholdTrial>,
    /// Index into `trials` of the chosen threshold.
    pub chosen: usize,
    /// The static intervals at the chosen threshold, as sample index ranges.
    pub intervals: Vec<Range<usize>>,
}

/// Finds static intervals in a continuous log.
///
/// # Errors
/// [`AccelError::InvalidParameter`] for a window below 3, `min_samples` below 2 or no factors;
/// [`AccelError::TooFew`] for a log shorter than the window; [`AccelError::NoStaticIntervals`]
/// when the log is constant (zero variance everywhere: a stuck sensor, or one pose with the
/// noise below one ADC step) or no threshold finds an interval.
pub fn detect_static_intervals(
    samples: &[Sample],
    params: &DetectionParams,
) -> Result<StaticDetection> {
    if params.window < 3 || params.min_samples < 2 || params.factors.is_empty() {
        return Err(AccelError::InvalidParameter(
            "static detection needs a window of at least 3 samples, intervals of at least 2 and one threshold factor".into(),
        ));
    }
    let half = params.window / 2;
    let w = 2 * half + 1;
    let n = samples.len();
    if n < w.max(params.min_samples) {
        return Err(AccelError::TooFew {
            what: "samples in the log for static detection".into(),
            got: n,
            need: w.max(params.min_samples),
        });
    }
    let movvar = moving_variance(samples, half);
    if movvar.iter().filter(|v| v.is_finite()).all(|&v| v == 0.0) {
        return Err(AccelError::NoStaticIntervals(
            "the log is constant (zero variance in every window): a stuck sensor or a single pose; nothing separates one pose from another".into(),
        ));
    }
    let mut sorted: Vec<f64> = movvar.iter().copied().filter(|v| v.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    let mut floor = sorted[sorted.len() / 10];
    if floor <= 0.0 {
        // Quantised, nearly noiseless static stretches: use the smallest non-zero variance.
        floor = sorted
            .iter()
            .copied()
            .find(|&v| v > 0.0)
            .unwrap_or(f64::MIN_POSITIVE);
    }
    let runs_at = |threshold: f64| -> Vec<Range<usize>> {
        let mut runs = Vec::new();
        let mut start: Option<usize> = None;
        for (i, &v) in movvar.iter().enumerate() {
            let quiet = v.is_finite() && v < threshold;
            match (quiet, start) {
                (true, None) => start = Some(i),
                (false, Some(s)) => {
                    if i - s >= params.min_samples {
                        runs.push(s..i);
                    }
                    start = None;
                }
                _ => {}
            }
        }
        if let Some(s) = start
            && n - s >= params.min_samples
        {
            runs.push(s..n);
        }
        runs
    };
    let all: Vec<(ThresholdTrial, Vec<Range<usize>>)> = params
        .factors
        .iter()
        .map(|&factor| {
            let threshold = factor * floor;
            let runs = runs_at(threshold);
            (
                ThresholdTrial {
                    factor,
                    threshold,
                    intervals: runs.len(),
                },
                runs,
            )
        })
        .collect();
    let counts: Vec<usize> = all.iter().map(|(t, _)| t.intervals).collect();
    let stable =
        (0..counts.len().saturating_sub(1)).find(|&i| counts[i] > 0 && counts[i] == counts[i + 1]);
    let chosen = match stable {
        Some(i) => i,
        None => {
            let max = counts.iter().copied().max().unwrap_or(0);
            counts.iter().position(|&c| c == max).unwrap_or(0)
        }
    };
    let trials: Vec<ThresholdTrial> = all.iter().map(|(t, _)| t.clone()).collect();
    if counts[chosen] == 0 {
        let tried: Vec<String> = trials
            .iter()
            .map(|t| format!("{:.3e}", t.threshold))
            .collect();
        return Err(AccelError::NoStaticIntervals(format!(
            "no run of {} quiet samples at any threshold tried ({}; noise floor {floor:.3e})",
            params.min_samples,
            tried.join(", ")
        )));
    }
    let intervals = all[chosen].1.clone();
    Ok(StaticDetection {
        params: params.clone(),
        noise_floor: floor,
        trials,
        chosen,
        intervals,
    })
}

/// Total (three-axis) variance over the centred window `i - half ..= i + half`; the first and
/// last `half` samples get infinity (their window is incomplete). Prefix sums of the samples
/// minus their overall mean keep the cancellation small.
fn moving_variance(samples: &[Sample], half: usize) -> Vec<f64> {
    let n = samples.len();
    let w = 2 * half + 1;
    let mean = samples.iter().map(|s| s.v).sum::<nalgebra::Vector3<f64>>() / n as f64;
    let mut s1 = vec![[0.0; 3]; n + 1];
    let mut s2 = vec![[0.0; 3]; n + 1];
    for (i, s) in samples.iter().enumerate() {
        for a in 0..3 {
            let x = s.v[a] - mean[a];
            s1[i + 1][a] = s1[i][a] + x;
            s2[i + 1][a] = s2[i][a] + x * x;
        }
    }
    (0..n)
        .map(|i| {
            if i < half || i + half >= n {
                return f64::INFINITY;
            }
            let (lo, hi) = (i - half, i + half + 1);
            (0..3)
                .map(|a| {
                    let sum = s1[hi][a] - s1[lo][a];
                    let sq = s2[hi][a] - s2[lo][a];
                    ((sq - sum * sum / w as f64) / (w - 1) as f64).max(0.0)
                })
                .sum()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn sample(i: usize, v: Vector3<f64>) -> Sample {
        Sample {
            t: i as f64 * 0.01,
            v,
            pose: None,
            line: i as u64 + 2,
        }
    }

    /// A deterministic pseudo-noise in [-1, 1] (no RNG needed for this unit test).
    fn wobble(i: usize, axis: usize) -> f64 {
        ((i * 7919 + axis * 104_729) % 1000) as f64 / 500.0 - 1.0
    }

    #[test]
    fn finds_three_static_stretches_separated_by_moves() {
        let mut samples = Vec::new();
        let poses = [Vector3::z(), Vector3::x(), -Vector3::y()];
        for (p, pose) in poses.iter().enumerate() {
            for _ in 0..200 {
                let i = samples.len();
                let noise = Vector3::new(wobble(i, 0), wobble(i, 1), wobble(i, 2)) * 1e-3;
                samples.push(sample(i, pose + noise));
            }
            if p + 1 < poses.len() {
                for k in 0..100 {
                    let i = samples.len();
                    let f = k as f64 / 100.0;
                    let v = pose * (1.0 - f)
                        + poses[p + 1] * f
                        + Vector3::new(wobble(i, 0), wobble(i, 1), 0.0) * 0.05;
                    samples.push(sample(i, v));
                }
            }
        }
        let d = detect_static_intervals(&samples, &DetectionParams::default()).unwrap();
        assert_eq!(d.intervals.len(), 3, "{:?}", d.trials);
        assert!(d.trials.len() == DetectionParams::default().factors.len());
        // Each interval lies inside its static stretch.
        for (k, r) in d.intervals.iter().enumerate() {
            let start = k * 300;
            assert!(r.start >= start && r.end <= start + 200, "{r:?}");
            assert!(r.len() > 150);
        }
    }

    #[test]
    fn constant_log_is_a_clear_error() {
        let samples: Vec<Sample> = (0..500)
            .map(|i| sample(i, Vector3::new(0.0, 0.0, 1.0)))
            .collect();
        let e = detect_static_intervals(&samples, &DetectionParams::default()).unwrap_err();
        assert!(matches!(e, AccelError::NoStaticIntervals(_)));
        assert!(e.to_string().contains("constant"), "{e}");
        let short: Vec<Sample> = samples[..10].to_vec();
        assert!(matches!(
            detect_static_intervals(&short, &DetectionParams::default()),
            Err(AccelError::TooFew { .. })
        ));
    }
}
