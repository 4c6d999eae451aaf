//! The chapter-3 error models: what a misaligned profiler reports in a perfectly round pipe.
//!
//! With `s = sqrt(1 + tan² theta_v + tan² theta_h)` (the ratio of the measured ellipse's major
//! axis to the pipe radius, Eq. 3.12):
//! - erroneous ovality `q_e = 100 (s - 1)/(s + 1)` percent (Eq. 3.18);
//! - maximum distance error `e = r sqrt(1 - a²)/a` with `a = 1/s` (Eq. 3.22-3.23);
//! - the pitch of a robot of wheelbase `l` with one end on a bump of height `h`,
//!   `theta_v = asin(h/l)` (Eq. 3.24), and the ovality it causes (Eq. 3.25-3.26).
//!
//! Angles in radians; `r`, `h`, `l` in one length unit.

use crate::error::{Error, require_finite, require_positive};

/// `s = sqrt(1 + tan² theta_v + tan² theta_h)`: the major axis of the measured ellipse over the
/// pipe radius (Eq. 3.12), i.e. `1 / cos theta_x` (Eq. 3.10).
pub fn major_axis_ratio(theta_h: f64, theta_v: f64) -> f64 {
    (1.0 + theta_v.tan().powi(2) + theta_h.tan().powi(2)).sqrt()
}

/// The major semi-axis `A` of the ellipse a misaligned head measures in a round pipe of radius
/// `radius` (Eq. 3.12, 4.13).
pub fn major_semi_axis(radius: f64, theta_h: f64, theta_v: f64) -> f64 {
    radius * major_axis_ratio(theta_h, theta_v)
}

/// Erroneous ovality in percent perceived in a round pipe (Eq. 3.18).
pub fn erroneous_ovality_pct(theta_h: f64, theta_v: f64) -> f64 {
    let s = major_axis_ratio(theta_h, theta_v);
    100.0 * (s - 1.0) / (s + 1.0)
}

/// Maximum distance error `e` along the pipe for a ring of radius `radius` (Eq. 3.23).
pub fn distance_error(radius: f64, theta_h: f64, theta_v: f64) -> f64 {
    let a = 1.0 / major_axis_ratio(theta_h, theta_v);
    radius * (1.0 - a * a).sqrt() / a
}

/// The robot's pitch on a bump, `theta_v = asin(h/l)` (Eq. 3.24), radians.
///
/// # Errors
/// [`Error::InvalidValue`] when `length` is not positive or `height` is negative, not finite
/// or not less than `length`.
pub fn bump_pitch(height: f64, length: f64) -> Result<f64, Error> {
    require_positive("robot length l", length)?;
    require_finite("bump height h", height)?;
    if !(0.0..length).contains(&height) {
        return Err(Error::invalid(
            "bump height h",
            format!("{height}: expected 0 <= h < l = {length}"),
        ));
    }
    Ok((height / length).asin())
}

/// Erroneous ovality in percent for a robot on a bump while meandering by `theta_h`
/// (Eq. 3.25).
///
/// # Errors
/// The errors of [`bump_pitch`].
pub fn erroneous_ovality_bump_pct(height: f64, length: f64, theta_h: f64) -> Result<f64, Error> {
    Ok(erroneous_ovality_pct(theta_h, bump_pitch(height, length)?))
}

/// Erroneous ovality in percent for a robot on a bump without meander, in the dissertation's closed
/// form `s = sqrt(l² / (l² - h²))` (Eq. 3.26).
///
/// # Errors
/// The errors of [`bump_pitch`].
pub fn erroneous_ovality_bump_level_pct(height: f64, length: f64) -> Result<f64, Error> {
    bump_pitch(height, length)?;
    let s = (length * length / (length * length - height * height)).sqrt();
    Ok(100.0 * (s - 1.0) / (s + 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_erroneous_ovality_vectors() {
        // The dissertation's Eq. 3.18.
        for (h_deg, v_deg, q) in [
            (1.0, 0.0, 0.007616),
            (5.0, 0.0, 0.190628),
            (10.0, 0.0, 0.765427),
            (20.0, 0.0, 3.109120),
            (5.0, 5.0, 0.379812),
        ] {
            let got = erroneous_ovality_pct(f64::to_radians(h_deg), f64::to_radians(v_deg));
            assert!((got - q).abs() < 5e-7, "{h_deg} {v_deg}: {got}");
        }
        // Pitch and meander enter symmetrically.
        let a = erroneous_ovality_pct(0.1, 0.0);
        assert!((a - erroneous_ovality_pct(0.0, 0.1)).abs() < 1e-15);
    }

    #[test]
    fn seed_distance_error_vector() {
        let e = distance_error(6.0, 4.418f64.to_radians(), 2.654f64.to_radians());
        assert!((e - 0.540603).abs() < 5e-7, "{e}");
        // e = r tan theta_x (Eq. 3.19).
        let s = major_axis_ratio(0.2, 0.1);
        assert!((distance_error(2.0, 0.2, 0.1) - 2.0 * (1.0 / s).acos().tan()).abs() < 1e-14);
    }

    #[test]
    fn seed_bump_vector_and_the_two_forms_agree() {
        let tv = bump_pitch(1.0, 32.358).unwrap();
        assert!((tv.to_degrees() - 1.770966).abs() < 5e-7);
        let q = erroneous_ovality_bump_level_pct(1.0, 32.358).unwrap();
        assert!((q - 0.023888).abs() < 5e-7, "{q}");
        assert!((erroneous_ovality_bump_pct(1.0, 32.358, 0.0).unwrap() - q).abs() < 1e-13);
        for (h, l) in [(33.0, 32.358), (-1.0, 32.0), (1.0, 0.0), (f64::NAN, 1.0)] {
            assert!(bump_pitch(h, l).is_err(), "{h} {l}");
        }
    }
}
