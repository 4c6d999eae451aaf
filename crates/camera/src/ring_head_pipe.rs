//! Ring-head calibration from rings of known diameter: a calibration pipe, or rings on a
//! bench, held coaxial with the head (on a centring jig), each lit by the laser and imaged.
//!
//! # Model
//! The camera's intrinsics are given (from chessboards, [`crate::calibrate_intrinsics`]).
//! A ring pixel's ray meets the laser surface at a wall point; that point must lie at the
//! ring's radius `D / 2` about the head axis ([`crate::ring_head`]: for a plane its normal
//! through the camera centre, for a cone its axis). The residual of a pixel is that radius
//! less the radius the surface gives it, so the fit (Levenberg–Marquardt,
//! [`laserprof_stats::nls`], analytic Jacobian by implicit differentiation through the ray's
//! intersection, covariance `s^2 (J^T J)^+` from the Jacobian's SVD, one round of the 3-sigma
//! rule) works in radius units, the units the head is certified in.
//!
//! # What the data determine
//! - **Plane** `(tilt_a, tilt_b, distance)`: the rays of one coaxial ring form a right
//!   circular cone about the plane's normal of half-angle `atan(R / d)`, so one ring of
//!   known diameter already gives the normal (the cone's axis) and the distance (`R` over
//!   the tangent). More diameters add checks (the leave-one-ring-out errors) but no new
//!   unknown: a focal-length error scales every ring alike and is not seen (the intrinsics
//!   come from chessboards).
//! - **Cone** `(apex, axis tilts, half-angle)`: one coaxial ring is one circle in space (its
//!   centre on the axis at `R cot(alpha)` from the apex, its plane normal to the axis): five
//!   numbers for six unknowns (the apex slides along the axis as the half-angle changes). Two
//!   or more distinct diameters fix it; one diameter is refused.
//! - At least two rings are needed in both cases (the leave-one-ring-out check refits
//!   without each).
//!
//! # Placements the model does not have
//! The rings must be coaxial with the head. A ring's centre offset from the head axis (or a
//! pipe tilted to it) is not estimated: for a plane, an in-plane centre per ring shows in the
//! ring's image at first order exactly as the normal's tilt does (a shift of the ring), and
//! only the second harmonic (of order `e R / d^2` times the focal length for an offset `e`)
//! tells them apart, too weakly to estimate both. An offset the rings share is therefore
//! absorbed by the tilt: the fitted axis passes through the rings' centres, the diameters stay
//! right, and a ring centred on the true axis then reads off-centre by about `e`. The residuals
//! cannot show a shared offset, so the certification passes; `crates/camera/tests/integration/ring_head_pipe.rs`
//! measures it (an offset of 0.3 to 0.5 % of the diameters: mean radius error 0.0006 %, an
//! apparent offset of 1.03 `e` on a centred ring).

use nalgebra::{Vector2, Vector3};

use crate::CameraError;
use crate::pinhole::PinholeCamera;
use crate::plane::{fit_plane, tangent_basis};
use crate::ring_head::{LaserSurface, wall_point_of};
use crate::ring_head_calibration::{
    RingCalibrationSource, RingHeadCalibration, SurfaceFit, SurfaceKind, assemble_calibration,
    check_count, check_finite_pixels, check_pixel_sigma, cone_residual, cone_start, fit_surface_lm,
};

/// Diameters that differ by less than this fraction of the largest are one diameter.
const SAME_DIAMETER: f64 = 1e-6;

/// A ring of known diameter, coaxial with the head, and its pixels in one image.
#[derive(Debug, Clone, PartialEq)]
pub struct KnownRing {
    /// The ring's name (its image).
    pub name: String,
    /// Its inner diameter, where the laser lights it (the head's length unit).
    pub diameter: f64,
    /// The ring's pixels.
    pub pixels: Vec<Vector2<f64>>,
}

/// One pixel of a known ring: the ring's index, the pixel, its unit ray, the ring's radius.
struct RingObservation {
    ring: usize,
    pixel: Vector2<f64>,
    ray: Vector3<f64>,
    radius: f64,
}

