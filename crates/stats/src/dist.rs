//! Distribution functions: normal, Student t, F and chi-square CDFs, survival functions and
//! quantiles, via `statrs`.
//!
//! `statrs`' inverse CDFs are found by bisection and a generic root finder whose tolerance
//! leaves some quantiles wrong in the 9th-11th digit, so every quantile here is polished with
//! Newton steps on `statrs`' CDF (or on its survival function in the upper tail, where
//! `1 - cdf` would cancel). The tests hold the results to the 10-digit reference critical values
//! (computed independently to 11 significant digits).

use statrs::distribution::{
    ChiSquared, Continuous, ContinuousCDF, FisherSnedecor, Normal, StudentsT,
};

use crate::StatsError;

fn check_probability(p: f64) -> Result<(), StatsError> {
    if p > 0.0 && p < 1.0 {
        Ok(())
    } else {
        Err(StatsError::InvalidArgument(format!(
            "a probability must lie strictly between 0 and 1, got {p}"
        )))
    }
}

fn check_dof(what: &str, dof: f64) -> Result<(), StatsError> {
    if dof > 0.0 && !dof.is_nan() {
        Ok(())
    } else {
        Err(StatsError::InvalidArgument(format!(
            "{what} degrees of freedom must be positive, got {dof}"
        )))
    }
}

/// What Newton polishing needs of a distribution.
trait Tails {
    fn cdf(&self, x: f64) -> f64;
    fn sf(&self, x: f64) -> f64;
    fn pdf(&self, x: f64) -> f64;
}

impl<D: Continuous<f64, f64> + ContinuousCDF<f64, f64>> Tails for D {
    fn cdf(&self, x: f64) -> f64 {
        ContinuousCDF::cdf(self, x)
    }
    fn sf(&self, x: f64) -> f64 {
        ContinuousCDF::sf(self, x)
    }
    fn pdf(&self, x: f64) -> f64 {
        Continuous::pdf(self, x)
    }
}

/// Newton polish of `x` so that `cdf(x) = p`, working on the survival function when `p > 0.5`.
fn polish<D: Tails>(dist: &D, p: f64, mut x: f64) -> f64 {
    for _ in 0..8 {
        let density = dist.pdf(x);
        if density.is_nan() || density <= 0.0 || !x.is_finite() {
            break;
        }
        let miss = if p > 0.5 {
            (1.0 - p) - dist.sf(x)
        } else {
            dist.cdf(x) - p
        };
        // (1 - p) - sf(x) equals cdf(x) - p without the cancellation of 1 - cdf.
        let next = x - miss / density;
        if !next.is_finite() {
            break;
        }
        let done = (next - x).abs() <= 1e-15 * x.abs().max(1e-300);
        x = next;
        if done {
            break;
        }
    }
    x
}

/// The standard normal CDF at `z`, from `libm`'s `erfc` (accurate to about 1 ulp; `statrs`'
/// `erfc` is off by up to ~5e-11 relative near `z = 2`).
pub fn normal_cdf(z: f64) -> f64 {
    0.5 * libm::erfc(-z / std::f64::consts::SQRT_2)
}

/// The standard normal survival function `P(Z > z)`.
pub fn normal_sf(z: f64) -> f64 {
    0.5 * libm::erfc(z / std::f64::consts::SQRT_2)
}

