//! Summaries of one sample: n, mean, standard deviation, and the confidence interval of the
//! mean by z (the dissertation's `1.96 sigma / sqrt(n)`, Eq. 7.6) and by Student t.

use serde::Serialize;

use crate::StatsError;
use crate::dist;
use crate::json;
use crate::lsq::power_of_two_inverse;

/// A symmetric interval `centre +/- half_width`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    /// Low end.
    #[serde(serialize_with = "json::num")]
    pub low: f64,
    /// High end.
    #[serde(serialize_with = "json::num")]
    pub high: f64,
    /// Half-width: the critical value times the standard error.
    #[serde(serialize_with = "json::num")]
    pub half_width: f64,
    /// The critical value used (z or t).
    #[serde(serialize_with = "json::num")]
    pub critical: f64,
}

/// Descriptive statistics of a sample.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Sample size.
    pub n: usize,
    /// Arithmetic mean.
    #[serde(serialize_with = "json::num")]
    pub mean: f64,
    /// Sample standard deviation (divisor `n - 1`).
    #[serde(serialize_with = "json::num")]
    pub sd: f64,
    /// Standard error of the mean `sd / sqrt(n)`.
    #[serde(serialize_with = "json::num")]
    pub se_mean: f64,
    /// Smallest value.
    #[serde(serialize_with = "json::num")]
    pub min: f64,
    /// Largest value.
    #[serde(serialize_with = "json::num")]
    pub max: f64,
}

impl Summary {
    /// Summarises `values` (two-pass mean and variance, scaled so that values near the
    /// limits of `f64`, 1e308 or 1e-300, give finite, correctly rounded results).
    ///
    /// # Errors
    /// [`StatsError::TooFewPoints`] for fewer than 2 values; [`StatsError::NonFinite`] for NaN
    /// or infinite values.
    pub fn of(values: &[f64]) -> Result<Self, StatsError> {
        if values.len() < 2 {
            return Err(StatsError::TooFewPoints {
                what: "a standard deviation".into(),
                needed: 2,
                got: values.len(),
            });
        }
        if let Some(index) = values.iter().position(|v| !v.is_finite()) {
            return Err(StatsError::NonFinite {
                what: "sample value".into(),
                index,
                value: values[index],
            });
        }
        let n = values.len();
        // Two passes on values scaled by a power of two (exact) to a largest magnitude near
        // 1: neither the sum near f64::MAX nor the squares of tiny values leave the range.
        let largest = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let inverse = power_of_two_inverse(largest);
        let scaled_mean = values.iter().map(|v| v * inverse).sum::<f64>() / n as f64;
        let scaled_var = values
            .iter()
            .map(|v| (v * inverse - scaled_mean).powi(2))
            .sum::<f64>()
            / (n - 1) as f64;
        let mean = scaled_mean / inverse;
        let sd = scaled_var.sqrt() / inverse;
        Ok(Summary {
            n,
            mean,
            sd,
            se_mean: sd / (n as f64).sqrt(),
            min: values.iter().copied().fold(f64::INFINITY, f64::min),
            max: values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        })
    }

    fn interval(&self, critical: f64) -> Interval {
        let half_width = critical * self.se_mean;
        Interval {
            low: self.mean - half_width,
            high: self.mean + half_width,
            half_width,
            critical,
        }
    }

    /// Confidence interval of the mean by the normal quantile, `mean +/- z sd / sqrt(n)`
    /// (the dissertation's Eq. 7.6 with z = 1.96 at 95 %; this uses the exact 1.959964...).
    ///
    /// # Errors
    /// [`StatsError::InvalidArgument`] when `confidence` is not in (0, 1).
    pub fn mean_ci_z(&self, confidence: f64) -> Result<Interval, StatsError> {
        Ok(
            self.interval(dist::normal_quantile(dist::two_sided_probability(
                confidence,
            )?)?),
        )
    }

    /// Confidence interval of the mean by Student t on `n - 1` dof (right for small n).
    ///
    /// # Errors
    /// [`StatsError::InvalidArgument`] when `confidence` is not in (0, 1).
    pub fn mean_ci_t(&self, confidence: f64) -> Result<Interval, StatsError> {
        Ok(self.interval(dist::t_two_sided_critical(confidence, (self.n - 1) as f64)?))
    }

