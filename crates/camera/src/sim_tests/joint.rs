//! Joint refinement against the two-step head on simulated heads: corners and laser pixels
//! projected through `laserprof-sim`'s own camera (its distortion and projection code, not the
//! estimator's), with Gaussian pixel noise.

use laserprof_sim::camera::CameraPose;
use laserprof_sim::chessboard::LaserSheet;
use nalgebra::Vector3;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

use super::*;
use crate::joint::{JointCalibration, JointInput, refine_jointly};
use crate::laser_points::board_points;
use crate::plane::fit_plane;
use crate::plane_covariance::{PlaneView, with_full_covariance};

/// One simulated head: the laser sheet, how many plain and laser views, the pixel noise.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SimHead {
    pub(crate) normal: [f64; 3],
    /// A point of the plane, camera frame (mm).
    pub(crate) through: [f64; 3],
    pub(crate) plain_views: usize,
    pub(crate) laser_views: usize,
    pub(crate) noise_px: f64,
}

impl SimHead {
    pub(crate) fn sheet(&self) -> LaserSheet {
        let normal = Vector3::from(self.normal).normalize();
        LaserSheet {
            normal,
            distance: normal.dot(&Vector3::from(self.through)),
            sigma: 1.0,
            peak: 0.5,
        }
    }
}

/// The data of one noise draw: every view's corners and laser pixels.
pub(crate) struct Draw {
    pub(crate) views: Vec<View>,
    pub(crate) laser: Vec<Vec<Vector2<f64>>>,
    pub(crate) plain_views: usize,
}

pub(crate) fn geometry() -> BoardGeometry {
    BoardGeometry {
        size: BoardSize { cols: 9, rows: 6 },
        square: sim_board().square,
    }
}

/// Poses of a head's views (plain first, then laser views centred on the laser plane).
pub(crate) fn head_poses(head: &SimHead, seed: u64) -> Vec<CameraPose> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let sheet = head.sheet();
    let mut poses = chessboard::random_poses(
        &sim_intrinsics(),
        &sim_board(),
        &sim_range(),
        None,
        head.plain_views,
        &mut rng,
    )
    .unwrap();
    poses.extend(
        chessboard::random_poses(
            &sim_intrinsics(),
            &sim_board(),
            &sim_range(),
            Some(&sheet),
            head.laser_views,
            &mut rng,
        )
        .unwrap(),
    );
    poses
}

/// Corners of every view and laser pixels of the laser views (40 points along the line
/// across the board's inner corners), each with Gaussian noise: corners on both coordinates,
/// laser pixels on the column (the direction a row's peak detector measures).
pub(crate) fn draw(head: &SimHead, poses: &[CameraPose], rng: &mut ChaCha8Rng) -> Draw {
    let noise = Normal::new(0.0, head.noise_px).unwrap();
    let sheet = head.sheet();
    let board = sim_board();
    let (xmax, ymax) = (
        (board.cols - 1) as f64 * board.square,
        (board.rows - 1) as f64 * board.square,
    );
    let mut views = Vec::new();
    let mut laser = Vec::new();
    for (i, pose) in poses.iter().enumerate() {
        let cam = Camera {
            intrinsics: sim_intrinsics(),
            pose: *pose,
        };
        let corners = board
            .corners()
            .iter()
            .map(|p| {
                let (u, v) = cam.project(p).unwrap();
                Vector2::new(u + noise.sample(rng), v + noise.sample(rng))
            })
            .collect();
        views.push(View {
            name: format!("view{i:02}"),
            corners,
        });
        let mut pixels = Vec::new();
        if i >= head.plain_views {
            // The laser plane in the board frame: m . (x, y) = c on z = 0.
            let m = pose.rotation.transpose() * sheet.normal;
            let c = sheet.distance - sheet.normal.dot(&pose.translation);
            let dir = Vector2::new(-m.y, m.x).normalize();
            let foot = Vector2::new(m.x, m.y) * (c / (m.x * m.x + m.y * m.y));
            for k in 0..400 {
                let s = -400.0 + 2.0 * k as f64;
                let b = foot + dir * s;
                if b.x < 0.0 || b.y < 0.0 || b.x > xmax || b.y > ymax || pixels.len() >= 40 {
                    continue;
                }
                let (u, v) = cam.project(&Vector3::new(b.x, b.y, 0.0)).unwrap();
                pixels.push(Vector2::new(u + noise.sample(rng), v));
            }
            assert!(pixels.len() >= 20, "the laser line misses board {i}");
        }
        laser.push(pixels);
    }
    Draw {
        views,
        laser,
        plain_views: head.plain_views,
    }
}

