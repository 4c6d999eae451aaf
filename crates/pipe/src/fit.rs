//! Best-fit ellipse (Halir–Flusser direct least squares) and circle (Taubin) of a ring.
//!
//! Both are algebraic fits on coordinates centred at the mean and scaled to unit RMS radius,
//! solved by SVD (the circle) and by QR-free least squares plus a 3x3 eigenproblem (the
//! ellipse), never by normal equations on the raw data. On points exactly on a conic they return
//! it to rounding; on noisy rings they are close to, but not exactly, the geometric fits.

use std::f64::consts::PI;

use nalgebra::{DMatrix, Matrix2, Matrix3, SymmetricEigen, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::ring::SectionPoint;

/// A fitted ellipse.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EllipseFit {
    /// Centre.
    pub centre: SectionPoint,
    /// Major semi-axis.
    pub major_semi_axis: f64,
    /// Minor semi-axis.
    pub minor_semi_axis: f64,
    /// Direction of the major axis, radians in [0, pi), CCW from +z toward +y.
    pub major_axis_rad: f64,
    /// Area `pi a b`.
    pub area: f64,
}

/// A fitted circle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CircleFit {
    /// Centre.
    pub centre: SectionPoint,
    /// Radius.
    pub radius: f64,
    /// Area `pi r^2`.
    pub area: f64,
    /// RMS of the geometric residuals `|p - c| - r`.
    pub rms_residual: f64,
}

