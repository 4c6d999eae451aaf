//! Ring-head calibration recovered from simulated ring-on-board views: a known camera and laser
//! plane or cone, boards posed around the head axis, corners and ring pixels projected with
//! noise, board poses estimated from the noisy corners, the surface refitted; the radius error
//! over a pipe's wall must stay within 0.1 % of its diameter.

// Test helpers outside #[test] functions may unwrap: a failure is a test failure.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::f64::consts::TAU;

use laserprof_camera::ring_head_calibration::{RingView, SurfaceKind, calibrate_ring_head};
use laserprof_camera::ring_head_certify::certify_ring_head;
use laserprof_camera::{
    BoardGeometry, BoardSize, LaserSurface, LensModel, PinholeCamera, Pose, RingHead, estimate_pose,
};
use nalgebra::{Matrix3, Rotation3, Vector2, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Lengths in mm: a 960x720 camera, a 9x6 board of 20 mm squares.
fn camera() -> PinholeCamera {
    PinholeCamera::new(
        960,
        720,
        LensModel::Opencv5,
        [700.0, 698.0, 483.0, 355.0],
        &[-0.11, 0.035, 0.0004, -0.0003, 0.0],
    )
    .unwrap()
}

fn board() -> BoardGeometry {
    BoardGeometry {
        size: BoardSize { cols: 9, rows: 6 },
        square: 15.0,
    }
}

fn plane() -> LaserSurface {
    LaserSurface::Plane {
        normal: Vector3::new(0.02, -0.015, 1.0).normalize(),
        distance: 260.0,
    }
}

fn cone() -> LaserSurface {
    LaserSurface::Cone {
        apex: Vector3::new(1.5, -2.0, 130.0),
        axis: Vector3::new(0.015, 0.01, 1.0).normalize(),
        half_angle_rad: 30f64.to_radians(),
    }
}

/// A board facing the head axis at `radius` in direction `phi` about it, its centre where the
/// laser meets that radius, its columns along the tangent, its rows along the axis tilted by
/// `tilt` toward the radial direction; the ring crosses the middle of a row of squares.
fn board_pose(truth: &RingHead, phi: f64, radius: f64, tilt: f64) -> Pose {
    let (_, axis) = truth.surface.axis();
    let (right, top) = truth.angle_basis();
    let dir = right * phi.cos() + top * phi.sin();
    let tangent = axis.cross(&dir);
    // The wall point the laser lights at this radius and angle.
    let pixel = truth.pixel_of(phi, radius).unwrap();
    let centre = truth.wall_point(&pixel).unwrap();
    let bx = tangent;
    let by = (axis * tilt.cos() + dir * tilt.sin()).normalize();
    let bz = bx.cross(&by);
    let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[bx, by, bz]));
    let b = board();
    let half = Vector3::new(
        (b.size.cols - 1) as f64 * b.square / 2.0,
        (b.size.rows - 1) as f64 * b.square / 2.0,
        0.0,
    );
    Pose {
        rotation,
        translation: centre - rotation * half,
    }
}

