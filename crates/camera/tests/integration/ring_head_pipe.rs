//! Ring-head calibration from rings of known diameter, against rendered calibration-pipe
//! frames (`laserprof_sim::rings`, the standard look: a red ring four times dimmer at its
//! dimmest, read noise 0.005 of full scale) whose ring pixels come from the radial extraction
//! (`laserprof_peak::rings`). The head is calibrated on some diameters and judged on a frame
//! of another: its radii must stay within 0.1 % of that diameter. The simulator ray-casts the
//! wall, which is not the fit's model; the tests also feed it what the fit does not model (a
//! cone fitted as a plane, an elliptical ring, a ring off the head axis).

// Test helpers outside #[test] functions may unwrap: a failure is a test failure.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

use laserprof_camera::ring_head_calibration::{RingHeadCalibration, SurfaceKind};
use laserprof_camera::ring_head_certify::certify_ring_head;
use laserprof_camera::ring_head_pipe::{KnownRing, calibrate_ring_head_from_rings};
use laserprof_camera::{LensModel, PinholeCamera, RingHead};
use laserprof_peak::rings::{RingOptions, extract_rings_file};
use laserprof_sim::encode::{ImageFormat, encode_raster};
use laserprof_sim::rings::{Pipe, PipePlacement, RingLaser, RingScene, render_ring};
use nalgebra::{Vector2, Vector3};

fn intrinsics() -> laserprof_sim::camera::Intrinsics {
    RingScene::standard().camera
}

fn camera() -> PinholeCamera {
    let k = intrinsics();
    PinholeCamera::new(
        k.width,
        k.height,
        LensModel::Opencv5,
        k.focal_and_principal(),
        &k.distortion.opencv(),
    )
    .unwrap()
}

/// A laser plane 280 ahead, its normal tilted about 1 deg from the optical axis.
fn plane_normal() -> Vector3<f64> {
    Vector3::new(0.012, -0.015, 1.0).normalize()
}

fn plane_laser() -> RingLaser {
    RingLaser::Plane {
        normal: plane_normal(),
        offset: 280.0,
    }
}

/// A diffractive cone: apex 60 ahead and off the optical axis, axis tilted, 45 deg wide.
fn cone_apex() -> Vector3<f64> {
    Vector3::new(2.0, -1.5, 60.0)
}

fn cone_axis() -> Vector3<f64> {
    Vector3::new(0.015, 0.01, 1.0).normalize()
}

fn cone_laser() -> RingLaser {
    RingLaser::Cone {
        apex: cone_apex(),
        axis: cone_axis(),
        half_angle_deg: 45.0,
    }
}

/// The pipe placement whose axis is the line through `point` along `direction`, shifted by
/// `offset` (camera x) off it.
fn coaxial(point: Vector3<f64>, direction: Vector3<f64>, offset: f64) -> PipePlacement {
    let d = direction.normalize();
    // R_y(yaw) R_x(pitch) z = (cos p sin y, -sin p, cos p cos y).
    let pitch = (-d.y).asin();
    let yaw = d.x.atan2(d.z);
    // Where the line crosses the camera's z = 0 plane.
    let at = point - d * (point.z / d.z);
    PipePlacement {
        offset_x: at.x + offset,
        offset_y: at.y,
        yaw_deg: yaw.to_degrees(),
        pitch_deg: pitch.to_degrees(),
        travel: 0.0,
    }
}

/// Renders `scene` into `dir` as `name`, extracts its ring and returns the ring's pixels.
fn ring_pixels(dir: &Path, name: &str, scene: &RingScene, seed: u64) -> Vec<Vector2<f64>> {
    let frame = render_ring(scene, seed).unwrap();
    let path = dir.join(name);
    std::fs::write(
        &path,
        encode_raster(&frame.image, ImageFormat::Png8).unwrap(),
    )
    .unwrap();
    let pixels: Vec<Vector2<f64>> = extract_rings_file(&path, &RingOptions::default())
        .iter()
        .filter_map(|r| r.point.map(|p| Vector2::new(p.u, p.v)))
        .collect();
    assert!(pixels.len() > 900, "{name}: {} ring points", pixels.len());
    pixels
}

