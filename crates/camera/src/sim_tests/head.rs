//! The laser plane and head frame of the seed-like sim heads.

use super::*;

#[test]
fn exact_plane_and_jig_samples_give_the_radius_on_every_row() {
    let heads = laserprof_sim::jig::seed_like_heads().unwrap();
    for head in &heads {
        let camera = library_camera(&head.camera.intrinsics);
        // Points of the laser plane (head z = 0) spread over it, in the camera frame.
        let pts: Vec<nalgebra::Vector3<f64>> = (0..40)
            .map(|i| {
                let (x, y) = (4.0 + 0.1 * i as f64, -1.0 + 0.05 * (i * 7 % 40) as f64);
                head.camera
                    .pose
                    .to_camera(&nalgebra::Vector3::new(x, y, 0.0))
            })
            .collect();
        let plane = plane::fit_plane(&pts).unwrap();
        let truth = head.laser_plane_camera();
        assert!(
            (plane.normal - truth.normal).norm() < 1e-12
                || (plane.normal + truth.normal).norm() < 1e-12
        );
        // Jig samples on 5 rows of 8 distances.
        let mut samples = Vec::new();
        for k in 0..8 {
            let d = 4.5 + 0.35 * k as f64;
            for v in [50.0, 200.0, 383.5, 600.0, 720.0] {
                let u = head.column_at_row(d, v).unwrap();
                samples.push((Vector2::new(u, v), d));
            }
        }
        let frame = crate::head::fit_head_frame(&camera, &plane, &samples).unwrap();
        assert!(frame.rms < 1e-9, "rms {}", frame.rms);
        let model = PinholeHead {
            camera: camera.clone(),
            camera_std: vec![0.0; 9],
            plane,
            frame: Some(frame),
            pixel_sigma: 0.05,
        };
        // The pinhole kind's gradient against central differences of its parameters.
        let raster = PinholeRaster {
            head: model.clone(),
            row: 300.0,
        };
        let u = head.column_at_row(5.5, 300.0).unwrap();
        let (r0, g) = raster.distance_and_gradient(u).unwrap();
        assert!((r0 - 5.5).abs() < 1e-9);
        let h = 1e-6;
        let shifted = |f: &dyn Fn(&mut PinholeHead, f64)| {
            let (mut a, mut b) = (raster.clone(), raster.clone());
            f(&mut a.head, h);
            f(&mut b.head, -h);
            (a.distance_and_gradient(u).unwrap().0 - b.distance_and_gradient(u).unwrap().0)
                / (2.0 * h)
        };
        let tilt_a =
            shifted(&|m, e| m.plane.normal = (m.plane.normal + m.plane.e1 * e).normalize());
        let plane_d = shifted(&|m, e| m.plane.distance += e);
        let turn = shifted(&|m, e| {
            let f = m.frame.as_mut().unwrap();
            let t = m.plane.normal.cross(&f.radial);
            f.radial = (f.radial + t * e).normalize();
        });
        let offset = shifted(&|m, e| m.frame.as_mut().unwrap().offset += e);
        for (name, numeric, analytic) in [
            ("a", tilt_a, g[0]),
            ("d", plane_d, g[2]),
            ("turn", turn, g[3]),
            ("offset", offset, g[4]),
        ] {
            assert!(
                (numeric - analytic).abs() < 1e-5,
                "{name}: {numeric} vs {analytic}"
            );
        }
        // Any pixel on the line at a distance not in the samples, on rows not sampled.
        for v in [10.0, 333.3, 757.0] {
            let u = head.column_at_row(6.123, v).unwrap();
            let r = model.radius_at(&Vector2::new(u, v)).unwrap();
            assert!(
                (r.radius - 6.123).abs() < 1e-9,
                "radius {} at row {v}",
                r.radius
            );
            assert!(r.u > 0.0 && r.u < 0.01);
        }
    }
}
