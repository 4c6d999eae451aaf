//! ASTM F1216 (appendix X1.1) design of a cured-in-place liner for a partially deteriorated
//! gravity pipe, and the over-design that erroneous ovality causes (dissertation 3.4).
//!
//! `P = 2 K E_L / (1 - nu²) · 1 / (DR - 1)³ · C / N` with `C = ((1 - q)/(1 + q)²)³` (q as a
//! fraction) and `DR = D / t`.
//!
//! Erratum: the dissertation's Eq. 3.32 puts the ovality factor on the wrong side and
//! gives a thinner liner for an oval pipe. Solving Eq. 3.30 with `C2 = C(q)` for the erroneous
//! ovality and `C1 = 1` for the true round pipe gives
//! `t2 = OD / ((OD/t1 - 1) C^(1/3) + 1)`, `C^(1/3) = (1 - q)/(1 + q)²`: thicker, as the
//! dissertation's text and its Fig. 3.19 say. [`over_designed_thickness`] is that;
//! [`over_designed_thickness_seed_eq_3_32`] is the equation as printed.

use crate::error::{Error, require_positive};

/// The ovality reduction factor `C = ((1 - q/100)/(1 + q/100)²)³` for ovality `q_pct` percent.
///
/// # Errors
/// [`Error::InvalidValue`] unless `0 <= q_pct < 100`.
pub fn ovality_reduction_factor(q_pct: f64) -> Result<f64, Error> {
    if !(q_pct.is_finite() && (0.0..100.0).contains(&q_pct)) {
        return Err(Error::invalid(
            "ovality q",
            format!("{q_pct} %: expected 0 <= q < 100"),
        ));
    }
    let q = q_pct / 100.0;
    Ok(((1.0 - q) / (1.0 + q).powi(2)).powi(3))
}

/// The inputs of the F1216 partially-deteriorated design equation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinerDesign {
    /// Groundwater (external) pressure P, in the unit of `long_term_modulus` (psi in F1216).
    pub pressure: f64,
    /// Enhancement factor K of the host pipe's support (F1216 suggests 7).
    pub enhancement_factor: f64,
    /// Long-term flexural modulus E_L of the liner.
    pub long_term_modulus: f64,
    /// Poisson's ratio nu (F1216 suggests 0.3).
    pub poisson_ratio: f64,
    /// Ovality of the host pipe, percent.
    pub ovality_pct: f64,
    /// Factor of safety N (F1216 suggests 2).
    pub safety_factor: f64,
}

impl LinerDesign {
    /// The critical buckling pressure of a liner of dimension ratio `dr = D/t`.
    ///
    /// # Errors
    /// [`Error::InvalidValue`] for a non-positive input, `nu` outside [0, 1), `dr <= 1` or an
    /// ovality outside [0, 100).
    pub fn critical_pressure(&self, dr: f64) -> Result<f64, Error> {
        self.validate()?;
        if !(dr.is_finite() && dr > 1.0) {
            return Err(Error::invalid(
                "dimension ratio DR",
                format!("{dr}: expected DR > 1"),
            ));
        }
        let c = ovality_reduction_factor(self.ovality_pct)?;
        Ok(2.0 * self.enhancement_factor * self.long_term_modulus
            / (1.0 - self.poisson_ratio.powi(2))
            / (dr - 1.0).powi(3)
            * c
            / self.safety_factor)
    }

    /// The design equation solved for the liner thickness in a pipe of diameter `diameter`:
    /// `DR = 1 + (2 K E_L C / ((1 - nu²) N P))^(1/3)`, `t = D / DR`.
    ///
    /// # Errors
    /// As [`LinerDesign::critical_pressure`], and for a non-positive diameter.
    pub fn thickness(&self, diameter: f64) -> Result<f64, Error> {
        require_positive("pipe diameter", diameter)?;
        self.validate()?;
        let c = ovality_reduction_factor(self.ovality_pct)?;
        let dr = 1.0
            + (2.0 * self.enhancement_factor * self.long_term_modulus * c
                / ((1.0 - self.poisson_ratio.powi(2)) * self.safety_factor * self.pressure))
                .cbrt();
        Ok(diameter / dr)
    }

    fn validate(&self) -> Result<(), Error> {
        require_positive("groundwater pressure P", self.pressure)?;
        require_positive("enhancement factor K", self.enhancement_factor)?;
        require_positive("long-term modulus E_L", self.long_term_modulus)?;
        require_positive("factor of safety N", self.safety_factor)?;
        if !(self.poisson_ratio.is_finite() && (0.0..1.0).contains(&self.poisson_ratio)) {
            return Err(Error::invalid(
                "Poisson's ratio",
                format!("{}: expected 0 <= nu < 1", self.poisson_ratio),
            ));
        }
        Ok(())
    }
}

