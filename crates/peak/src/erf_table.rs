//! The error function for `gauss-fit`'s model: a table of Taylor expansions, read without
//! branches on the argument's range.
//!
//! Every evaluation of the fit takes `erf` at each pixel edge of its window (22 edges for a
//! beam of sigma 2 px), and the edges step across the whole range of the function. A general
//! `erf` chooses among rational approximations by the argument's range, so along a window its
//! branches change every few edges: `statrs`'s was a tenth of the fit's cycles (`perf`), and
//! off by up to 5e-11 on [0.5, 3) (its constants are decimal copies of single-precision
//! ones; against mpmath: -4.9e-11 just above 0.5, -7.0e-12 at 1, 2.0e-13 at 2). `libm`'s is
//! accurate to an ulp but slower still (27 against 17 ns a call on the window's edges).
//!
//! Here `erf(w)` for `0 <= w < 6` is the Taylor polynomial of degree [`DEGREE`] about the
//! centre of the interval of width 1/16 that holds `w` (96 intervals), its coefficients made
//! once from `libm::erf` at the centres and the Hermite polynomials
//! (`erf^(n)(c) = 2/sqrt(pi) (-1)^(n-1) H_(n-1)(c) exp(-c^2)`); `|w - c| <= 1/32`, where the
//! first term left out is below 2e-16. Beyond 6 (and for `w <= -6`) the function is ±1 to the
//! last bit. The tests hold it within 1.2e-16 of `libm::erf` everywhere (one spacing of doubles
//! just below 1; with degree 8 it was 2.2e-16).

use std::sync::LazyLock;

/// Degree of each Taylor polynomial.
const DEGREE: usize = 9;
/// Intervals per unit of the argument.
const PER_UNIT: f64 = 16.0;
/// From here on `erf` is 1 to the last bit: its tail, below `exp(-36) / 6`, is less than half
/// the spacing of doubles below 1.
const ERF_IS_ONE: f64 = 6.0;
/// Intervals on `[0, ERF_IS_ONE)`.
const INTERVALS: usize = 96;

/// The Taylor coefficients of `erf` about the centre of each interval, the constant first.
static TAYLOR: LazyLock<[[f64; DEGREE + 1]; INTERVALS]> = LazyLock::new(|| {
    let two_over_sqrt_pi = std::f64::consts::FRAC_2_SQRT_PI;
    let mut table = [[0.0; DEGREE + 1]; INTERVALS];
    for (j, coefficients) in table.iter_mut().enumerate() {
        let c = (j as f64 + 0.5) / PER_UNIT;
        coefficients[0] = libm::erf(c);
        // H_0 .. H_(DEGREE - 1) at c: H_(k+1) = 2 c H_k - 2 k H_(k-1).
        let (mut previous, mut hermite) = (0.0, 1.0);
        let mut factorial = 1.0;
        let scale = two_over_sqrt_pi * (-c * c).exp();
        for (n, coefficient) in coefficients.iter_mut().enumerate().skip(1) {
            factorial *= n as f64;
            let sign = if n % 2 == 1 { 1.0 } else { -1.0 };
            *coefficient = sign * scale * hermite / factorial;
            let next = 2.0 * c * hermite - 2.0 * (n - 1) as f64 * previous;
            previous = hermite;
            hermite = next;
        }
    }
    table
});

/// `erf(w)`, within 1.2e-16 of `libm::erf` (NaN for NaN). The error is absolute: near 0, where
/// `erf(w)` is about `1.13 w`, the relative error is larger (2.5e-8 at `w = 1e-10`); the fit
/// takes differences of `erf` across pixels, for which the absolute error is what counts.
#[inline]
pub(crate) fn erf(w: f64) -> f64 {
    let a = w.abs();
    if a.is_nan() {
        return w;
    }
    if a >= ERF_IS_ONE {
        return w.signum();
    }
    let j = (a * PER_UNIT) as usize;
    let t = a - (j as f64 + 0.5) / PER_UNIT;
    let a = &TAYLOR[j];
    // `a0 + t Q(t)`, `Q` by Estrin's scheme: four levels of products where Horner's has nine
    // in a chain (the fit's edges are independent, so the processor overlaps them once no
    // long chain holds it up); the constant goes last, so that only its sum rounds at its
    // scale.
    let (t2, t4) = (t * t, t * t * t * t);
    let q = (a[1] + a[2] * t + t2 * (a[3] + a[4] * t))
        + t4 * (a[5] + a[6] * t + t2 * (a[7] + a[8] * t))
        + t4 * t4 * a[9];
    let sum = a[0] + t * q;
    sum.copysign(w)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn within_one_spacing_of_doubles_below_one_of_libm() {
        // A dense grid across every interval and both signs, and the intervals' own edges.
        let mut worst = (0.0f64, 0.0);
        let steps = 2_000_000;
        for k in 0..=steps {
            let w = -7.0 + 14.0 * k as f64 / steps as f64;
            let error = (erf(w) - libm::erf(w)).abs();
            if error > worst.0 {
                worst = (error, w);
            }
        }
        for j in 0..=INTERVALS {
            for w in [j as f64 / PER_UNIT, -(j as f64) / PER_UNIT] {
                for x in [w.next_down(), w, w.next_up()] {
                    let error = (erf(x) - libm::erf(x)).abs();
                    if error > worst.0 {
                        worst = (error, x);
                    }
                }
            }
        }
        // One spacing of doubles just below 1 (1.1e-16) at most.
        assert!(worst.0 <= 1.2e-16, "{worst:?}");
    }

    #[test]
    fn the_true_erf_is_one_to_the_last_bit_beyond_the_cut() {
        // Every step of 1e-3 from the cut to 120, and the cut itself.
        let mut x = ERF_IS_ONE;
        while x < 120.0 {
            assert_eq!(libm::erf(x), 1.0, "{x}");
            assert_eq!(libm::erf(-x), -1.0, "{x}");
            x += 1e-3;
        }
    }

    #[test]
    fn odd_exact_at_zero_and_one_beyond_the_cut() {
        assert_eq!(erf(0.0), 0.0);
        assert!(erf(-0.0).is_sign_negative());
        for w in [0.1, 0.77, 2.5, 5.9] {
            assert_eq!(erf(-w), -erf(w));
        }
        assert_eq!(erf(ERF_IS_ONE), 1.0);
        assert_eq!(erf(-ERF_IS_ONE), -1.0);
        assert_eq!(erf(f64::INFINITY), 1.0);
        assert_eq!(erf(f64::NEG_INFINITY), -1.0);
        assert!(erf(f64::NAN).is_nan());
        // Just below the cut the function is already 1 to the last bit.
        assert_eq!(erf(ERF_IS_ONE.next_down()), 1.0);
    }
}