/// The two-step head: intrinsics from the plain views, then each laser view's pose with the
/// camera fixed, its laser pixels back-projected onto the board and one plane fitted by SVD.
pub(crate) struct TwoStep {
    pub(crate) calibration: CameraCalibration,
    pub(crate) poses: Vec<Pose>,
    pub(crate) plane: LaserPlane,
    /// Per laser view, the pixels whose points the plane was fitted to.
    pub(crate) plane_pixels: Vec<Vec<Vector2<f64>>>,
}

impl TwoStep {
    /// The two-step plane with the camera's covariance and the laser views' pose noise
    /// propagated into it ([`crate::plane_covariance`]).
    pub(crate) fn full_plane(&self, d: &Draw) -> LaserPlane {
        let views: Vec<PlaneView<'_>> = d.views[d.plain_views..]
            .iter()
            .zip(&self.plane_pixels)
            .map(|(v, pixels)| PlaneView {
                corners: &v.corners,
                pixels,
            })
            .collect();
        with_full_covariance(
            &self.plane,
            &self.calibration.camera,
            &self.calibration.covariance,
            self.calibration.sigma_px,
            &geometry(),
            &views,
        )
        .unwrap()
    }
}

pub(crate) fn two_step(d: &Draw) -> TwoStep {
    let board = geometry();
    let calibration = calibrate_intrinsics(
        &d.views[..d.plain_views],
        &board,
        640,
        480,
        &CalibrationOptions::default(),
    )
    .unwrap();
    let mut poses = calibration.poses.clone();
    let mut points = Vec::new();
    let mut plane_pixels = Vec::new();
    for (view, pixels) in d.views[d.plain_views..]
        .iter()
        .zip(&d.laser[d.plain_views..])
    {
        let pose = estimate_pose(&calibration.camera, &board, &view.corners).unwrap();
        let on_board = board_points(&calibration.camera, &pose, &board, pixels).unwrap();
        plane_pixels.push(
            on_board
                .iter()
                .filter_map(|x| calibration.camera.project(x))
                .collect(),
        );
        points.extend(on_board);
        poses.push(pose);
    }
    TwoStep {
        plane: fit_plane(&points).unwrap(),
        calibration,
        poses,
        plane_pixels,
    }
}

pub(crate) fn joint(d: &Draw, seed: &TwoStep) -> JointCalibration {
    let mut inlier = seed.calibration.inlier.clone();
    inlier.extend(
        d.views[d.plain_views..]
            .iter()
            .map(|v| vec![true; v.corners.len()]),
    );
    refine_jointly(
        &JointInput {
            views: &d.views,
            inlier: &inlier,
            laser: &d.laser,
            board: &geometry(),
            fixed: &[],
        },
        &seed.calibration.camera,
        &seed.poses,
        &seed.plane,
    )
    .unwrap()
}

/// Pixels of the true laser line over the field: board-free points of the true plane at
/// depths 300-500 mm across the image, with the pixel each projects to.
pub(crate) fn field_points(head: &SimHead) -> Vec<(Vector2<f64>, Vector3<f64>)> {
    let sheet = head.sheet();
    let cam = Camera {
        intrinsics: sim_intrinsics(),
        pose: CameraPose {
            rotation: nalgebra::Matrix3::identity(),
            translation: Vector3::zeros(),
        },
    };
    let mut out = Vec::new();
    for i in 0..9 {
        for j in 0..5 {
            let (y_over_z, z) = (-0.3 + 0.075 * i as f64, 300.0 + 50.0 * j as f64);
            // x from n . (x, y, z) = d.
            let n = sheet.normal;
            let x = (sheet.distance - n.y * y_over_z * z - n.z * z) / n.x;
            let p = Vector3::new(x, y_over_z * z, z);
            if let Some((u, v)) = cam.project_camera_point(&p)
                && (0.0..640.0).contains(&u)
                && (0.0..480.0).contains(&v)
            {
                out.push((Vector2::new(u, v), p));
            }
        }
    }
    out
}

/// The radial direction of the simulated heads: in the true plane, orthogonal to the camera's
/// y axis (the laser line's direction in the image).
pub(crate) fn radial(head: &SimHead) -> Vector3<f64> {
    head.sheet().normal.cross(&Vector3::y()).normalize()
}

