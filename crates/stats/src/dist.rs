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
    let d = students_t(dof)?;
    // P(|T| >= t) = I_{dof/(dof + t^2)}(dof/2, 1/2), both arguments formed without 1 - x.
    let t2 = t * t;
    let (x, y) = if t2.is_finite() {
        (dof / (dof + t2), t2 / (dof + t2))
    } else {
        let r = dof.sqrt() / t.abs();
        (r * r, 1.0)
    };
    Ok(tails::beta_reg(0.5 * dof, 0.5, x, y)
        .unwrap_or_else(|| 2.0 * ContinuousCDF::sf(&d, t.abs())))
}

/// The probability `(1 + confidence) / 2` below the upper end of a two-sided interval at
/// `confidence`.
///
/// ```
/// assert_eq!(laserprof_stats::dist::two_sided_probability(0.95).unwrap(), 0.975);
/// assert!(laserprof_stats::dist::two_sided_probability(1.0).is_err());
/// ```
///
/// # Errors
/// [`StatsError::InvalidArgument`] when `confidence` is not in (0, 1).
pub fn two_sided_probability(confidence: f64) -> Result<f64, StatsError> {
    if confidence > 0.0 && confidence < 1.0 {
        Ok(0.5 + 0.5 * confidence)
    } else {
        Err(StatsError::InvalidArgument(format!(
            "confidence must lie strictly between 0 and 1, got {confidence}"
        )))
    }
}

/// The two-sided critical value of Student t at `confidence` on `dof` degrees of freedom,
/// `t_{(1 + C)/2, dof}`: the half-width of a confidence or prediction interval in standard
/// errors.
///
/// ```
/// let t = laserprof_stats::dist::t_two_sided_critical(0.95, 10.0).unwrap();
/// assert!((t - 2.228_138_851_986_274).abs() < 1e-12); // scipy.stats.t.ppf(0.975, 10)
/// ```
///
/// # Errors
/// [`StatsError::InvalidArgument`] when `confidence` is not in (0, 1) or `dof <= 0`.
pub fn t_two_sided_critical(confidence: f64, dof: f64) -> Result<f64, StatsError> {
    t_quantile(two_sided_probability(confidence)?, dof)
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
    let d = fisher(d1, d2)?;
    if f <= 0.0 {
        return Ok(1.0);
    }
    // P(F >= f) = I_{d2/(d2 + d1 f)}(d2/2, d1/2), the complementary argument formed directly.
    let (x, y) = if d1 * f < d2 {
        (d2 / (d2 + d1 * f), d1 * f / (d2 + d1 * f))
    } else {
        let r = d2 / d1 / f;
        (r / (1.0 + r), 1.0 / (1.0 + r))
    };
    Ok(tails::beta_reg(0.5 * d2, 0.5 * d1, x, y).unwrap_or_else(|| ContinuousCDF::sf(&d, f)))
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
    let d = chi_squared(dof)?;
    Ok(tails::gamma_upper_reg(0.5 * dof, 0.5 * x).unwrap_or_else(|| ContinuousCDF::sf(&d, x)))
}

/// Upper tails computed directly, for p-values accurate to about 1e-13 relative however far
/// out they are (`statrs`' survival functions lose digits in the far tails: an F-test p-value
/// of 1e-160 came out about 1e-6 relative off). Continued fractions (modified Lentz) on the
/// side where they converge fast, with the prefactor `x^a y^b / B(a, b)` or
/// `x^a e^-x / Gamma(a)` taken in log space from `libm`'s `lgamma`; the complement `1 - I` is
/// only formed where the answer is not small, so nothing cancels.
mod tails {
    /// Continued-fraction steps before giving up (then the caller falls back to `statrs`):
    /// these fractions need about `sqrt(max(a, b))` steps.
    const MAX_STEPS: usize = 100_000;
    /// Relative size of the last factor at which a fraction has converged.
    const CONVERGED: f64 = 2.0 * f64::EPSILON;
    /// Smallest magnitude of a Lentz denominator (stand-in for zero).
    const TINY: f64 = 1e-300;