/// Calibrates a ring head from rings of known diameter (module documentation).
///
/// # Errors
/// [`CameraError::InvalidArgument`] for fewer than two rings, a diameter that is not a
/// positive length, a non-finite pixel (naming the ring and the pixel) or a pixel uncertainty
/// that is not a non-negative number; [`CameraError::Calibration`] for a cone from rings of
/// one diameter, too few points (fewer than 4 for a plane, 12 for a cone), a pixel that cannot
/// be undistorted or whose ray misses the surface, or a fit that fails or is undetermined.
pub fn calibrate_ring_head_from_rings(
    camera: &PinholeCamera,
    camera_std: &[f64],
    rings: &[KnownRing],
    kind: SurfaceKind,
    pixel_sigma: f64,
) -> Result<RingHeadCalibration, CameraError> {
    if rings.len() < 2 {
        return Err(CameraError::InvalidArgument(format!(
            "{} known ring(s): at least 2 are needed (each is checked by the head fitted to \
             the others)",
            rings.len()
        )));
    }
    check_pixel_sigma(pixel_sigma)?;
    for ring in rings {
        if !(ring.diameter.is_finite() && ring.diameter > 0.0) {
            return Err(CameraError::InvalidArgument(format!(
                "ring {}: diameter {} is not a positive length",
                ring.name, ring.diameter
            )));
        }
        check_finite_pixels("ring", &ring.name, &ring.pixels)?;
    }
    if kind == SurfaceKind::Cone {
        check_two_diameters(rings)?;
    }
    let mut observed = Vec::new();
    for (i, ring) in rings.iter().enumerate() {
        for px in &ring.pixels {
            let ray = camera
                .ray(px)
                .map_err(|e| CameraError::Calibration(format!("ring {}: {e}", ring.name)))?;
            observed.push(RingObservation {
                ring: i,
                pixel: *px,
                ray,
                radius: ring.diameter / 2.0,
            });
        }
    }
    check_count(observed.len(), kind)?;
    let names: Vec<String> = rings.iter().map(|r| r.name.clone()).collect();
    let all: Vec<&RingObservation> = observed.iter().collect();
    let fit = fit_rings(&all, &names, kind)?;
    let pixels: Vec<(usize, Vector2<f64>)> = observed.iter().map(|o| (o.ring, o.pixel)).collect();
    assemble_calibration(
        (camera, camera_std, pixel_sigma),
        &fit,
        &pixels,
        &names,
        RingCalibrationSource::KnownRings,
        |head, i| {
            let o = &observed[i];
            let model = wall_point_of(&head.camera, &head.surface, &o.pixel)
                .map_err(|e| CameraError::Calibration(format!("ring {}: {e}", names[o.ring])))?;
            Ok((head.angle_and_radius(&model).0, o.radius))
        },
        |left_out| {
            let others: Vec<&RingObservation> =
                observed.iter().filter(|o| o.ring != left_out).collect();
            check_count(others.len(), kind)?;
            fit_rings(&others, &names, kind).map(|f| f.surface)
        },
    )
}

/// Refuses rings of one diameter for a cone (module documentation).
fn check_two_diameters(rings: &[KnownRing]) -> Result<(), CameraError> {
    let (lo, hi) = rings.iter().fold((f64::INFINITY, 0.0_f64), |(lo, hi), r| {
        (lo.min(r.diameter), hi.max(r.diameter))
    });
    if hi - lo <= SAME_DIAMETER * hi {
        return Err(CameraError::Calibration(format!(
            "all {} rings have diameter {hi}: a cone needs rings of at least two diameters (one \
             diameter leaves the apex free to slide along the axis as the half-angle changes)",
            rings.len()
        )));
    }
    Ok(())
}

/// Fits the surface to known-ring pixels: a start from the rings' pixels placed at their
/// radii about the mean ray (the head axis through the camera centre), then
/// [`fit_surface_lm`] on the radius residuals.
fn fit_rings(
    observed: &[&RingObservation],
    names: &[String],
    kind: SurfaceKind,
) -> Result<SurfaceFit, CameraError> {
    let axis = observed
        .iter()
        .map(|o| o.ray)
        .sum::<Vector3<f64>>()
        .normalize();
    let placed: Vec<Vector3<f64>> = observed
        .iter()
        .map(|o| {
            let off_axis = (o.ray - axis * o.ray.dot(&axis)).norm();
            o.ray * (o.radius / off_axis.max(1e-12))
        })
        .collect();
    let (starts, what) = match kind {
        SurfaceKind::Plane => {
            let plane = fit_plane(&placed)?;
            (
                vec![LaserSurface::Plane {
                    normal: plane.normal,
                    distance: plane.distance,
                }],
                "plane",
            )
        }
        SurfaceKind::Cone => (cone_start(&placed, &axis).into_iter().collect(), "cone"),
    };
    let mut fit = fit_surface_lm(&starts, observed.len(), what, |s, i| {
        let o = observed[i];
        let (radius, gradient) = radius_and_gradient(s, &o.ray).ok_or_else(|| {
            CameraError::Calibration(format!(
                "ring {}: the ray of pixel ({:.2}, {:.2}) does not meet the laser {what}",
                names[o.ring], o.pixel.x, o.pixel.y
            ))
        })?;
        Ok((radius - o.radius, gradient))
    })?;
    fit.rms = 0.0;
    Ok(fit)
}