/// A calibration-pipe frame of `diameter` for `laser`, its pipe coaxial with the head (or
/// offset by `offset`), optionally oval (`semi_axes`).
fn known_ring(
    dir: &Path,
    laser: RingLaser,
    diameter: f64,
    offset: f64,
    semi_axes: Option<[f64; 2]>,
    seed: u64,
) -> KnownRing {
    let placement = match laser {
        RingLaser::Plane { normal, .. } => coaxial(Vector3::zeros(), normal, offset),
        RingLaser::Cone { apex, axis, .. } => coaxial(apex, axis, offset),
    };
    let mut scene = RingScene::calibration_pipe(intrinsics(), laser, diameter, placement);
    if let Some(semi_axes) = semi_axes {
        scene.pipe = Pipe {
            semi_axes,
            orientation_deg: 30.0,
            ..Pipe::circular(diameter / 2.0)
        };
    }
    let name = format!("ring_{diameter}_{seed}.png");
    KnownRing {
        pixels: ring_pixels(dir, &name, &scene, seed),
        name,
        diameter,
    }
}

/// The calibrated head's radii on a held-out ring: (largest |mean radius - D/2|, RMS of the
/// point radii about D/2), both over the ring's nominal diameter.
fn held_out_error(head: &RingHead, ring: &KnownRing) -> (f64, f64) {
    let radii: Vec<f64> = ring
        .pixels
        .iter()
        .map(|p| head.sample_at(p).unwrap().radius)
        .collect();
    let n = radii.len() as f64;
    let r = ring.diameter / 2.0;
    let mean = radii.iter().sum::<f64>() / n;
    let rms = (radii.iter().map(|x| (x - r).powi(2)).sum::<f64>() / n).sqrt();
    ((mean - r).abs() / ring.diameter, rms / ring.diameter)
}

fn calibrate(rings: &[KnownRing], kind: SurfaceKind) -> RingHeadCalibration {
    calibrate_ring_head_from_rings(&camera(), &[], rings, kind, 0.05).unwrap()
}

#[test]
fn plane_head_from_calibration_pipes_is_within_a_thousandth_of_a_held_out_diameter() {
    let dir = tempfile::tempdir().unwrap();
    let rings: Vec<KnownRing> = [200.0, 260.0, 330.0]
        .into_iter()
        .enumerate()
        .map(|(i, d)| known_ring(dir.path(), plane_laser(), d, 0.0, None, i as u64))
        .collect();
    let cal = calibrate(&rings, SurfaceKind::Plane);
    let (_, normal) = cal.head.surface.axis();
    let tilt = normal.angle(&plane_normal()).to_degrees();
    let held_out = known_ring(dir.path(), plane_laser(), 290.0, 0.0, None, 9);
    let (bias, rms) = held_out_error(&cal.head, &held_out);
    eprintln!(
        "plane: normal off {tilt:.4} deg, held-out D 290: mean radius error {:.4} %, RMS {:.4} % \
         of D; residual sd {:.5}",
        bias * 100.0,
        rms * 100.0,
        cal.residual_sd
    );
    assert!(tilt < 0.05, "normal off by {tilt} deg");
    assert!(bias <= 1e-3 && rms <= 1e-3, "{bias} {rms}");
    // Certified at 0.1 % of the smallest diameter, with every point's leave-one-ring-out
    // error computed.
    assert!(cal.points.iter().all(|p| p.loo_error.is_finite()));
    let verdict = certify_ring_head(&cal, "mm", 0.2, 0.95).unwrap();
    assert!(verdict.pass, "{}", verdict.summary());
    assert!(
        verdict.summary().contains("leave-one-ring-out"),
        "{}",
        verdict.summary()
    );
}