/// Ring pixels of the laser on a posed board: the surface's generators (apex + t g) met with
/// the board plane, projected, with Gaussian pixel noise.
fn ring_pixels(
    truth: &RingHead,
    pose: &Pose,
    sigma: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<Vector2<f64>> {
    let noise = Normal::new(0.0, sigma).unwrap();
    let (origin, axis) = truth.surface.axis();
    let half_angle = match truth.surface {
        LaserSurface::Plane { .. } => std::f64::consts::FRAC_PI_2,
        LaserSurface::Cone { half_angle_rad, .. } => half_angle_rad,
    };
    let (right, top) = truth.angle_basis();
    let n = pose.normal();
    let d = n.dot(&pose.translation);
    let mut out = Vec::new();
    for k in 0..7200 {
        let theta = TAU * f64::from(k) / 7200.0;
        let g =
            axis * half_angle.cos() + (right * theta.cos() + top * theta.sin()) * half_angle.sin();
        let t = (d - n.dot(&origin)) / n.dot(&g);
        // Also skips a NaN t (a ray parallel to the plane).
        if t.is_nan() || t <= 0.0 {
            continue;
        }
        let x = origin + g * t;
        let b = pose.rotation.inverse() * (x - pose.translation);
        let s = board().square;
        if b.x < 0.0 || b.y < 0.0 || b.x > 8.0 * s || b.y > 5.0 * s {
            continue;
        }
        if let Some(p) = truth.camera.project(&x) {
            out.push(p + Vector2::new(noise.sample(rng), noise.sample(rng)));
        }
    }
    out
}

/// Views at 8 angles about the axis and three radii, the boards tilted 25 to 40 deg, corners
/// with 0.1 px noise and poses estimated from them.
fn views(truth: &RingHead, ring_sigma: f64, seed: u64) -> Vec<RingView> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let corner_noise = Normal::new(0.0, 0.1).unwrap();
    let mut out = Vec::new();
    for (i, radius) in [55.0, 75.0, 95.0].into_iter().enumerate() {
        for k in 0..8 {
            let phi = TAU * f64::from(k) / 8.0 + 0.2 * i as f64;
            // Tilted toward the camera, which sees a board facing the axis edge-on.
            let tilt = -(25.0 + 7.5 * f64::from(k % 3)).to_radians();
            let pose = board_pose(truth, phi, radius, tilt);
            let corners: Option<Vec<Vector2<f64>>> = board()
                .object_points()
                .iter()
                .map(|p| {
                    truth.camera.project(&pose.apply(p)).map(|c| {
                        c + Vector2::new(
                            corner_noise.sample(&mut rng),
                            corner_noise.sample(&mut rng),
                        )
                    })
                })
                .collect();
            let Some(corners) = corners else { continue };
            let inside = corners
                .iter()
                .all(|c| c.x > 5.0 && c.y > 5.0 && c.x < 955.0 && c.y < 715.0);
            if !inside {
                continue;
            }
            let estimated = estimate_pose(&truth.camera, &board(), &corners).unwrap();
            out.push(RingView {
                name: format!("r{radius}_k{k}.png"),
                pose: estimated,
                pixels: ring_pixels(truth, &pose, ring_sigma, &mut rng),
            });
        }
    }
    out
}

/// Largest |radius error| of the fitted head over a pipe's wall at `radius`, 360 angles, where
/// the truth is seen in the image.
fn max_radius_error(truth: &RingHead, fitted: &RingHead, radius: f64) -> f64 {
    (0..360)
        .filter_map(|k| {
            let angle = TAU * f64::from(k) / 360.0;
            let px = truth.pixel_of(angle, radius)?;
            let inside = px.x > 0.0 && px.y > 0.0 && px.x < 959.0 && px.y < 719.0;
            inside.then(|| (fitted.sample_at(&px).unwrap().radius - radius).abs())
        })
        .fold(0.0, f64::max)
}

fn axis_angle_deg(a: &LaserSurface, b: &LaserSurface) -> f64 {
    a.axis().1.angle(&b.axis().1).to_degrees()
}

#[test]
fn plane_head_is_recovered_within_a_thousandth_of_the_diameter() {
    let truth = RingHead::exact(camera(), plane());
    let views = views(&truth, 0.1, 1);
    assert!(views.len() >= 16, "{} views", views.len());
    let cal = calibrate_ring_head(
        &truth.camera,
        &[],
        &board(),
        &views,
        SurfaceKind::Plane,
        0.1,
    )
    .unwrap();
    let tilt = axis_angle_deg(&truth.surface, &cal.head.surface);
    assert!(tilt < 0.05, "normal off by {tilt} deg");
    for radius in [60.0, 90.0] {
        let err = max_radius_error(&truth, &cal.head, radius);
        println!(
            "plane: {} views, normal off {tilt:.4} deg; radius {radius} mm: max error {err:.4} mm = {:.4} % of the diameter",
            views.len(),
            100.0 * err / (2.0 * radius)
        );
        assert!(
            err <= 1e-3 * 2.0 * radius,
            "radius {radius}: error {err} mm"
        );
    }
    let verdict = certify_ring_head(&cal, "mm", 0.2, 0.95).unwrap();
    assert!(verdict.pass, "{}", verdict.summary());
    let strict = certify_ring_head(&cal, "mm", 1e-4, 0.95).unwrap();
    assert!(
        !strict.pass && strict.reasons.len() >= 2,
        "{}",
        strict.summary()
    );
}