/// The standard normal density.
fn normal_pdf(z: f64) -> f64 {
    (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

/// The standard normal with `libm`'s accurate tails, for Newton polishing.
struct AccurateNormal;

impl Tails for AccurateNormal {
    fn cdf(&self, x: f64) -> f64 {
        normal_cdf(x)
    }
    fn sf(&self, x: f64) -> f64 {
        normal_sf(x)
    }
    fn pdf(&self, x: f64) -> f64 {
        normal_pdf(x)
    }
}

/// The standard normal quantile: `z` with `P(Z <= z) = p`.
///
/// # Errors
/// [`StatsError::InvalidArgument`] when `p` is not in (0, 1).
pub fn normal_quantile(p: f64) -> Result<f64, StatsError> {
    check_probability(p)?;
    Ok(polish(
        &AccurateNormal,
        p,
        Normal::standard().inverse_cdf(p),
    ))
}

fn students_t(dof: f64) -> Result<StudentsT, StatsError> {
    check_dof("t", dof)?;
    StudentsT::new(0.0, 1.0, dof).map_err(|e| StatsError::Distribution(e.to_string()))
}

/// The Student t CDF with `dof` degrees of freedom (`dof = inf` is the normal).
///
/// # Errors
/// [`StatsError::InvalidArgument`] when `dof <= 0`.
pub fn t_cdf(t: f64, dof: f64) -> Result<f64, StatsError> {
    if dof == f64::INFINITY {
        return Ok(normal_cdf(t));
    }
    Ok(ContinuousCDF::cdf(&students_t(dof)?, t))
}

/// Two-sided p-value of a t statistic: `P(|T| >= |t|)`.
///
/// # Errors
/// [`StatsError::InvalidArgument`] when `dof <= 0`.
pub fn t_two_sided_p(t: f64, dof: f64) -> Result<f64, StatsError> {
    if t.is_nan() {
        return Ok(f64::NAN);
    }
    if dof == f64::INFINITY {
        return Ok(2.0 * normal_sf(t.abs()));
    }
    Ok(2.0 * ContinuousCDF::sf(&students_t(dof)?, t.abs()))
}

/// The Student t quantile: `t` with `P(T <= t) = p` (`dof = inf` is the normal).
///
/// # Errors
/// [`StatsError::InvalidArgument`] when `p` is not in (0, 1) or `dof <= 0`.
pub fn t_quantile(p: f64, dof: f64) -> Result<f64, StatsError> {
    check_probability(p)?;
    if dof == f64::INFINITY {
        return normal_quantile(p);
    }
    let d = students_t(dof)?;
    Ok(polish(&d, p, d.inverse_cdf(p)))
}

fn fisher(d1: f64, d2: f64) -> Result<FisherSnedecor, StatsError> {
    check_dof("F numerator", d1)?;
    check_dof("F denominator", d2)?;
    FisherSnedecor::new(d1, d2).map_err(|e| StatsError::Distribution(e.to_string()))
}

/// The F CDF `P(F <= f)`.
///
/// # Errors
/// [`StatsError::InvalidArgument`] when a `dof` is not positive.
pub fn f_cdf(f: f64, d1: f64, d2: f64) -> Result<f64, StatsError> {
    Ok(ContinuousCDF::cdf(&fisher(d1, d2)?, f))
}

/// Upper tail of the F distribution, `P(F >= f)`: the p-value of an F test.
///
/// # Errors
/// [`StatsError::InvalidArgument`] when a `dof` is not positive.
pub fn f_sf(f: f64, d1: f64, d2: f64) -> Result<f64, StatsError> {
    if f.is_nan() {
        return Ok(f64::NAN);
    }
    if f == f64::INFINITY {
        return Ok(0.0);
    }
    Ok(ContinuousCDF::sf(&fisher(d1, d2)?, f))
}

/// The F quantile: `f` with `P(F <= f) = p`.
///
/// # Errors
/// [`StatsError::InvalidArgument`] when `p` is not in (0, 1) or a `dof` is not positive.
pub fn f_quantile(p: f64, d1: f64, d2: f64) -> Result<f64, StatsError> {
    check_probability(p)?;
    let d = fisher(d1, d2)?;
    Ok(polish(&d, p, d.inverse_cdf(p)))
}

fn chi_squared(dof: f64) -> Result<ChiSquared, StatsError> {
    check_dof("chi-square", dof)?;
    ChiSquared::new(dof).map_err(|e| StatsError::Distribution(e.to_string()))
}

/// The chi-square CDF `P(X <= x)`.
///
/// # Errors
/// [`StatsError::InvalidArgument`] when `dof <= 0`.
pub fn chi2_cdf(x: f64, dof: f64) -> Result<f64, StatsError> {
    Ok(ContinuousCDF::cdf(&chi_squared(dof)?, x))
}

/// Upper tail of the chi-square distribution, `P(X >= x)`.
///
/// # Errors
/// [`StatsError::InvalidArgument`] when `dof <= 0`.
pub fn chi2_sf(x: f64, dof: f64) -> Result<f64, StatsError> {
    if x.is_nan() {
        return Ok(f64::NAN);
    }
    Ok(ContinuousCDF::sf(&chi_squared(dof)?, x))
}

/// The chi-square quantile: `x` with `P(X <= x) = p`.
///
/// # Errors
/// [`StatsError::InvalidArgument`] when `p` is not in (0, 1) or `dof <= 0`.
pub fn chi2_quantile(p: f64, dof: f64) -> Result<f64, StatsError> {
    check_probability(p)?;
    let d = chi_squared(dof)?;
    Ok(polish(&d, p, d.inverse_cdf(p)))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    #[test]
    fn critical_values_match_vectors_to_ten_digits() {
        // Reference critical values, given to 11 significant digits.
        assert!(rel(t_quantile(0.975, 37.0).unwrap(), 2.0261924630) < 5e-11);
        assert!(rel(t_quantile(0.975, 71.0).unwrap(), 1.9939433678) < 5e-11);
        assert!(rel(t_quantile(0.975, 9.0).unwrap(), 2.2621571628) < 5e-11);
        assert!(rel(f_quantile(0.95, 2.0, 37.0).unwrap(), 3.2519238464) < 5e-11);
        assert!(rel(f_quantile(0.95, 10.0, 71.0).unwrap(), 1.9668800244) < 5e-11);
    }

    #[test]
    fn seed_table_7_2_critical_values_are_for_27_residual_dof() {
        // The dissertation's t_crit 2.7707 and F_crit 4.6009 (99 %) belong to 27 residual dof, not
        // the 24 its table prints (an erratum).
        assert!((t_quantile(0.995, 27.0).unwrap() - 2.7707).abs() < 5e-5);
        assert!((f_quantile(0.99, 3.0, 27.0).unwrap() - 4.6009).abs() < 5e-5);
        assert!((t_quantile(0.995, 24.0).unwrap() - 2.7707).abs() > 1e-2);
        assert!((f_quantile(0.99, 3.0, 24.0).unwrap() - 4.6009).abs() > 1e-2);
    }

    #[test]
    fn quantiles_invert_cdfs_and_tails_agree() {
        let z = normal_quantile(0.975).unwrap();
        assert!((z - 1.959963984540054).abs() < 1e-14, "{z:.17}");
        assert!((normal_sf(z) - 0.025).abs() < 2e-17);
        for &p in &[1e-6, 0.01, 0.3, 0.5, 0.9, 0.999] {
            let t = t_quantile(p, 4.5).unwrap();
            assert!((t_cdf(t, 4.5).unwrap() - p).abs() < 1e-14 * p.max(1e-3));
        }
        let x = chi2_quantile(0.95, 2.0).unwrap();
        assert!(rel(x, -2.0 * 0.05f64.ln()) < 1e-13);
        assert!((chi2_sf(x, 2.0).unwrap() - 0.05).abs() < 1e-15);
        assert!((chi2_cdf(x, 2.0).unwrap() - 0.95).abs() < 1e-15);
        let f = f_quantile(0.95, 10.0, 71.0).unwrap();
        assert!((f_cdf(f, 10.0, 71.0).unwrap() - 0.95).abs() < 1e-12);
        assert!((t_two_sided_p(2.0261924630, 37.0).unwrap() - 0.05).abs() < 1e-10);
        assert_eq!(f_sf(f64::INFINITY, 3.0, 5.0).unwrap(), 0.0);
        assert!(t_quantile(1.0, 3.0).is_err());
        assert!(t_quantile(0.5, 0.0).is_err());
    }
}