#[test]
fn cone_head_from_calibration_pipes_is_within_a_thousandth_and_a_plane_fit_fails() {
    let dir = tempfile::tempdir().unwrap();
    let rings: Vec<KnownRing> = [80.0, 110.0, 150.0]
        .into_iter()
        .enumerate()
        .map(|(i, d)| known_ring(dir.path(), cone_laser(), d, 0.0, None, 20 + i as u64))
        .collect();
    let cal = calibrate(&rings, SurfaceKind::Cone);
    let (apex, axis) = cal.head.surface.axis();
    let tilt = axis.angle(&cone_axis()).to_degrees();
    let held_out = known_ring(dir.path(), cone_laser(), 130.0, 0.0, None, 29);
    let (bias, rms) = held_out_error(&cal.head, &held_out);
    eprintln!(
        "cone: axis off {tilt:.4} deg, apex {apex:?}, held-out D 130: mean radius error {:.4} %, \
         RMS {:.4} % of D; residual sd {:.5}",
        bias * 100.0,
        rms * 100.0,
        cal.residual_sd
    );
    assert!(tilt < 0.2, "axis off by {tilt} deg");
    assert!(bias <= 1e-3 && rms <= 1e-3, "{bias} {rms}");
    // Certified at 0.1 % of the largest diameter.
    let verdict = certify_ring_head(&cal, "mm", 0.15, 0.95).unwrap();
    assert!(verdict.pass, "{}", verdict.summary());

    // The same frames fitted as a plane: the model is wrong, and certification says so.
    let plane = calibrate(&rings, SurfaceKind::Plane);
    let verdict = certify_ring_head(&plane, "mm", 0.15, 0.95).unwrap();
    eprintln!("cone fitted as a plane: {}", verdict.summary());
    assert!(!verdict.pass, "{}", verdict.summary());
}

#[test]
fn an_elliptical_ring_shows_in_the_residuals_not_in_the_surface() {
    let dir = tempfile::tempdir().unwrap();
    // The middle ring is oval by +-0.4 (0.3 % of its diameter) about its nominal radius.
    let mut rings = vec![known_ring(dir.path(), plane_laser(), 200.0, 0.0, None, 40)];
    rings.push(known_ring(
        dir.path(),
        plane_laser(),
        260.0,
        0.0,
        Some([130.4, 129.6]),
        41,
    ));
    rings.push(known_ring(dir.path(), plane_laser(), 330.0, 0.0, None, 42));
    let cal = calibrate(&rings, SurfaceKind::Plane);
    let oval: Vec<f64> = cal
        .points
        .iter()
        .filter(|p| p.view == rings[1].name)
        .map(|p| p.residual.abs())
        .collect();
    let largest = oval.iter().copied().fold(0.0, f64::max);
    let held_out = known_ring(dir.path(), plane_laser(), 290.0, 0.0, None, 49);
    let (bias, rms) = held_out_error(&cal.head, &held_out);
    eprintln!(
        "oval ring: largest residual {largest:.4}; held-out mean error {:.4} %, RMS {:.4} %",
        bias * 100.0,
        rms * 100.0
    );
    assert!((0.3..0.55).contains(&largest), "{largest}");
    assert!(bias <= 1e-3 && rms <= 1e-3, "{bias} {rms}");
    // A tolerance below the ovality fails on the residuals.
    let verdict = certify_ring_head(&cal, "mm", 0.25, 0.95).unwrap();
    assert!(!verdict.pass && verdict.reasons.iter().any(|r| r.contains("a residual")));
}

/// The first harmonic of the head's radii on a ring: the amplitude of `a cos + b sin` fitted
/// with the mean by least squares (SVD), the ring's apparent offset from the head axis.
fn apparent_offset(head: &RingHead, ring: &KnownRing) -> f64 {
    let samples: Vec<(f64, f64)> = ring
        .pixels
        .iter()
        .map(|p| {
            let s = head.sample_at(p).unwrap();
            (s.angle_rad, s.radius)
        })
        .collect();
    let a = nalgebra::DMatrix::from_fn(samples.len(), 3, |i, j| match j {
        0 => 1.0,
        1 => samples[i].0.cos(),
        _ => samples[i].0.sin(),
    });
    let b = nalgebra::DVector::from_fn(samples.len(), |i, _| samples[i].1);
    let x = a.svd(true, true).solve(&b, 1e-12).unwrap();
    x[1].hypot(x[2])
}