/// The radius about the head axis of the point where `ray` meets `surface`, and its
/// gradient in the surface's parameters ([`LaserSurface::perturbed`]'s order): with
/// `F(X, p) = 0` the surface and `rho(X, p)` the radius, the point `s ray` moves with the
/// parameters by `ds/dp = -(dF/dp) / (grad F . ray)`, so `d rho/dp = drho/dp + (grad rho .
/// ray) ds/dp`. `None` when the ray misses the surface.
fn radius_and_gradient(surface: &LaserSurface, ray: &Vector3<f64>) -> Option<(f64, Vec<f64>)> {
    let x = surface.intersect_ray(ray)?;
    // For each parameter: rho's change at a fixed point, and F's; and both gradients in X.
    let (rho, direct, df, grad_rho, grad_f) = match surface {
        LaserSurface::Plane { normal, .. } => {
            // F = n . X - d; the axis runs through the camera centre along n.
            let (e1, e2) = tangent_basis(normal);
            let h = normal.dot(&x);
            let q = x - normal * h;
            let rho = q.norm().max(1e-300);
            (
                rho,
                vec![-q.dot(&e1) * h / rho, -q.dot(&e2) * h / rho, 0.0],
                vec![e1.dot(&x), e2.dot(&x), -1.0],
                q / rho,
                *normal,
            )
        }
        LaserSurface::Cone {
            apex,
            axis,
            half_angle_rad,
        } => {
            let (e1, e2) = tangent_basis(axis);
            let (sa, ca) = half_angle_rad.sin_cos();
            let v = x - apex;
            let h = v.dot(axis);
            let q = v - axis * h;
            let rho = q.norm().max(1e-300);
            let (_, df) = cone_residual(surface, &x);
            (
                rho,
                vec![
                    -q.x / rho,
                    -q.y / rho,
                    -q.z / rho,
                    -h * q.dot(&e1) / rho,
                    -h * q.dot(&e2) / rho,
                    0.0,
                ],
                df.to_vec(),
                q / rho,
                q * (ca / rho) - axis * sa,
            )
        }
    };
    let along = grad_rho.dot(ray) / grad_f.dot(ray);
    let gradient = direct.iter().zip(&df).map(|(d, f)| d - along * f).collect();
    Some((rho, gradient))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_radius_gradient_matches_central_differences() {
        let plane = LaserSurface::Plane {
            normal: Vector3::new(0.03, -0.02, 1.0).normalize(),
            distance: 250.0,
        };
        let cone = LaserSurface::Cone {
            apex: Vector3::new(3.0, -2.0, 40.0),
            axis: Vector3::new(0.02, 0.03, 1.0).normalize(),
            half_angle_rad: 60f64.to_radians(),
        };
        let ray = Vector3::new(0.4, -0.25, 1.0).normalize();
        for surface in [plane, cone] {
            let (rho, g) = radius_and_gradient(&surface, &ray).unwrap();
            assert!(rho > 10.0, "{rho}");
            for (i, gi) in g.iter().enumerate() {
                let h = 1e-6;
                let mut delta = vec![0.0; surface.n_params()];
                delta[i] = h;
                let up = radius_and_gradient(&surface.perturbed(&delta), &ray)
                    .unwrap()
                    .0;
                delta[i] = -h;
                let down = radius_and_gradient(&surface.perturbed(&delta), &ray)
                    .unwrap()
                    .0;
                let numeric = (up - down) / (2.0 * h);
                assert!(
                    (gi - numeric).abs() <= 1e-5 * numeric.abs().max(1.0),
                    "parameter {i}: analytic {gi}, numeric {numeric}"
                );
            }
        }
    }

    #[test]
    fn a_ray_that_misses_the_plane_has_no_radius() {
        let plane = LaserSurface::Plane {
            normal: Vector3::z(),
            distance: 100.0,
        };
        assert!(radius_and_gradient(&plane, &Vector3::new(1.0, 0.0, -0.1)).is_none());
    }
}
