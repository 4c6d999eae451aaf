//! End-to-end: `laserprof-jig ring-head` on rendered chessboards (corners found by the tool)
//! with the ring's pixels in a ring-records table, against the true laser plane; and on rendered
//! calibration-pipe frames of known diameter, their rings found by the radial extraction.

// Test helpers outside #[test] functions may unwrap: a failure is a test failure.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::f64::consts::TAU;
use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;

use laserprof_camera::camera_file::CameraFile;
use laserprof_camera::ring_head_calibration::RingCalibrationSource;
use laserprof_camera::ring_head_file::RingHeadFile;
use laserprof_camera::{LaserSurface, LensModel, PinholeCamera, RingHead};
use laserprof_peak::rings::{RING_COLUMNS, RingOptions, extract_rings_file};
use laserprof_sim::camera::{Camera, CameraPose, Intrinsics};
use laserprof_sim::chessboard::{self, Board, Look};
use laserprof_sim::encode::{ImageFormat, encode_raster};
use laserprof_sim::rings::{PipePlacement, RingScene, render_ring};
use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const BOARD: Board = Board {
    cols: 9,
    rows: 6,
    square: 10.0,
    margin: 6.0,
};

/// The library's camera for a simulated one (the same Brown-Conrady coefficients).
fn library_camera(k: &Intrinsics) -> PinholeCamera {
    PinholeCamera::new(
        k.width,
        k.height,
        LensModel::Opencv5,
        k.focal_and_principal(),
        &k.distortion.opencv(),
    )
    .unwrap()
}

fn truth() -> RingHead {
    let camera = library_camera(&chessboard::vga_test_camera());
    RingHead::exact(
        camera,
        LaserSurface::Plane {
            normal: Vector3::new(0.01, -0.01, 1.0).normalize(),
            distance: 300.0,
        },
    )
}

/// Renders boards around the head axis (each crossed by the laser along the middle of a row
/// of squares, tilted toward the camera) into `dir` and writes their ring records.
fn write_views(dir: &Path, head: &RingHead) -> String {
    let k = chessboard::vga_test_camera();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (origin, axis) = head.surface.axis();
    let (right, top) = head.angle_basis();
    let mut records =
        String::from("path,ray,angle_deg,status,u,v,radius_px,amplitude,width_used,message\n");
    let mut written = 0;
    for (i, radius) in [55.0, 75.0].into_iter().enumerate() {
        for j in 0..8 {
            let phi = TAU * f64::from(j) / 8.0 + 0.3 * i as f64;
            let radial = right * phi.cos() + top * phi.sin();
            let tilt = -(25.0 + 5.0 * f64::from(j % 3)).to_radians();
            let bx = axis.cross(&radial);
            let by = axis * tilt.cos() + radial * tilt.sin();
            let rotation = Matrix3::from_columns(&[bx, by, bx.cross(&by)]);
            let centre = origin + radial * radius;
            let half = Vector3::new(4.0 * BOARD.square, 2.5 * BOARD.square, 0.0);
            let pose = CameraPose {
                rotation,
                translation: centre - rotation * half,
            };
            let cam = Camera {
                intrinsics: k,
                pose,
            };
            let inside = BOARD.outline().iter().all(|c| {
                cam.project(c)
                    .is_some_and(|(u, v)| u > 4.0 && v > 4.0 && u < 635.0 && v < 475.0)
            });
            if !inside {
                continue;
            }
            let view =
                chessboard::render_view(&cam, &BOARD, None, &Look::default(), &mut rng).unwrap();
            let name = format!("board_{i}_{j}.png");
            view.image.save(dir.join(&name)).unwrap();
            written += 1;
            // The laser line across the board: points of the plane along the board's x.
            for ray in 0..200 {
                let x = BOARD.square * 8.0 * f64::from(ray) / 199.0;
                let p = pose.rotation * Vector3::new(x, 2.5 * BOARD.square, 0.0) + pose.translation;
                let (angle, _) = head.angle_and_radius(&p);
                let px = head.camera.project(&p).unwrap();
                let _ = writeln!(
                    records,
                    "{name},{ray},{:.4},ok,{:.5},{:.5},0,1,5,",
                    angle.to_degrees(),
                    px.x,
                    px.y
                );
            }
        }
    }
    assert!(written >= 8, "only {written} boards in view");
    records
}

fn jig(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_laserprof-jig"))
        .args(args)
        .output()
        .expect("run laserprof-jig")
}

#[test]
fn ring_head_from_rendered_boards_recovers_the_laser_plane() {
    let tmp = tempfile::tempdir().unwrap();
    let head = truth();
    let records = write_views(tmp.path(), &head);
    let camera = tmp.path().join("camera.json");
    std::fs::write(
        &camera,
        serde_json::to_string(&CameraFile::from_camera(&head.camera)).unwrap(),
    )
    .unwrap();
    let rings = tmp.path().join("rings.csv");
    std::fs::write(&rings, &records).unwrap();
    let out = tmp.path().join("ring-head.json");
    let report = tmp.path().join("ring-head.html");
    let p = |x: &Path| x.display().to_string();
    let args = [
        "ring-head",
        "--camera",
        &p(&camera),
        "--rings",
        &p(&rings),
        "--board",
        "9x6",
        "--square",
        "10mm",
        "--unit",
        "mm",
        "--tolerance",
        "0.3mm",
        "--out",
        &p(&out),
        "--report",
        &p(&report),
    ];
    let run = jig(&args);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(0), "{stderr}");
    let file = RingHeadFile::open(&out).unwrap();
    let tilt = file
        .head()
        .surface
        .axis()
        .1
        .angle(&head.surface.axis().1)
        .to_degrees();
    assert!(tilt < 0.1, "normal off by {tilt} deg");
    let cert = file.certification.as_ref().unwrap();
    assert!(cert.pass, "{}", cert.summary());
    let html = std::fs::read_to_string(&report).unwrap();
    assert!(html.contains("PASS") && html.contains("board_0_0.png"));

    // An image the records name but the folder lacks is skipped, named, and exit 1.
    std::fs::write(
        &rings,
        format!("{records}missing.png,0,0,ok,10,10,0,1,5,\n"),
    )
    .unwrap();
    let run = jig(&args);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("missing.png"), "{stderr}");
}