    fn ln_gamma(a: f64) -> f64 {
        libm::lgamma(a)
    }

    /// The regularized incomplete beta `I_x(a, b)`, given both `x` and `y = 1 - x` (each
    /// formed accurately by the caller); `None` when the fraction does not converge or the
    /// arguments are not finite.
    pub(super) fn beta_reg(a: f64, b: f64, x: f64, y: f64) -> Option<f64> {
        if !(a.is_finite() && b.is_finite() && a > 0.0 && b > 0.0) {
            return None;
        }
        if x <= 0.0 {
            return Some(0.0);
        }
        if y <= 0.0 {
            return Some(1.0);
        }
        let ln_front = a * x.ln() + b * y.ln() - (ln_gamma(a) + ln_gamma(b) - ln_gamma(a + b));
        if x < (a + 1.0) / (a + b + 2.0) {
            Some(ln_front.exp() * beta_fraction(a, b, x)? / a)
        } else {
            Some(1.0 - ln_front.exp() * beta_fraction(b, a, y)? / b)
        }
    }

    /// The continued fraction of `I_x(a, b)` (Numerical Recipes' `betacf`), modified Lentz.
    fn beta_fraction(a: f64, b: f64, x: f64) -> Option<f64> {
        let clamp = |v: f64| if v.abs() < TINY { TINY } else { v };
        let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
        let mut c = 1.0;
        let mut d = 1.0 / clamp(1.0 - qab * x / qap);
        let mut h = d;
        for m in 1..MAX_STEPS {
            let m = m as f64;
            let m2 = 2.0 * m;
            let even = m * (b - m) * x / ((qam + m2) * (a + m2));
            d = 1.0 / clamp(1.0 + even * d);
            c = clamp(1.0 + even / c);
            h *= d * c;
            let odd = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
            d = 1.0 / clamp(1.0 + odd * d);
            c = clamp(1.0 + odd / c);
            let step = d * c;
            h *= step;
            if (step - 1.0).abs() <= CONVERGED {
                return Some(h);
            }
        }
        None
    }

    /// The regularized upper incomplete gamma `Q(a, x)`: the series of `P = 1 - Q` below
    /// `x = a + 1`, where `Q` is not small, and the continued fraction of `Q` above it.
    pub(super) fn gamma_upper_reg(a: f64, x: f64) -> Option<f64> {
        if !(a.is_finite() && a > 0.0) {
            return None;
        }
        if x <= 0.0 {
            return Some(1.0);
        }
        if x == f64::INFINITY {
            return Some(0.0);
        }
        let ln_front = a * x.ln() - x - ln_gamma(a);
        if x < a + 1.0 {
            let mut term = 1.0 / a;
            let mut sum = term;
            for n in 1..MAX_STEPS {
                term *= x / (a + n as f64);
                sum += term;
                if term.abs() <= CONVERGED * sum.abs() {
                    return Some(1.0 - ln_front.exp() * sum);
                }
            }
            return None;
        }
        let clamp = |v: f64| if v.abs() < TINY { TINY } else { v };
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / TINY;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..MAX_STEPS {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = 1.0 / clamp(an * d + b);
            c = clamp(b + an / c);
            let step = d * c;
            h *= step;
            if (step - 1.0).abs() <= CONVERGED {
                return Some(ln_front.exp() * h);
            }
        }
        None
    }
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

