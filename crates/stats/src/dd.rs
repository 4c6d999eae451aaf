//! Double-double arithmetic (about 32 significant digits) for residuals and inner products
//! in iterative refinement. Error-free transformations: Knuth's two-sum and the fused
//! multiply-add two-product.

use std::ops::{Add, Mul, Neg, Sub};

/// An unevaluated sum `hi + lo` with `|lo| <= ulp(hi)/2`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Dd {
    pub hi: f64,
    pub lo: f64,
}

#[inline]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

#[inline]
fn quick_two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    (s, b - (s - a))
}

#[inline]
fn two_prod(a: f64, b: f64) -> (f64, f64) {
    let p = a * b;
    (p, a.mul_add(b, -p))
}

impl Dd {
    pub const ZERO: Dd = Dd { hi: 0.0, lo: 0.0 };

    #[inline]
    pub fn from_f64(v: f64) -> Self {
        Dd { hi: v, lo: 0.0 }
    }

    #[inline]
    pub fn to_f64(self) -> f64 {
        self.hi + self.lo
    }

    fn renormalise(hi: f64, lo: f64) -> Self {
        let (hi, lo) = quick_two_sum(hi, lo);
        if hi.is_finite() {
            Dd { hi, lo }
        } else {
            Dd { hi, lo: 0.0 }
        }
    }

    /// `self * v` for an `f64` factor.
    #[inline]
    pub fn mul_f64(self, v: f64) -> Self {
        let (p, e) = two_prod(self.hi, v);
        Self::renormalise(p, e + self.lo * v)
    }

    /// `self + v` for an `f64` term.
    #[inline]
    pub fn add_f64(self, v: f64) -> Self {
        let (s, e) = two_sum(self.hi, v);
        Self::renormalise(s, e + self.lo)
    }

    /// `self / v` for an `f64` divisor: one Newton correction of the f64 quotient.
    #[inline]
    pub fn div_f64(self, v: f64) -> Self {
        let q = self.hi / v;
        let rem = self - Dd::from_f64(v).mul_f64(q);
        Self::renormalise(q, rem.to_f64() / v)
    }

    /// `self^k` by repeated multiplication.
    pub fn powi(self, k: usize) -> Self {
        let mut acc = Dd::from_f64(1.0);
        for _ in 0..k {
            acc = acc * self;
        }
        acc
    }
}

impl Add for Dd {
    type Output = Dd;
    #[inline]
    fn add(self, o: Dd) -> Dd {
        let (s, e) = two_sum(self.hi, o.hi);
        let (t, f) = two_sum(self.lo, o.lo);
        let (s, e) = quick_two_sum(s, e + t);
        Dd::renormalise(s, e + f)
    }
}

impl Sub for Dd {
    type Output = Dd;
    #[inline]
    fn sub(self, o: Dd) -> Dd {
        self + (-o)
    }
}

impl Neg for Dd {
    type Output = Dd;
    #[inline]
    fn neg(self) -> Dd {
        Dd {
            hi: -self.hi,
            lo: -self.lo,
        }
    }
}

impl Mul for Dd {
    type Output = Dd;
    #[inline]
    fn mul(self, o: Dd) -> Dd {
        let (p, e) = two_prod(self.hi, o.hi);
        Dd::renormalise(p, e + (self.hi * o.lo + self.lo * o.hi))
    }
}

/// Sum of `a_i * b_i` in double-double.
pub(crate) fn dot(a: &[Dd], b: &[Dd]) -> Dd {
    a.iter().zip(b).fold(Dd::ZERO, |acc, (&x, &y)| acc + x * y)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn recovers_the_rounding_error_of_a_sum_and_a_product() {
        // 1 + 2^-60 is not representable in f64 but is in double-double.
        let tiny = 2f64.powi(-60);
        let s = Dd::from_f64(1.0).add_f64(tiny);
        assert_eq!(s.hi, 1.0);
        assert_eq!(s.lo, tiny);
        assert_eq!((s - Dd::from_f64(1.0)).to_f64(), tiny);
        // (1 + 2^-30)^2 = 1 + 2^-29 + 2^-60 exactly.
        let a = Dd::from_f64(1.0 + 2f64.powi(-30));
        let sq = a * a;
        assert_eq!(sq.hi, 1.0 + 2f64.powi(-29));
        assert_eq!(sq.lo, 2f64.powi(-60));
        assert_eq!(a.powi(2), sq);
    }

    #[test]
    fn dot_product_survives_cancellation() {
        // 1e16 + 1 - 1e16 in f64 is 0; in double-double it is 1.
        let a = [Dd::from_f64(1e16), Dd::from_f64(1.0), Dd::from_f64(-1e16)];
        let ones = [Dd::from_f64(1.0); 3];
        assert_eq!(dot(&a, &ones).to_f64(), 1.0);
    }
}