/// Centre and scale so the fits work on coordinates of order one.
fn normalise(what: &str, points: &[SectionPoint], needed: usize) -> Result<(f64, f64, f64), Error> {
    if points.len() < needed {
        return Err(Error::TooFewPoints {
            what: what.to_string(),
            found: points.len(),
            needed,
        });
    }
    if points.iter().any(|p| !(p.z.is_finite() && p.y.is_finite())) {
        return Err(Error::invalid(what, "a point is not finite"));
    }
    let n = points.len() as f64;
    let mz = points.iter().map(|p| p.z).sum::<f64>() / n;
    let my = points.iter().map(|p| p.y).sum::<f64>() / n;
    let rms = (points
        .iter()
        .map(|p| (p.z - mz).powi(2) + (p.y - my).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    if rms <= 0.0 {
        return Err(Error::degenerate(what, "all points coincide"));
    }
    // The points must spread in two directions: the smaller principal variance of the
    // scaled points must not vanish against the larger.
    let (mut szz, mut syy, mut szy) = (0.0, 0.0, 0.0);
    for p in points {
        let (z, y) = ((p.z - mz) / rms, (p.y - my) / rms);
        szz += z * z;
        syy += y * y;
        szy += z * y;
    }
    let spread = SymmetricEigen::new(Matrix2::new(szz, szy, szy, syy)).eigenvalues;
    if spread.min() <= 1e-10 * spread.max() {
        return Err(Error::degenerate(what, "the points are collinear"));
    }
    Ok((mz, my, rms))
}

/// The right singular vector of the smallest singular value, and that value over the largest.
fn smallest_right_singular(m: DMatrix<f64>) -> Option<(Vector3<f64>, f64)> {
    let svd = m.svd(false, true);
    let v_t = svd.v_t?;
    let (mut k, mut smin, mut smax) = (0, f64::INFINITY, 0.0f64);
    for (i, &s) in svd.singular_values.iter().enumerate() {
        smax = smax.max(s);
        if s < smin {
            smin = s;
            k = i;
        }
    }
    let row = v_t.row(k);
    Some((Vector3::new(row[0], row[1], row[2]), smin / smax))
}

/// Taubin's circle fit (SVD form, Chernov): minimises the algebraic distance normalised by its
/// gradient, nearly unbiased for points all round the circle.
///
/// # Errors
/// [`Error::TooFewPoints`] for fewer than 3 points; [`Error::Degenerate`] for collinear points.
pub fn fit_circle_taubin(what: &str, points: &[SectionPoint]) -> Result<CircleFit, Error> {
    let (mz, my, s) = normalise(what, points, 3)?;
    let xy: Vec<(f64, f64)> = points
        .iter()
        .map(|p| ((p.z - mz) / s, (p.y - my) / s))
        .collect();
    let zmean = xy.iter().map(|(x, y)| x * x + y * y).sum::<f64>() / xy.len() as f64;
    let root = zmean.sqrt();
    let m = DMatrix::from_fn(xy.len(), 3, |i, j| {
        let (x, y) = xy[i];
        match j {
            0 => (x * x + y * y - zmean) / (2.0 * root),
            1 => x,
            _ => y,
        }
    });
    let (v, _) = smallest_right_singular(m)
        .ok_or_else(|| Error::degenerate(what, "the circle fit's SVD failed"))?;
    let a0 = v[0] / (2.0 * root);
    let a3 = -zmean * a0;
    if a0.abs() < 1e-12 {
        return Err(Error::degenerate(
            what,
            "the points are collinear: no circle",
        ));
    }
    let cz = -v[1] / (2.0 * a0);
    let cy = -v[2] / (2.0 * a0);
    let r = (v[1] * v[1] + v[2] * v[2] - 4.0 * a0 * a3).sqrt() / (2.0 * a0.abs());
    let centre = SectionPoint {
        z: mz + s * cz,
        y: my + s * cy,
    };
    let radius = s * r;
    let rms_residual = (points
        .iter()
        .map(|p| ((p.z - centre.z).hypot(p.y - centre.y) - radius).powi(2))
        .sum::<f64>()
        / points.len() as f64)
        .sqrt();
    Ok(CircleFit {
        centre,
        radius,
        area: PI * radius * radius,
        rms_residual,
    })
}

/// Halir and Flusser's numerically stable direct least-squares ellipse fit (1998): the conic
/// `a x² + b xy + c y² + d x + e y + f = 0` minimising the algebraic distance subject to
/// `4ac - b² = 1`, so the result is always an ellipse.
///
/// # Errors
/// [`Error::TooFewPoints`] for fewer than 5 points; [`Error::Degenerate`] when no ellipse fits
/// (collinear points, or the eigenproblem has no elliptical solution).
pub fn fit_ellipse_halir_flusser(what: &str, points: &[SectionPoint]) -> Result<EllipseFit, Error> {
    let (mz, my, s) = normalise(what, points, 5)?;
    let n = points.len();
    let xy: Vec<(f64, f64)> = points
        .iter()
        .map(|p| ((p.z - mz) / s, (p.y - my) / s))
        .collect();
    let d1 = DMatrix::from_fn(n, 3, |i, j| {
        let (x, y) = xy[i];
        [x * x, x * y, y * y][j]
    });
    let d2 = DMatrix::from_fn(n, 3, |i, j| {
        let (x, y) = xy[i];
        [x, y, 1.0][j]
    });
    // The linear part by least squares (SVD), then the quadratic part's reduced scatter
    // E^T E with E = D1 + D2 T the residual of that fit.
    let t = d2
        .clone()
        .svd(true, true)
        .solve(&(-&d1), 1e-12)
        .map_err(|e| Error::degenerate(what, format!("ellipse fit: {e}")))?;
    let e = &d1 + &d2 * &t;
    let m = e.transpose() * &e;
    let m = Matrix3::from_fn(|i, j| m[(i, j)]);
    // C1^-1 M with C1 = [[0, 0, 2], [0, -1, 0], [2, 0, 0]].
    let reduced = Matrix3::new(
        m[(2, 0)] / 2.0,
        m[(2, 1)] / 2.0,
        m[(2, 2)] / 2.0,
        -m[(1, 0)],
        -m[(1, 1)],
        -m[(1, 2)],
        m[(0, 0)] / 2.0,
        m[(0, 1)] / 2.0,
        m[(0, 2)] / 2.0,
    );
    let eigenvalues = reduced
        .schur()
        .eigenvalues()
        .ok_or_else(|| Error::degenerate(what, "ellipse fit: complex eigenvalues"))?;
    let mut best: Option<Vector3<f64>> = None;
    for &lambda in eigenvalues.iter() {
        let shifted = reduced - Matrix3::identity() * lambda;
        let dm = DMatrix::from_fn(3, 3, |i, j| shifted[(i, j)]);
        if let Some((v, _)) = smallest_right_singular(dm)
            && 4.0 * v[0] * v[2] - v[1] * v[1] > 0.0
        {
            best = Some(v);
        }
    }
    let a1 = best.ok_or_else(|| Error::degenerate(what, "no elliptical solution"))?;
    let t3 = Matrix3::from_fn(|i, j| t[(i, j)]);
    let a2 = t3 * a1;
    let (a, b, c, d, ee, f) = (a1[0], a1[1], a1[2], a2[0], a2[1], a2[2]);
    let det = b * b - 4.0 * a * c;
    let x0 = (2.0 * c * d - b * ee) / det;
    let y0 = (2.0 * a * ee - b * d) / det;
    let f_centre = a * x0 * x0 + b * x0 * y0 + c * y0 * y0 + d * x0 + ee * y0 + f;
    let q = SymmetricEigen::new(Matrix2::new(a, b / 2.0, b / 2.0, c));
    let (l_small, l_big, k) = if q.eigenvalues[0] <= q.eigenvalues[1] {
        (q.eigenvalues[0], q.eigenvalues[1], 0)
    } else {
        (q.eigenvalues[1], q.eigenvalues[0], 1)
    };
    let (major, minor) = ((-f_centre / l_small).sqrt(), (-f_centre / l_big).sqrt());
    if !(major.is_finite() && minor.is_finite()) {
        return Err(Error::degenerate(
            what,
            "the fitted conic is not a real ellipse",
        ));
    }
    let axis = q.eigenvectors.column(k);
    let angle = axis[1].atan2(axis[0]).rem_euclid(PI);
    let (major, minor) = (s * major, s * minor);
    Ok(EllipseFit {
        centre: SectionPoint {
            z: mz + s * x0,
            y: my + s * y0,
        },
        major_semi_axis: major,
        minor_semi_axis: minor,
        major_axis_rad: angle,
        area: PI * major * minor,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::ellipse_arc as ellipse;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    use std::f64::consts::TAU;

    #[test]
    fn exact_ellipse_is_recovered() {
        // A partial arc, far from the origin: the normalisation keeps it well conditioned.
        let pts = ellipse(6.1, 5.9, 0.7, 100.0, -50.0, 40, 0.8 * TAU);
        let f = fit_ellipse_halir_flusser("e", &pts).unwrap();
        assert!(
            (f.centre.z - 100.0).abs() < 1e-9 && (f.centre.y + 50.0).abs() < 1e-9,
            "{f:?}"
        );
        assert!((f.major_semi_axis - 6.1).abs() < 1e-9 && (f.minor_semi_axis - 5.9).abs() < 1e-9);
        assert!((f.major_axis_rad - 0.7).abs() < 1e-9);
        assert!((f.area - PI * 6.1 * 5.9).abs() < 1e-7);
    }

    #[test]
    fn taubin_on_exact_and_noisy_circles() {
        let pts = ellipse(6.0, 6.0, 0.0, 1.0, 2.0, 50, TAU);
        let c = fit_circle_taubin("c", &pts).unwrap();
        assert!((c.radius - 6.0).abs() < 1e-12 && (c.centre.z - 1.0).abs() < 1e-12);
        assert!(c.rms_residual < 1e-12);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let noise = Normal::new(0.0, 0.002).unwrap();
        let noisy: Vec<_> = ellipse(6.0, 6.0, 0.0, -0.5, 0.3, 200, TAU)
            .into_iter()
            .map(|p| SectionPoint {
                z: p.z + noise.sample(&mut rng),
                y: p.y + noise.sample(&mut rng),
            })
            .collect();
        let c = fit_circle_taubin("c", &noisy).unwrap();
        // Centre and radius to a few sigma / sqrt(n).
        assert!(
            (c.radius - 6.0).abs() < 1e-3 && (c.centre.z + 0.5).abs() < 1e-3,
            "{c:?}"
        );
        assert!(
            (c.rms_residual - 0.002).abs() < 0.0007,
            "{}",
            c.rms_residual
        );
        let e = fit_ellipse_halir_flusser("e", &noisy).unwrap();
        assert!((e.major_semi_axis - 6.0).abs() < 2e-3 && (e.minor_semi_axis - 6.0).abs() < 2e-3);
    }

    #[test]
    fn degenerate_inputs_are_errors() {
        let line: Vec<_> = (0..10)
            .map(|i| SectionPoint {
                z: f64::from(i),
                y: 2.0 * f64::from(i),
            })
            .collect();
        assert!(fit_circle_taubin("line", &line).is_err());
        assert!(fit_ellipse_halir_flusser("line", &line).is_err());
        assert!(matches!(
            fit_ellipse_halir_flusser("few", &line[..4]),
            Err(Error::TooFewPoints { .. })
        ));
        assert!(matches!(
            fit_circle_taubin("few", &line[..2]),
            Err(Error::TooFewPoints { .. })
        ));
    }
}