/// Errors of a head against the truth: normal (deg), offset (mm), radius RMS (mm) over the
/// field points (radius `radial . X`, the radial direction of [`radial`]).
pub(crate) fn errors(
    head: &SimHead,
    camera: &PinholeCamera,
    plane: &LaserPlane,
) -> (f64, f64, f64) {
    let sheet = head.sheet();
    // A fitted plane's normal points away from the camera (distance > 0); so does the truth's
    // here, whichever way the sheet was written.
    let sign = sheet.distance.signum();
    let angle = plane
        .normal
        .dot(&(sheet.normal * sign))
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees();
    let offset = (plane.distance - sheet.distance * sign).abs();
    let e = radial(head);
    let field = field_points(head);
    let ss: f64 = field
        .iter()
        .map(|(px, truth)| (e.dot(&plane.intersect(camera, px).unwrap()) - e.dot(truth)).powi(2))
        .sum();
    (angle, offset, (ss / field.len() as f64).sqrt())
}

pub(crate) fn heads() -> [SimHead; 3] {
    [
        SimHead {
            normal: [1.0, 0.05, 0.35],
            through: [0.0, 0.0, 400.0],
            plain_views: 12,
            laser_views: 5,
            noise_px: 0.15,
        },
        SimHead {
            normal: [1.0, -0.1, -0.5],
            through: [30.0, 0.0, 380.0],
            plain_views: 8,
            laser_views: 4,
            noise_px: 0.2,
        },
        // Intrinsics weakly determined: three plain views.
        SimHead {
            normal: [1.0, 0.0, 0.25],
            through: [-20.0, 0.0, 420.0],
            plain_views: 3,
            laser_views: 4,
            noise_px: 0.2,
        },
    ]
}

/// Mean of (two-step, joint) errors over `draws` noise draws of `head` (one pose set).
pub(crate) fn compare(head: &SimHead, seed: u64, draws: usize) -> ([f64; 3], [f64; 3]) {
    let poses = head_poses(head, seed);
    let mut rng = ChaCha8Rng::seed_from_u64(seed + 1000);
    let (mut a, mut b) = ([0.0; 3], [0.0; 3]);
    for _ in 0..draws {
        let d = draw(head, &poses, &mut rng);
        let two = two_step(&d);
        let j = joint(&d, &two);
        let e2 = errors(head, &two.calibration.camera, &two.plane);
        let ej = errors(head, &j.camera, &j.plane);
        for (acc, e) in [(&mut a, e2), (&mut b, ej)] {
            acc[0] += e.0 / draws as f64;
            acc[1] += e.1 / draws as f64;
            // Mean square, rooted below.
            acc[2] += e.2 * e.2 / draws as f64;
        }
    }
    a[2] = a[2].sqrt();
    b[2] = b[2].sqrt();
    (a, b)
}

#[test]
fn noise_free_two_step_heads_have_no_error_whichever_way_the_sheet_faces() {
    // Head 1's sheet is written with its normal toward the camera; the fitted plane's faces
    // away, and the comparison must not count that as an error.
    for (i, head) in heads().iter().enumerate() {
        let head = SimHead {
            noise_px: 1e-9,
            ..*head
        };
        let poses = head_poses(&head, 5);
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let two = two_step(&draw(&head, &poses, &mut rng));
        let (angle, offset, radius) = errors(&head, &two.calibration.camera, &two.plane);
        assert!(
            angle < 1e-5 && offset < 1e-4 && radius < 1e-4,
            "head {i}: {angle} deg {offset} mm {radius} mm"
        );
    }
}

#[test]
fn joint_refinement_recovers_an_exact_head_from_a_perturbed_seed() {
    let head = SimHead {
        noise_px: 1e-9,
        ..heads()[0]
    };
    let poses = head_poses(&head, 5);
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let d = draw(&head, &poses, &mut rng);
    let mut seed = two_step(&d);
    seed.calibration.camera.params[0] += 3.0;
    seed.calibration.camera.params[4] += 0.01;
    seed.plane = seed.plane.perturbed(0.01, -0.01, 2.0);
    let j = joint(&d, &seed);
    let (angle, offset, radius) = errors(&head, &j.camera, &j.plane);
    assert!(
        angle < 1e-6 && offset < 1e-5 && radius < 1e-5,
        "{angle} deg {offset} mm {radius} mm"
    );
    assert!(j.laser_rms_px < 1e-6 && j.corner_rms_px < 1e-6);
    let t = sim_intrinsics();
    assert!((j.camera.fx() - t.fx).abs() < 1e-5 && (j.camera.cy() - t.cy).abs() < 1e-5);
}