    /// Upper tails against mpmath at 50 digits (`crates/stats/dev/tail_references.py`), at
    /// statistics whose tail is near 1e-5, 1e-50, 1e-160 and 1e-300, and near the centre.
    #[test]
    fn far_tails_match_mpmath_to_1e12_relative() {
        // F(d1, d2): betainc(d2/2, d1/2, 0, d2/(d2 + d1*x), regularized=True).
        let f_cases: [(f64, f64, f64, f64); 15] = [
            (8.86106, 5.0, 40.0, 1.0000014360895806e-05),
            (3128.01, 5.0, 40.0, 9.999848108238416e-51),
            (991874000.0, 5.0, 40.0, 9.999921833662797e-161),
            (9918740000000000.0, 5.0, 40.0, 9.999923561979382e-301),
            (1.0, 5.0, 40.0, 0.4302282293926574),
            (66.4272, 1.0, 10.0, 9.999980788980109e-06),
            (75547500000.0, 1.0, 10.0, 1.0000002237317256e-50),
            (7.55475e+32, 1.0, 10.0, 1.0000002243384085e-160),
            (7.55475e+60, 1.0, 10.0, 1.000000224338408e-300),
            (1.0, 1.0, 10.0, 0.34089313230205986),
            (9.19375, 3.0, 200.0, 9.999971566701108e-06),
            (148.937, 3.0, 200.0, 9.999321759199702e-51),
            (2652.25, 3.0, 200.0, 1.0000598040583125e-160),
            (68237.5, 3.0, 200.0, 1.0000522432703982e-300),
            (1.0, 3.0, 200.0, 0.39392164980907823),
        ];
        for (x, d1, d2, want) in f_cases {
            let got = f_sf(x, d1, d2).unwrap();
            assert!(
                rel(got, want) < 1e-12,
                "F({d1}, {d2}) at {x}: {got:e} vs {want:e}"
            );
        }
        // Two-sided t(nu): betainc(nu/2, 1/2, 0, nu/(nu + t^2), regularized=True).
        let t_cases: [(f64, f64, f64); 10] = [
            (8.15029, 10.0, 9.999962852061526e-06),
            (274859.0, 10.0, 1.0000022171162028e-50),
            (2.74859e+16, 10.0, 1.0000022177228867e-160),
            (2.74859e+30, 10.0, 1.0000022177228876e-300),
            (0.5, 10.0, 0.6278936057429729),
            (4.53302, 200.0, 1.0000090752370517e-05),
            (20.3891, 200.0, 1.0003313004594022e-50),
            (86.8182, 200.0, 1.0000170362079524e-160),
            (440.602, 200.0, 1.0002089236991128e-300),
            (0.5, 200.0, 0.6176247523164606),
        ];
        for (t, nu, want) in t_cases {
            for signed in [t, -t] {
                let got = t_two_sided_p(signed, nu).unwrap();
                assert!(
                    rel(got, want) < 1e-12,
                    "t({nu}) at {signed}: {got:e} vs {want:e}"
                );
            }
        }
        // Chi-square(k): gammainc(k/2, x/2, inf, regularized=True).
        let chi2_cases: [(f64, f64, f64); 15] = [
            (23.0259, 2.0, 9.999754652712098e-06),
            (230.259, 2.0, 9.99754679798214e-51),
            (736.827, 2.0, 1.0001148856461607e-160),
            (1381.55, 2.0, 1.000528037576512e-300),
            (2.0, 2.0, 0.36787944117144233),
            (35.2585, 7.0, 1.0000157778055177e-05),
            (252.079, 7.0, 1.0001426865104044e-50),
            (764.167, 7.0, 9.997865397895244e-161),
            (1411.95, 7.0, 1.0020484056283586e-300),
            (7.0, 7.0, 0.42887985755305474),
            (416.127, 300.0, 9.999608539749135e-06),
            (826.184, 300.0, 9.999264625389897e-51),
            (1512.5, 300.0, 1.0006030012034125e-160),
            (2279.27, 300.0, 1.002059042895767e-300),
            (300.0, 300.0, 0.4891417702506403),
        ];
        for (x, k, want) in chi2_cases {
            let got = chi2_sf(x, k).unwrap();
            assert!(
                rel(got, want) < 1e-12,
                "chi2({k}) at {x}: {got:e} vs {want:e}"
            );
        }
        // The edges: no tail beyond infinity, all of it below zero.
        assert_eq!(f_sf(0.0, 5.0, 40.0).unwrap(), 1.0);
        assert_eq!(t_two_sided_p(0.0, 10.0).unwrap(), 1.0);
        assert_eq!(chi2_sf(0.0, 3.0).unwrap(), 1.0);
        assert_eq!(chi2_sf(f64::INFINITY, 3.0).unwrap(), 0.0);
        assert_eq!(t_two_sided_p(f64::INFINITY, 3.0).unwrap(), 0.0);
    }
}