    /// The interval `mean +/- critical sd / sqrt(n)` for a given critical value (the dissertation's
    /// rounded 1.96, say).
    pub fn mean_ci_with(&self, critical: f64) -> Interval {
        self.interval(critical)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// 50 values with standard deviation exactly `sd` (a scaled, centred ramp).
    fn sample_with_sd(n: usize, mean: f64, sd: f64) -> Vec<f64> {
        let raw: Vec<f64> = (0..n).map(|i| ((i * 37) % n) as f64).collect();
        let s = Summary::of(&raw).unwrap();
        raw.iter()
            .map(|v| mean + (v - s.mean) / s.sd * sd)
            .collect()
    }

    #[test]
    fn seed_tactile_probe_average_error() {
        // The dissertation's Eq. 7.8: 1.96 * 0.003494 / sqrt(50) = 9.6849e-4 in.
        let s = Summary::of(&sample_with_sd(50, 6.0, 0.003494)).unwrap();
        assert!((s.sd - 0.003494).abs() < 1e-15);
        let seed = s.mean_ci_with(1.96);
        assert!(
            (seed.half_width - 9.6849e-4).abs() < 5e-9,
            "{}",
            seed.half_width
        );
        // The exact z (1.959964) gives 9.6847e-4; the t interval on 49 dof is wider.
        let z = s.mean_ci_z(0.95).unwrap();
        assert!((z.half_width - 1.959963984540054 * 0.003494 / 50f64.sqrt()).abs() < 1e-17);
        let t = s.mean_ci_t(0.95).unwrap();
        assert!((t.critical - 2.009575237).abs() < 1e-8);
        assert!(t.half_width > z.half_width);
        assert!((t.low + t.high - 12.0).abs() < 1e-12);
    }

    #[test]
    fn bad_samples_are_errors() {
        assert!(matches!(
            Summary::of(&[1.0]),
            Err(StatsError::TooFewPoints { .. })
        ));
        assert!(matches!(
            Summary::of(&[1.0, f64::NAN]),
            Err(StatsError::NonFinite { index: 1, .. })
        ));
        let s = Summary::of(&[1.0, 2.0, 3.0]).unwrap();
        assert_eq!((s.mean, s.sd, s.min, s.max), (2.0, 1.0, 1.0, 3.0));
        assert!(s.mean_ci_t(1.0).is_err());
    }

    /// Values near the top and bottom of the f64 range: the mean and SD are those of the
    /// same sample at unit scale, times the scale (exact for a power-of-two scale).
    #[test]
    fn values_near_the_float_limits_give_finite_results() {
        let unit: Vec<f64> = (0..1000).map(|i| 1.0 + (i % 7) as f64 * 0.125).collect();
        let reference = Summary::of(&unit).unwrap();
        for scale in [2f64.powi(1020), 2f64.powi(-1000), 2f64.powi(-1060)] {
            let values: Vec<f64> = unit.iter().map(|v| v * scale).collect();
            let s = Summary::of(&values).unwrap();
            assert!(s.mean.is_finite() && s.sd.is_finite(), "{s:?}");
            let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
            // Subnormal values (2^-1060) carry fewer digits: 2^-1074 absolute.
            let tolerance = if scale < f64::MIN_POSITIVE {
                1e-3
            } else {
                1e-15
            };
            assert!(rel(s.mean, reference.mean * scale) < tolerance, "{s:?}");
            assert!(rel(s.sd, reference.sd * scale) < tolerance, "{s:?}");
            assert!(s.mean_ci_t(0.95).unwrap().high.is_finite());
        }
        // About 1e307, where a plain sum of 1000 values overflows.
        let big: Vec<f64> = unit.iter().map(|v| v * 1e307).collect();
        let s = Summary::of(&big).unwrap();
        assert!(
            (s.mean / 1e307 - reference.mean).abs() < 1e-14,
            "{}",
            s.mean
        );
        assert!((s.sd / 1e307 - reference.sd).abs() < 1e-14, "{}", s.sd);
    }
}