#[test]
fn joint_is_no_worse_than_two_step_and_better_with_few_views() {
    let mut radius_ratio = Vec::new();
    for (i, head) in heads().iter().enumerate() {
        let (two, joint) = compare(head, 40 + i as u64, 6);
        // Radius RMS over six draws per head: no worse, to 2 %.
        assert!(
            joint[2] <= 1.02 * two[2],
            "head {i}: radius {} vs {}",
            joint[2],
            two[2]
        );
        radius_ratio.push(joint[2] / two[2]);
    }
    // Three plain views: the laser views' corners and lines firm up the intrinsics.
    assert!(
        radius_ratio[2] < 0.8,
        "few views: joint/two-step radius RMS {radius_ratio:?}"
    );
}

/// The table of BENCHMARKS.md: `cargo test -p laserprof-camera --lib joint_vs_two_step_table
/// -- --ignored --nocapture`.
#[test]
#[ignore = "a study: prints the joint vs two-step table"]
fn joint_vs_two_step_table() {
    println!(
        "| head | views (plain + laser) | noise px | normal deg two-step / joint | offset mm | radius RMS mm |"
    );
    for (i, head) in heads().iter().enumerate() {
        let (two, joint) = compare(head, 40 + i as u64, 20);
        println!(
            "| {i} | {} + {} | {} | {:.4} / {:.4} | {:.4} / {:.4} | {:.4} / {:.4} |",
            head.plain_views,
            head.laser_views,
            head.noise_px,
            two[0],
            joint[0],
            two[1],
            joint[1],
            two[2],
            joint[2]
        );
    }
}

/// Which calibration of the head a coverage study recalibrates.
#[derive(Debug, Clone, Copy)]
pub(crate) enum HeadPath {
    /// The joint fit, its camera-and-plane covariance.
    Joint,
    /// The two-step fit with the full covariance of [`TwoStep::full_plane`].
    TwoStep,
    /// The two-step fit with the plane's own covariance only (the points' scatter).
    TwoStepScatterOnly,
}

/// Coverage of the 95 % radius intervals (`radius ± 1.96 u`, `u` from the covariance of camera
/// and plane) over `draws` recalibrations of `head` on fresh noise, at every field point.
pub(crate) fn radius_coverage(
    head: &SimHead,
    seed: u64,
    draws: usize,
    path: HeadPath,
) -> (f64, usize) {
    let poses = head_poses(head, seed);
    let mut rng = ChaCha8Rng::seed_from_u64(seed + 2000);
    let e = radial(head);
    let field = field_points(head);
    // The draws come from one seeded stream in order; the recalibrations, the cost, run in
    // parallel and their counts add up the same in any order.
    let data: Vec<_> = (0..draws).map(|_| draw(head, &poses, &mut rng)).collect();
    let counts: Vec<(usize, usize)> = data
        .par_iter()
        .map(|d| {
            let two = two_step(d);
            let (camera, camera_std, plane) = match path {
                HeadPath::Joint => {
                    let j = joint(d, &two);
                    (j.camera, j.camera_std, j.plane)
                }
                HeadPath::TwoStep => {
                    let plane = two.full_plane(d);
                    (two.calibration.camera, two.calibration.std, plane)
                }
                HeadPath::TwoStepScatterOnly => {
                    (two.calibration.camera, two.calibration.std, two.plane)
                }
            };
            let model = PinholeHead {
                camera,
                camera_std,
                plane,
                frame: Some(crate::head::HeadFrame {
                    radial: e,
                    offset: 0.0,
                    covariance: [[0.0; 2]; 2],
                    rms: 0.0,
                    n_samples: 0,
                }),
                // The field pixels are exact: only the calibration's uncertainty.
                pixel_sigma: 0.0,
            };
            let inside = field
                .iter()
                .filter(|(px, truth)| {
                    let r = model.radius_at(px).unwrap();
                    assert!(r.u > 0.0);
                    (r.radius - e.dot(truth)).abs() <= 1.96 * r.u
                })
                .count();
            (inside, field.len())
        })
        .collect();
    let (inside, total) = counts
        .iter()
        .fold((0, 0), |(i, t), &(di, dt)| (i + di, t + dt));
    (inside as f64 / total as f64, total)
}