fn check_od_t1(od: f64, t1: f64) -> Result<(), Error> {
    require_positive("liner OD", od)?;
    require_positive("liner thickness t1", t1)?;
    if t1 >= od / 2.0 {
        return Err(Error::invalid(
            "liner thickness t1",
            format!("{t1}: expected less than half the OD {od}"),
        ));
    }
    Ok(())
}

/// The liner thickness a design from erroneous ovality `q_pct` gives where `t1` is right for
/// the round pipe (Eq. 3.31 with the erratum: `t2 = OD / ((OD/t1 - 1) C^(1/3) + 1)`).
///
/// # Errors
/// [`Error::InvalidValue`] for a non-positive `od` or `t1`, `t1 >= od/2`, or `q` outside
/// [0, 100).
pub fn over_designed_thickness(od: f64, t1: f64, q_pct: f64) -> Result<f64, Error> {
    check_od_t1(od, t1)?;
    let c_cbrt = ovality_reduction_factor(q_pct)?.cbrt();
    Ok(od / ((od / t1 - 1.0) * c_cbrt + 1.0))
}

/// Eq. 3.32 exactly as the dissertation prints it: `t2 = OD / ((OD/t1 - 1) (1 + q)²/(1 - q) + 1)`.
/// Kept to show the erratum; it gives a *thinner* liner for a larger ovality.
///
/// # Errors
/// As [`over_designed_thickness`].
pub fn over_designed_thickness_seed_eq_3_32(od: f64, t1: f64, q_pct: f64) -> Result<f64, Error> {
    check_od_t1(od, t1)?;
    let c_cbrt = ovality_reduction_factor(q_pct)?.cbrt();
    Ok(od / ((od / t1 - 1.0) / c_cbrt + 1.0))
}

/// The dissertation's percent difference `100 |t2 - t1| / t1` (Eq. 3.33, as a percentage).
pub fn over_design_pct(t1: f64, t2: f64) -> f64 {
    100.0 * (t2 - t1).abs() / t1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::misalignment::erroneous_ovality_pct;

    #[test]
    fn reduction_factor_table() {
        for (q, c) in [
            (1.0, 0.9141),
            (2.0, 0.8358),
            (3.0, 0.7643),
            (5.0, 0.6398),
            (10.0, 0.4115),
        ] {
            assert!(
                (ovality_reduction_factor(q).unwrap() - c).abs() < 5e-5,
                "{q}"
            );
        }
        assert!(
            ovality_reduction_factor(-1.0).is_err() && ovality_reduction_factor(100.0).is_err()
        );
    }

    #[test]
    fn najafi_worked_example() {
        let d = LinerDesign {
            pressure: 5.20,
            enhancement_factor: 7.0,
            long_term_modulus: 125_000.0,
            poisson_ratio: 0.3,
            ovality_pct: 2.0,
            safety_factor: 2.0,
        };
        let t = d.thickness(48.0).unwrap();
        assert!((t - 0.8781).abs() < 5e-5, "{t}");
        // The thickness is the root of the pressure equation.
        assert!((d.critical_pressure(48.0 / t).unwrap() - 5.20).abs() < 1e-9);
    }

    #[test]
    fn over_design_corrected_and_as_printed() {
        for (deg, t2, pct) in [
            (5.0, 0.251403, 0.561),
            (10.0, 0.255676, 2.270),
            (20.0, 0.273761, 9.505),
        ] {
            let q = erroneous_ovality_pct(f64::to_radians(deg), 0.0);
            let got = over_designed_thickness(12.0, 0.25, q).unwrap();
            assert!((got - t2).abs() < 5e-7, "{deg}: {got}");
            assert!((over_design_pct(0.25, got) - pct).abs() < 5e-4);
        }
        let q20 = erroneous_ovality_pct(20f64.to_radians(), 0.0);
        let printed = over_designed_thickness_seed_eq_3_32(12.0, 0.25, q20).unwrap();
        assert!((printed - 0.228261).abs() < 5e-7, "{printed}");
        assert!((over_design_pct(0.25, printed) - 8.696).abs() < 5e-4);
        assert!(over_designed_thickness(12.0, 0.0, 1.0).is_err());
        assert!(over_designed_thickness(12.0, 7.0, 1.0).is_err());
    }
}
