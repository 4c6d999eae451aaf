//! Tests of the camera module against `laserprof-sim` chessboards (ground truth by simulation).

use laserprof_sim::camera::{Camera, Intrinsics};
use laserprof_sim::chessboard::{self, Board, Look, PoseRange};
use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::*;

pub(crate) fn sim_intrinsics() -> Intrinsics {
    chessboard::vga_test_camera()
}

pub(crate) fn sim_board() -> Board {
    chessboard::test_board_9x6()
}

pub(crate) fn sim_range() -> PoseRange {
    chessboard::vga_test_poses()
}

/// `n` random board poses of the test rig, drawn from `rng`.
fn sim_poses(n: usize, rng: &mut ChaCha8Rng) -> Vec<laserprof_sim::camera::CameraPose> {
    chessboard::random_poses(&sim_intrinsics(), &sim_board(), &sim_range(), None, n, rng).unwrap()
}

/// Renders `n` views; returns (image, true corners) per view.
pub(crate) fn render_views(
    n: usize,
    seed: u64,
    look: &Look,
) -> Vec<(GrayImage, Vec<Vector2<f64>>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let poses = sim_poses(n, &mut rng);
    poses
        .into_iter()
        .map(|pose| {
            let cam = Camera {
                intrinsics: sim_intrinsics(),
                pose,
            };
            let v = chessboard::render_view(&cam, &sim_board(), None, look, &mut rng).unwrap();
            let truth = v.corners.iter().map(|c| Vector2::new(c[0], c[1])).collect();
            (GrayImage::from_dynamic(&v.image, Channel::Luma), truth)
        })
        .collect()
}

/// RMS distance from found corners to the truth, matching each to the nearest true corner.
pub(crate) fn corner_rms(found: &[Vector2<f64>], truth: &[Vector2<f64>]) -> f64 {
    let ss: f64 = found
        .iter()
        .map(|f| {
            truth
                .iter()
                .map(|t| (f - t).norm_squared())
                .fold(f64::MAX, f64::min)
        })
        .sum();
    (ss / found.len() as f64).sqrt()
}

#[test]
fn corners_on_noisy_8bit_boards_are_within_005_px_rms() {
    let look = Look::default(); // noise 2 counts of 255, blur 0.8 px, vignetting 0.2
    let views = render_views(4, 11, &look);
    let board = BoardSize { cols: 9, rows: 6 };
    for method in [Refinement::Gradient, Refinement::Saddle] {
        let opts = CornerOptions {
            refinement: method,
            ..CornerOptions::default()
        };
        let mut all = Vec::new();
        for (img, truth) in &views {
            let found = find_corners(img, board, &opts).unwrap();
            assert_eq!(found.len(), 54);
            all.push(corner_rms(&found, truth));
        }
        let rms = (all.iter().map(|r| r * r).sum::<f64>() / all.len() as f64).sqrt();
        eprintln!("{method:?}: corner RMS {rms:.4} px per view {all:?}");
        assert!(rms <= 0.05, "{method:?} rms {rms}");
    }
}

#[test]
fn corners_are_ordered_row_major_right_handed_from_the_image_origin() {
    let views = render_views(3, 5, &Look::default());
    let board = BoardSize { cols: 9, rows: 6 };
    for (img, truth) in &views {
        let found = find_corners(img, board, &CornerOptions::default()).unwrap();
        // Either the truth order or its 180-degree rotation (the board is symmetric under it).
        let same = (0..54).all(|k| (found[k] - truth[k]).norm() < 0.5);
        let rotated = (0..54).all(|k| (found[k] - truth[53 - k]).norm() < 0.5);
        assert!(same || rotated);
        assert!(found[0].norm() <= found[53].norm());
    }
}