#[test]
fn cone_head_is_recovered_within_a_thousandth_of_the_diameter() {
    let truth = RingHead::exact(camera(), cone());
    let views = views(&truth, 0.1, 2);
    assert!(views.len() >= 16, "{} views", views.len());
    let cal =
        calibrate_ring_head(&truth.camera, &[], &board(), &views, SurfaceKind::Cone, 0.1).unwrap();
    let tilt = axis_angle_deg(&truth.surface, &cal.head.surface);
    assert!(tilt < 0.2, "axis off by {tilt} deg");
    let (
        LaserSurface::Cone {
            half_angle_rad: a, ..
        },
        LaserSurface::Cone {
            half_angle_rad: b, ..
        },
    ) = (&truth.surface, &cal.head.surface)
    else {
        panic!("not a cone: {:?}", cal.head.surface)
    };
    assert!(
        (a - b).abs().to_degrees() < 0.1,
        "half-angle {} vs {}",
        b.to_degrees(),
        a.to_degrees()
    );
    for radius in [60.0, 90.0] {
        let err = max_radius_error(&truth, &cal.head, radius);
        println!(
            "cone: {} views, axis off {tilt:.4} deg, half-angle off {:.4} deg; radius {radius} mm: max error {err:.4} mm = {:.4} % of the diameter",
            views.len(),
            (a - b).abs().to_degrees(),
            100.0 * err / (2.0 * radius)
        );
        assert!(
            err <= 1e-3 * 2.0 * radius,
            "radius {radius}: error {err} mm"
        );
    }
    // The reported uncertainty covers the error it claims to.
    let px = truth.pixel_of(1.0, 80.0).unwrap();
    let s = cal.head.sample_at(&px).unwrap();
    assert!(s.u > 0.0 && s.u < 0.2, "u = {}", s.u);
}

#[test]
fn a_plane_fit_to_a_cone_fails_its_certification() {
    let truth = RingHead::exact(camera(), cone());
    let views = views(&truth, 0.1, 3);
    let cal = calibrate_ring_head(
        &truth.camera,
        &[],
        &board(),
        &views,
        SurfaceKind::Plane,
        0.1,
    )
    .unwrap();
    let verdict = certify_ring_head(&cal, "mm", 0.2, 0.95).unwrap();
    assert!(!verdict.pass, "{}", verdict.summary());
}

#[test]
fn degenerate_views_are_clear_errors() {
    let truth = RingHead::exact(camera(), plane());
    let all = views(&truth, 0.1, 4);
    // The error a calibration from `views` with `kind` fails with.
    let error = |views: &[RingView], kind: SurfaceKind| {
        calibrate_ring_head(&truth.camera, &[], &board(), views, kind, 0.1)
            .unwrap_err()
            .to_string()
    };
    // One board: its ring points lie on one line.
    let e = error(&all[..1], SurfaceKind::Plane);
    assert!(e.contains("lie on one line"), "{e}");
    let e = error(&all[..1], SurfaceKind::Cone);
    assert!(e.contains("lie in one plane"), "{e}");
    // The same board pose repeated is no better.
    let same = vec![all[0].clone(), all[0].clone(), all[0].clone()];
    let e = error(&same, SurfaceKind::Plane);
    assert!(e.contains("lie on one line"), "{e}");
    // Too few points.
    let mut few = all[0].clone();
    few.pixels.truncate(2);
    let e = error(&[few], SurfaceKind::Cone);
    assert!(
        e.contains("too few ring points") && e.contains("at least 12"),
        "{e}"
    );
    // A NaN pixel names its view.
    let mut bad = all.clone();
    bad[2].pixels[5].x = f64::NAN;
    let e = error(&bad, SurfaceKind::Plane);
    assert!(
        e.contains(&bad[2].name) && e.contains("ring pixel 6"),
        "{e}"
    );
    // No views at all.
    let e = error(&[], SurfaceKind::Plane);
    assert!(e.contains("no ring-on-board views"), "{e}");
}