#[test]
fn rings_sharing_an_offset_move_the_axis_not_the_diameters() {
    let dir = tempfile::tempdir().unwrap();
    // Pipes 1.0 (0.3 to 0.5 % of D) off the head axis along the camera's x, all alike: the
    // model has no offset, the fit tilts the axis through the pipes' centres.
    let offset: Vec<KnownRing> = [200.0, 260.0, 330.0]
        .iter()
        .enumerate()
        .map(|(i, &d)| known_ring(dir.path(), plane_laser(), d, 1.0, None, 60 + i as u64))
        .collect();
    let held_out = known_ring(dir.path(), plane_laser(), 290.0, 0.0, None, 69);
    let biased = calibrate(&offset, SurfaceKind::Plane);
    let (bias, rms) = held_out_error(&biased.head, &held_out);
    let tilt = biased
        .head
        .surface
        .axis()
        .1
        .angle(&plane_normal())
        .to_degrees();
    let seen_offset = apparent_offset(&biased.head, &held_out);
    let verdict = certify_ring_head(&biased, "mm", 0.2, 0.95).unwrap();
    eprintln!(
        "offset 1.0: normal off {tilt:.4} deg; coaxial held-out D 290: mean radius error {:.4} %, \
         RMS {:.4} %, apparent offset {seen_offset:.4}; {}",
        bias * 100.0,
        rms * 100.0,
        verdict.summary()
    );
    // The diameters stay right; a coaxial ring reads off-centre by about the offset.
    assert!(bias <= 1e-3, "{bias}");
    assert!((0.7..1.3).contains(&seen_offset), "{seen_offset}");
    // The certification cannot see an offset every ring shares (a limitation: centre the
    // rings on the head's axis).
    assert!(verdict.pass, "{}", verdict.summary());
}

#[test]
fn too_few_rings_one_cone_diameter_and_bad_pixels_are_clear_errors() {
    let ring = |name: &str, diameter: f64, radius_px: f64| KnownRing {
        name: name.into(),
        diameter,
        pixels: (0..360)
            .map(|k| {
                let a = f64::from(k).to_radians();
                Vector2::new(479.5 + radius_px * a.cos(), 359.5 + radius_px * a.sin())
            })
            .collect(),
    };
    let cal = |rings: &[KnownRing], kind| {
        calibrate_ring_head_from_rings(&camera(), &[], rings, kind, 0.1)
            .unwrap_err()
            .to_string()
    };
    let e = cal(&[ring("a", 200.0, 200.0)], SurfaceKind::Plane);
    assert!(e.contains("at least 2"), "{e}");
    let same = [ring("a", 200.0, 200.0), ring("b", 200.0, 250.0)];
    let e = cal(&same, SurfaceKind::Cone);
    assert!(e.contains("at least two diameters"), "{e}");
    let mut bad = [ring("a", 200.0, 200.0), ring("b", 260.0, 250.0)];
    bad[1].pixels[4].x = f64::NAN;
    let e = cal(&bad, SurfaceKind::Plane);
    assert!(e.contains("ring b") && e.contains("ring pixel 5"), "{e}");
    let e = cal(
        &[ring("a", -1.0, 200.0), ring("b", 260.0, 250.0)],
        SurfaceKind::Plane,
    );
    assert!(e.contains("ring a") && e.contains("positive length"), "{e}");
    let few = [
        KnownRing {
            pixels: vec![Vector2::new(600.0, 360.0); 3],
            ..ring("a", 200.0, 0.0)
        },
        KnownRing {
            pixels: vec![Vector2::new(700.0, 360.0); 3],
            ..ring("b", 260.0, 0.0)
        },
    ];
    let e = cal(&few, SurfaceKind::Cone);
    assert!(
        e.contains("too few ring points") && e.contains("at least 12"),
        "{e}"
    );
}
