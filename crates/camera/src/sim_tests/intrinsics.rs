//! Intrinsic calibration from exact, noisy and degenerate views.

use super::*;

fn exact_views(n: usize, seed: u64) -> (Vec<View>, Vec<laserprof_sim::camera::CameraPose>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let poses = sim_poses(n, &mut rng);
    let views = poses
        .iter()
        .enumerate()
        .map(|(i, pose)| {
            let cam = Camera {
                intrinsics: sim_intrinsics(),
                pose: *pose,
            };
            let corners = sim_board()
                .corners()
                .iter()
                .map(|p| {
                    let (u, v) = cam.project(p).unwrap();
                    Vector2::new(u, v)
                })
                .collect();
            View {
                name: format!("view{i}"),
                corners,
            }
        })
        .collect();
    (views, poses)
}

fn geometry() -> BoardGeometry {
    BoardGeometry {
        size: BoardSize { cols: 9, rows: 6 },
        square: 20.0,
    }
}

#[test]
fn exact_corners_recover_the_camera_to_1e6_px() {
    let (views, _) = exact_views(12, 21);
    let cal = calibrate_intrinsics(
        &views,
        &geometry(),
        640,
        480,
        &CalibrationOptions::default(),
    )
    .unwrap();
    let t = sim_intrinsics();
    let truth = library_camera(&t);
    let (rms, max) = cross_validation::projection_difference(&truth, &cal.camera).unwrap();
    eprintln!(
        "exact: rms_px {:e}, projection diff rms {rms:e} max {max:e}, params {:?}",
        cal.rms_px, cal.camera.params
    );
    assert!(cal.rms_px < 1e-6);
    assert!(max < 1e-6, "max projection difference {max}");
    assert!((cal.camera.fx() - t.fx).abs() < 1e-6 && (cal.camera.cy() - t.cy).abs() < 1e-6);
    assert_eq!(cal.rejected, 0);
}

#[test]
fn noisy_corners_give_honest_standard_deviations_and_reject_an_outlier() {
    let (mut views, _) = exact_views(12, 22);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let noise = rand_distr::Normal::new(0.0, 0.1).unwrap();
    use rand_distr::Distribution;
    for v in &mut views {
        for c in &mut v.corners {
            c.x += noise.sample(&mut rng);
            c.y += noise.sample(&mut rng);
        }
    }
    views[3].corners[10].x += 3.0;
    let cal = calibrate_intrinsics(
        &views,
        &geometry(),
        640,
        480,
        &CalibrationOptions::default(),
    )
    .unwrap();
    assert!(!cal.inlier[3][10], "the 3 px outlier is rejected");
    assert!(cal.rejected <= 3, "rejected {}", cal.rejected);
    assert!((cal.sigma_px - 0.1).abs() < 0.01, "sigma {}", cal.sigma_px);
    let t = sim_intrinsics();
    let z = (cal.camera.fx() - t.fx) / cal.std[0];
    assert!(
        z.abs() < 4.0,
        "fx error {} std {}",
        cal.camera.fx() - t.fx,
        cal.std[0]
    );
    assert!(cal.std[0] > 0.0 && cal.std[2] > 0.0);
}

#[test]
fn too_few_and_fronto_parallel_views_are_clear_errors() {
    let (views, _) = exact_views(2, 23);
    let e = calibrate_intrinsics(
        &views,
        &geometry(),
        640,
        480,
        &CalibrationOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("at least 3 views"), "{e}");
    // Fronto-parallel boards at different places and distances.
    let truth = PinholeCamera::new(
        640,
        480,
        LensModel::Opencv5,
        [620.0, 615.0, 325.5, 236.0],
        &[0.0; 5],
    )
    .unwrap();
    let flat: Vec<View> = (0..5)
        .map(|i| {
            let pose = Pose {
                rotation: nalgebra::Rotation3::from_axis_angle(
                    &nalgebra::Vector3::z_axis(),
                    0.1 * i as f64,
                ),
                translation: nalgebra::Vector3::new(
                    -80.0 + 5.0 * i as f64,
                    -50.0,
                    400.0 + 20.0 * i as f64,
                ),
            };
            View {
                name: format!("flat{i}"),
                corners: geometry()
                    .object_points()
                    .iter()
                    .map(|p| truth.project(&pose.apply(p)).unwrap())
                    .collect(),
            }
        })
        .collect();
    let e = calibrate_intrinsics(&flat, &geometry(), 640, 480, &CalibrationOptions::default())
        .unwrap_err();
    assert!(e.to_string().contains("fronto-parallel"), "{e}");
    let e = calibrate_intrinsics(
        &views,
        &geometry(),
        640,
        480,
        &CalibrationOptions {
            fixed: vec!["k9".into()],
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("k9"));
}

#[test]
fn rational_model_and_fixed_parameters_recover_exact_corners() {
    let (views, _) = exact_views(12, 24);
    let opts = CalibrationOptions {
        lens: LensModel::Opencv8,
        fixed: vec!["k4".into(), "k5".into(), "k6".into()],
        ..Default::default()
    };
    let cal = calibrate_intrinsics(&views, &geometry(), 640, 480, &opts).unwrap();
    assert_eq!(cal.camera.params.len(), 12);
    assert!(cal.rms_px < 1e-6, "rms {}", cal.rms_px);
    assert_eq!(&cal.camera.params[9..], &[0.0, 0.0, 0.0]);
    assert_eq!(&cal.std[9..], &[0.0, 0.0, 0.0]);
    let truth = library_camera(&sim_intrinsics());
    let (_, max) = cross_validation::projection_difference(&truth, &cal.camera).unwrap();
    assert!(max < 1e-6, "max {max}");
}