#[test]
fn wrong_board_size_and_partial_board_are_clear_errors() {
    let views = render_views(1, 3, &Look::default());
    let (img, truth) = &views[0];
    let err = find_corners(
        img,
        BoardSize { cols: 7, rows: 6 },
        &CornerOptions::default(),
    )
    .unwrap_err();
    assert!(
        err.to_string().contains("9x6") || err.to_string().contains("6x9"),
        "{err}"
    );
    // Blank out the right third of the board: the grid is incomplete.
    let mut cut = img.clone();
    let umin = truth.iter().map(|p| p.x).fold(f64::MAX, f64::min);
    let umax = truth.iter().map(|p| p.x).fold(f64::MIN, f64::max);
    let cut_at = (umin + 0.7 * (umax - umin)) as usize;
    for v in 0..cut.height {
        for u in cut_at..cut.width {
            cut.data[v * cut.width + u] = 0.35;
        }
    }
    let err = find_corners(
        &cut,
        BoardSize { cols: 9, rows: 6 },
        &CornerOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(err, crate::JigError::BoardNotFound(_)), "{err}");
    // No board at all.
    let blank = GrayImage {
        width: 200,
        height: 100,
        data: vec![0.5; 20000],
    };
    assert!(
        find_corners(
            &blank,
            BoardSize { cols: 9, rows: 6 },
            &CornerOptions::default()
        )
        .is_err()
    );
}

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
    let cal = calibrate(
        &views,
        &geometry(),
        640,
        480,
        &CalibrationOptions::default(),
    )
    .unwrap();
    let t = sim_intrinsics();
    let d = t.distortion;
    let truth = PinholeCamera::new(
        640,
        480,
        LensModel::Opencv5,
        [t.fx, t.fy, t.cx, t.cy],
        &[d.k1, d.k2, d.p1, d.p2, d.k3],
    )
    .unwrap();
    let (rms, max) = intrinsics::projection_difference(&truth, &cal.camera).unwrap();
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
    let cal = calibrate(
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
    let e = calibrate(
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
    let e = calibrate(&flat, &geometry(), 640, 480, &CalibrationOptions::default()).unwrap_err();
    assert!(e.to_string().contains("fronto-parallel"), "{e}");
    let e = calibrate(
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

/// The library camera equal to a sim camera's intrinsics.
pub(crate) fn library_camera(k: &Intrinsics) -> PinholeCamera {
    let d = k.distortion;
    PinholeCamera::new(
        k.width,
        k.height,
        LensModel::Opencv5,
        [k.fx, k.fy, k.cx, k.cy],
        &[d.k1, d.k2, d.p1, d.p2, d.k3],
    )
    .unwrap()
}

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
        let frame = head::fit_head_frame(&camera, &plane, &samples).unwrap();
        assert!(frame.rms < 1e-9, "rms {}", frame.rms);
        let model = head::PinholeHead {
            camera: camera.clone(),
            camera_std: vec![0.0; 9],
            plane,
            frame: Some(frame),
            pixel_sigma: 0.05,
        };
        // The pinhole kind's gradient against central differences of its parameters.
        let raster = head::PinholeRaster {
            head: model.clone(),
            row: 300.0,
        };
        let u = head.column_at_row(5.5, 300.0).unwrap();
        let (r0, g) = raster.distance_and_gradient(u).unwrap();
        assert!((r0 - 5.5).abs() < 1e-9);
        let h = 1e-6;
        let shifted = |f: &dyn Fn(&mut head::PinholeHead, f64)| {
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

#[test]
#[ignore = "tuning study: cargo test -p laserprof-jig --lib corner_refinement_study -- --ignored --nocapture"]
fn corner_refinement_study() {
    let views = render_views(8, 11, &Look::default());
    let board = BoardSize { cols: 9, rows: 6 };
    for method in [Refinement::Gradient, Refinement::Saddle] {
        for window in [3.0, 5.0, 9.0] {
            for saddle_sigma in [0.0, 1.2, 2.0, 2.5] {
                if method == Refinement::Gradient && saddle_sigma > 0.0 {
                    continue;
                }
                let opts = CornerOptions {
                    refinement: method,
                    window: Some(window),
                    saddle_sigma,
                    ..CornerOptions::default()
                };
                let ss: f64 = views
                    .iter()
                    .map(|(img, truth)| {
                        corner_rms(&find_corners(img, board, &opts).unwrap(), truth).powi(2)
                    })
                    .sum();
                eprintln!(
                    "{method:?} window {window} sigma {saddle_sigma}: RMS {:.4} px",
                    (ss / views.len() as f64).sqrt()
                );
            }
        }
    }
}

#[test]
fn rational_model_and_fixed_parameters_recover_exact_corners() {
    let (views, _) = exact_views(12, 24);
    let opts = CalibrationOptions {
        lens: LensModel::Opencv8,
        fixed: vec!["k4".into(), "k5".into(), "k6".into()],
        ..Default::default()
    };
    let cal = calibrate(&views, &geometry(), 640, 480, &opts).unwrap();
    assert_eq!(cal.camera.params.len(), 12);
    assert!(cal.rms_px < 1e-6, "rms {}", cal.rms_px);
    assert_eq!(&cal.camera.params[9..], &[0.0, 0.0, 0.0]);
    assert_eq!(&cal.std[9..], &[0.0, 0.0, 0.0]);
    let truth = library_camera(&sim_intrinsics());
    let (_, max) = intrinsics::projection_difference(&truth, &cal.camera).unwrap();
    assert!(max < 1e-6, "max {max}");
}

#[test]
fn batch_corners_equal_sequential_and_mrgingham_files_read_back() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let views = render_views(3, 31, &Look::default());
    let mut paths = Vec::new();
    for (i, (img, _)) in views.iter().enumerate() {
        let p = dir.join(format!("v{i}.png"));
        let bytes: Vec<u8> = img.data.iter().map(|v| (v * 255.0).round() as u8).collect();
        image::GrayImage::from_raw(img.width as u32, img.height as u32, bytes)
            .unwrap()
            .save(&p)
            .unwrap();
        paths.push(p);
    }
    let board = BoardSize { cols: 9, rows: 6 };
    let opts = CornerOptions::default();
    let batch = corners::find_corners_batch(&paths, board, Channel::Luma, &opts, &|| {});
    let mut text = String::from("# filename x y level\n");
    for (p, r) in &batch {
        let seq = corners::find_corners_in_file(p, board, Channel::Luma, &opts).unwrap();
        assert_eq!(r.as_ref().unwrap(), &seq);
        for c in &seq.0 {
            text.push_str(&format!("{} {:?} {:?} 0\n", p.display(), c.x, c.y));
        }
    }
    text.push_str("missing.png - - -\n");
    let file = dir.join("corners.vnl");
    std::fs::write(&file, &text).unwrap();
    let back = corners::read_corners(&file, board).unwrap();
    assert_eq!(back.len(), 4);
    assert!(back[3].corners.is_none());
    assert_eq!(
        back[1].corners.as_ref().unwrap()[5],
        [
            batch[1].1.as_ref().unwrap().0[5].x,
            batch[1].1.as_ref().unwrap().0[5].y
        ]
    );
    // A file with a wrong count names the board.
    let bad = dir.join("bad.vnl");
    std::fs::write(&bad, "a.png 1 2 0\na.png 3 4 0\n").unwrap();
    let e = corners::read_corners(&bad, board).unwrap_err();
    assert!(
        e.to_string().contains("9x6") && e.to_string().contains("bad.vnl"),
        "{e}"
    );
    let bad = dir.join("bad2.vnl");
    std::fs::write(&bad, "a.png 1 nan 0\n").unwrap();
    let e = corners::read_corners(&bad, board).unwrap_err();
    assert!(e.to_string().contains(":1:"), "{e}");
}

#[test]
fn corners_on_16_bit_boards() {
    let look = Look {
        bit_depth: 16,
        noise_counts: 2.0 * 257.0,
        ..Look::default()
    };
    let views = render_views(1, 41, &look);
    let (img, truth) = &views[0];
    let found = find_corners(
        img,
        BoardSize { cols: 9, rows: 6 },
        &CornerOptions::default(),
    )
    .unwrap();
    let rms = corner_rms(&found, truth);
    assert!(rms <= 0.05, "16-bit rms {rms}");
}