#[test]
fn joint_radius_uncertainty_covers_95_percent_of_recalibrations() {
    let (coverage, n) = radius_coverage(&heads()[1], 77, 60, HeadPath::Joint);
    assert!(
        (0.93..=0.97).contains(&coverage),
        "coverage {coverage} of {n} intervals"
    );
}

/// The two-step path with the camera's covariance. 200 draws: the 45 intervals of one draw move
/// together, so the count is worth about 200 independent trials, a standard error of 1.5
/// points about 95 % (fewer draws would put the 93-97 % band within one standard error); the
/// seed is fixed, so the figure is the same on every run.
#[test]
fn two_step_radius_uncertainty_with_the_camera_covers_95_percent_of_recalibrations() {
    let (coverage, n) = radius_coverage(&heads()[0], 78, 200, HeadPath::TwoStep);
    println!("two-step head 0: coverage of 95 % radius intervals {coverage:.4} over {n} intervals");
    assert!(
        (0.93..=0.97).contains(&coverage),
        "coverage {coverage} of {n} intervals"
    );
}

/// The joint coverage figure of BENCHMARKS.md: `cargo test -p laserprof-camera --lib
/// joint_radius_coverage_study -- --ignored --nocapture`.
#[test]
#[ignore = "a study: 100 recalibrations per head"]
fn joint_radius_coverage_study() {
    coverage_study(HeadPath::Joint);
}

/// The two-step coverage figures of BENCHMARKS.md, with and without the camera's covariance:
/// `cargo test -p laserprof-camera --lib two_step_radius_coverage_study -- --ignored
/// --nocapture`.
#[test]
#[ignore = "a study: 100 recalibrations per head and path"]
fn two_step_radius_coverage_study() {
    coverage_study(HeadPath::TwoStepScatterOnly);
    coverage_study(HeadPath::TwoStep);
}

fn coverage_study(path: HeadPath) {
    for (i, head) in heads().iter().enumerate() {
        let (coverage, n) = radius_coverage(head, 90 + i as u64, 100, path);
        println!(
            "{path:?} head {i}: coverage of 95 % radius intervals {coverage:.4} over {n} intervals"
        );
    }
}

#[test]
fn the_pinhole_kind_of_a_two_step_head_carries_the_camera_uncertainty() {
    let head = heads()[0];
    let poses = head_poses(&head, 41);
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let d = draw(&head, &poses, &mut rng);
    let two = two_step(&d);
    let full = two.full_plane(&d);
    let frame = crate::head::HeadFrame {
        radial: radial(&head),
        offset: 12.0,
        covariance: [[1e-8, 2e-9], [2e-9, 1e-4]],
        rms: 0.0,
        n_samples: 0,
    };
    let model = PinholeHead {
        camera: two.calibration.camera.clone(),
        camera_std: two.calibration.std.clone(),
        plane: full,
        frame: Some(frame),
        pixel_sigma: 0.0,
    };
    let (px, _) = field_points(&head)[20];
    let raster = PinholeRaster {
        head: model.clone(),
        row: px.y,
    };
    let n_camera = model.camera.params.len();
    assert_eq!(raster.n_params(), 5 + n_camera);
    assert_eq!(raster.parameter_names()[5], "camera_fx");
    assert_eq!(raster.parameters()[5], model.camera.fx());
    let (radius, g) = raster.distance_and_gradient(px.x).unwrap();
    let c = raster.covariance();
    let var: f64 = (0..g.len())
        .map(|i| (0..g.len()).map(|j| g[i] * c[i][j] * g[j]).sum::<f64>())
        .sum();
    let at = model.radius_at(&px).unwrap();
    assert!((radius - at.radius).abs() < 1e-9);
    assert!(
        (var.sqrt() - at.u).abs() < 1e-9 * at.u.max(1.0),
        "raster u {} vs head u {}",
        var.sqrt(),
        at.u
    );
    // The camera's share is most of it: without it the raster says far less.
    let scatter_only = PinholeRaster {
        head: PinholeHead {
            plane: two.plane.clone(),
            ..model.clone()
        },
        row: px.y,
    };
    assert_eq!(scatter_only.n_params(), 5);
    let (_, g0) = scatter_only.distance_and_gradient(px.x).unwrap();
    let c0 = scatter_only.covariance();
    let var0: f64 = (0..5)
        .map(|i| (0..5).map(|j| g0[i] * c0[i][j] * g0[j]).sum::<f64>())
        .sum();
    assert!(var0 < 0.5 * var, "scatter only {var0} vs full {var}");
}