/// Renders a calibration pipe of `diameter` (mm) coaxial with the standard ring scene's
/// laser plane into `dir`, extracts its ring with the radial extraction and appends its
/// records (paths relative to `dir`) to `table`; returns the image's name.
fn write_pipe_frame(dir: &Path, diameter: f64, seed: u64, table: &mut String) -> String {
    let standard = RingScene::standard();
    let scene = RingScene::calibration_pipe(
        standard.camera,
        standard.laser,
        diameter,
        PipePlacement::default(),
    );
    let frame = render_ring(&scene, seed).unwrap();
    let name = format!("pipe_{diameter}.png");
    let path = dir.join(&name);
    std::fs::write(
        &path,
        encode_raster(&frame.image, ImageFormat::Png8).unwrap(),
    )
    .unwrap();
    for r in extract_rings_file(&path, &RingOptions::default()) {
        let cells = r.point.map_or_else(
            || ",,,".to_string(),
            |p| format!("{},{},{},{}", p.u, p.v, p.radius, p.amplitude),
        );
        let _ = writeln!(
            table,
            "{name},{},{},{},{cells},,",
            r.ray,
            r.angle_deg,
            r.status.as_str()
        );
    }
    name
}

#[test]
fn ring_head_from_rendered_calibration_pipes_measures_a_held_out_pipe() {
    let tmp = tempfile::tempdir().unwrap();
    let standard = RingScene::standard();
    let camera = library_camera(&standard.camera);
    let camera_path = tmp.path().join("camera.json");
    std::fs::write(
        &camera_path,
        serde_json::to_string(&CameraFile::from_camera(&camera)).unwrap(),
    )
    .unwrap();
    let mut table = RING_COLUMNS.join(",") + "\n";
    let mut diameters = String::from("path,diameter\n");
    for (i, diameter) in [200.0, 260.0, 330.0].into_iter().enumerate() {
        let name = write_pipe_frame(tmp.path(), diameter, i as u64, &mut table);
        let _ = writeln!(diameters, "{name},{diameter}mm");
    }
    let rings = tmp.path().join("rings.csv");
    std::fs::write(&rings, &table).unwrap();
    let diameters_path = tmp.path().join("diameters.csv");
    std::fs::write(&diameters_path, &diameters).unwrap();
    let out = tmp.path().join("ring-head.json");
    let report = tmp.path().join("ring-head.html");
    let p = |x: &Path| x.display().to_string();
    let args = [
        "ring-head",
        "--camera",
        &p(&camera_path),
        "--rings",
        &p(&rings),
        "--diameters",
        &p(&diameters_path),
        "--unit",
        "mm",
        "--tolerance",
        "0.2mm",
        "--out",
        &p(&out),
        "--report",
        &p(&report),
    ];
    let run = jig(&args);
    let stdout = String::from_utf8_lossy(&run.stdout);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(0), "{stdout}{stderr}");
    assert!(stdout.contains("from 3 rings"), "{stdout}");
    let file = RingHeadFile::open(&out).unwrap();
    assert_eq!(file.calibration.source, RingCalibrationSource::KnownRings);
    let tilt = file
        .head()
        .surface
        .axis()
        .1
        .angle(&Vector3::z())
        .to_degrees();
    assert!(tilt < 0.05, "normal off by {tilt} deg");
    let cert = file.certification.as_ref().unwrap();
    assert!(cert.pass, "{}", cert.summary());
    let html = std::fs::read_to_string(&report).unwrap();
    assert!(html.contains("PASS") && html.contains("pipe_260.png"));

    // The model measures a pipe it was not calibrated on within 0.1 % of its diameter.
    let mut held_out = String::new();
    let name = write_pipe_frame(tmp.path(), 290.0, 9, &mut held_out);
    let radii: Vec<f64> = extract_rings_file(&tmp.path().join(&name), &RingOptions::default())
        .iter()
        .filter_map(|r| r.point)
        .map(|q| {
            file.head()
                .sample_at(&nalgebra::Vector2::new(q.u, q.v))
                .unwrap()
                .radius
        })
        .collect();
    let worst = radii.iter().map(|r| (r - 145.0).abs()).fold(0.0, f64::max);
    assert!(
        radii.len() > 900 && worst <= 0.29,
        "{} points, worst {worst}",
        radii.len()
    );

    // An image without a diameter is a usage error naming it.
    std::fs::write(&diameters_path, "path,diameter\npipe_200.png,200mm\n").unwrap();
    let run = jig(&args);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("pipe_260.png") && stderr.contains("no diameter"),
        "{stderr}"
    );
    // --help shows the known-ring example.
    let help = jig(&["ring-head", "--help"]);
    assert!(String::from_utf8_lossy(&help.stdout).contains("--diameters diameters.csv"));
}
