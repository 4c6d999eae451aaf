//! End-to-end: a full-pinhole head calibrated from calib-data with the tool (intrinsics from the
//! chessboard views, laser plane from the laser-on-board views, head frame from the jig images),
//! then the radius of the laser line on EVERY row of every jig image against the true distance.
//!
//! `LASERPROF_CALIB_DATA` may point at another copy of calib-data (default: the workspace's).

// Test helpers outside #[test] functions may unwrap: a failure is a test failure.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use laserprof_camera::head_file::HeadFile;
use nalgebra::Vector2;

fn calib_data() -> PathBuf {
    std::env::var_os("LASERPROF_CALIB_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../calib-data"))
}

fn jig_tool(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_laserprof-jig"))
        .args(args)
        .output()
        .expect("run laserprof-jig")
}

fn sorted(dir: &Path, prefix: &str) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| {
            let p = e.ok()?.path();
            let name = p.file_name()?.to_str()?.to_string();
            (name.starts_with(prefix) && name.ends_with(".jpg")).then(|| p.display().to_string())
        })
        .collect();
    v.sort();
    v
}

/// One image of a jig set's truth.csv: its name, true distance in inches, and whether the set
/// made it corrupt on purpose (its note says so).
struct TruthRow {
    image: String,
    distance: f64,
    corrupt: bool,
}

fn truth_rows(path: &Path) -> Vec<TruthRow> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let column = |name: &str| header.iter().position(|c| *c == name).unwrap();
    let (distance, note) = (column("true_distance_in"), column("note"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            TruthRow {
                image: f[0].to_string(),
                distance: f[distance].parse().unwrap(),
                corrupt: f[note].contains("corrupt"),
            }
        })
        .collect()
}

/// Fewest laser pixels a readable jig image may give: the line crosses most of the 768 rows.
const MIN_SAMPLES_PER_IMAGE: usize = 300;
/// Fewest rows of exact line pixels the model is checked on over a set.
const MIN_EXACT_ROWS: usize = 200;

#[test]
fn full_pinhole_head_gives_the_jig_distance_on_any_row() {
    let data = calib_data();
    let tmp = tempfile::tempdir().unwrap();
    let heads = laserprof_sim::jig::seed_like_heads().unwrap();
    for head in &heads {
        let name = head.name.as_str();
        let boards = data.join("chessboard").join(name);
        let camera = tmp.path().join(format!("{name}_camera.json"));
        let mut args = vec![
            "intrinsics",
            "--board",
            "9x6",
            "--square",
            "0.25in",
            "--out",
            camera.to_str().unwrap(),
        ];
        let views = sorted(&boards, "board_");
        assert!(
            views.len() >= 15,
            "chessboard views in {}",
            boards.display()
        );
        args.extend(views.iter().map(String::as_str));
        let out = jig_tool(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let cam: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&camera).unwrap()).unwrap();
        for key in [
            "fx",
            "fy",
            "cx",
            "cy",
            "distortion",
            "rms_px",
            "std",
            "per_view_rms",
        ] {
            assert!(cam.get(key).is_some(), "camera.json lacks {key}");
        }
        let k = &head.camera.intrinsics;
        assert!(
            (cam["fx"].as_f64().unwrap() - k.fx).abs() < 0.5
                && (cam["cy"].as_f64().unwrap() - k.cy).abs() < 0.5
        );

        let head_file = tmp.path().join(format!("{name}_head.json"));
        let jig_dir = data.join("jig").join(name);
        let distances = jig_dir.join("distances.csv");
        let mut args = vec![
            "laser-plane",
            "--camera",
            camera.to_str().unwrap(),
            "--board",
            "9x6",
            "--square",
            "0.25in",
            "--jig",
            distances.to_str().unwrap(),
            "--out",
            head_file.to_str().unwrap(),
        ];
        let model_file = tmp.path().join(format!("{name}_pinhole.json"));
        args.extend(["--model-out", model_file.to_str().unwrap(), "--head", name]);
        let report = tmp.path().join(format!("{name}_laser.html"));
        args.extend(["--report", report.to_str().unwrap()]);
        let lasers = sorted(&boards, "laser_");
        args.extend(lasers.iter().map(String::as_str));
        let out = jig_tool(&args);
        // Exit 1 exactly when the set holds a corrupt jig image, which must be reported as
        // truncated and skipped.
        let truth = truth_rows(&jig_dir.join("truth.csv"));
        let stderr = String::from_utf8_lossy(&out.stderr);
        let corrupt: Vec<&str> = truth
            .iter()
            .filter(|t| t.corrupt)
            .map(|t| t.image.as_str())
            .collect();
        assert_eq!(
            out.status.code(),
            Some(if corrupt.is_empty() { 0 } else { 1 }),
            "{stderr}"
        );
        for image in &corrupt {
            assert!(
                stderr.contains(image) && stderr.contains("truncated"),
                "{image}: {stderr}"
            );
        }
        let file = HeadFile::open(&head_file).unwrap();
        let model = file.head;
        // The two-step plane carries the camera's covariance from camera.json.
        assert_eq!(
            model.plane.camera_covariance.as_ref().map(Vec::len),
            Some(model.camera.params.len() + 3)
        );
        // The report: one figure per plane and jig photo (a rejected one under its reason),
        // and the uncertainty map.
        let html = std::fs::read_to_string(&report).unwrap();
        let photos = file.plane_images.len() + file.jig_images.len();
        let rejected = file
            .plane_images
            .iter()
            .chain(&file.jig_images)
            .filter(|r| r.error.is_some())
            .count();
        assert_eq!(rejected, corrupt.len());
        assert_eq!(
            html.matches("<figure").count(),
            photos,
            "{name}: figures in the report"
        );
        for image in &corrupt {
            assert!(
                html.contains("truncated") && html.contains(image),
                "{image}"
            );
        }
        assert!(html.contains("Radius standard uncertainty over the image"));
        assert!(html.contains("includes the camera's parameters"));
        // --joint on the same laser views: the plane carries the camera-and-plane covariance
        // of the camera the laser views' corners and lines refined.
        let joint_file = tmp.path().join(format!("{name}_joint_head.json"));
        let mut joint_args = args.clone();
        let out_at = joint_args.iter().position(|a| *a == "--out").unwrap();
        joint_args[out_at + 1] = joint_file.to_str().unwrap();
        let model_at = joint_args.iter().position(|a| *a == "--model-out").unwrap();
        joint_args.drain(model_at..model_at + 4);
        joint_args.push("--joint");
        let joint_out = jig_tool(&joint_args);
        assert_eq!(
            joint_out.status.code(),
            out.status.code(),
            "{}",
            String::from_utf8_lossy(&joint_out.stderr)
        );
        let joint = HeadFile::open(&joint_file).unwrap().head;
        let covariance = joint
            .plane
            .camera_covariance
            .as_ref()
            .expect("joint covariance");
        assert_eq!(covariance.len(), joint.camera.params.len() + 3);
        let probe = Vector2::new(head.column_at_row(5.9, 384.0).unwrap(), 384.0);
        let (two_step_r, joint_r) = (
            model.radius_at(&probe).unwrap(),
            joint.radius_at(&probe).unwrap(),
        );
        assert!(
            (joint_r.radius - 5.9).abs() < 0.002,
            "{name}: joint radius {}",
            joint_r.radius
        );
        assert!(
            (two_step_r.radius - 5.9).abs() < 0.002,
            "{name}: two-step radius {}",
            two_step_r.radius
        );
        // Both propagate the camera's uncertainty, but the joint fit here refines it from the
        // laser views alone (no --joint-corners), so its camera is less determined than the
        // 20-view calibration the two-step plane carries.
        assert!(
            joint_r.u > two_step_r.u,
            "{name}: u {} vs {}",
            joint_r.u,
            two_step_r.u
        );
        // The `pinhole` kind works where a jig model does: apply and certify.
        let out = jig_tool(&[
            "certify",
            "--model",
            model_file.to_str().unwrap(),
            "--tolerance",
            "0.002in",
        ]);
        assert_eq!(
            out.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&out.stdout)
        );
        let out = jig_tool(&[
            "apply",
            "--model",
            model_file.to_str().unwrap(),
            "--pixel",
            "450",
        ]);
        assert!(out.status.success());
        let line = String::from_utf8_lossy(&out.stdout)
            .lines()
            .nth(1)
            .unwrap()
            .to_string();
        let d: f64 = line.split(',').nth(1).unwrap().parse().unwrap();
        assert!((4.4..7.4).contains(&d), "{line}");

        // Every detected laser pixel of every jig image, against the TRUE distance; and the
        // exact line pixel of rows spread over the image (model error alone).
        let (mut ss_detected, mut n_detected, mut ss_exact, mut n_exact) =
            (0.0, 0usize, 0.0, 0usize);
        let mut worst_band = [0.0f64; 3];
        for TruthRow {
            image,
            distance: d,
            corrupt,
        } in truth
        {
            let samples = laserprof_camera::laser_points::jig_samples_from_image(
                &jig_dir.join(&image),
                d,
                0.05,
            );
            // The set's corrupt image must be refused as truncated; every other one must read.
            let samples = match (samples, corrupt) {
                (Err(e), true) => {
                    assert!(e.to_string().contains("truncated"), "{image}: {e}");
                    Vec::new()
                }
                (Ok(_), true) => panic!("{image} is corrupt but was read"),
                (Err(e), false) => panic!("{image}: {e}"),
                (Ok(samples), false) => samples,
            };
            assert!(
                corrupt || samples.len() >= MIN_SAMPLES_PER_IMAGE,
                "{image}: {} laser pixels, expected at least {MIN_SAMPLES_PER_IMAGE}",
                samples.len()
            );
            for (p, _) in samples {
                let r = model.radius_at(&p).unwrap();
                ss_detected += (r.radius - d).powi(2);
                n_detected += 1;
            }
            for v in (0..768).step_by(32) {
                let Ok(u) = head.column_at_row(d, f64::from(v)) else {
                    continue;
                };
                if !(0.0..1023.0).contains(&u) {
                    continue;
                }
                let r = model.radius_at(&Vector2::new(u, f64::from(v))).unwrap();
                let e = (r.radius - d).abs();
                ss_exact += e * e;
                n_exact += 1;
                let band = (v as usize * 3) / 768;
                worst_band[band] = worst_band[band].max(e);
            }
        }
        assert!(
            n_exact >= MIN_EXACT_ROWS,
            "{name}: {n_exact} exact line pixels, expected at least {MIN_EXACT_ROWS}"
        );
        let rms_detected = (ss_detected / n_detected as f64).sqrt();
        let rms_exact = (ss_exact / n_exact as f64).sqrt();
        eprintln!(
            "{name}: radius RMS vs true distance: {rms_detected:.6} in over {n_detected} detected laser pixels (all rows); \
             {rms_exact:.6} in on exact line pixels ({n_exact}); worst |error| top/middle/bottom third {worst_band:.6?} in"
        );
        assert!(rms_detected <= 0.0005, "{name}: RMS {rms_detected} in");
        assert!(
            rms_exact <= 0.0005,
            "{name}: exact-pixel RMS {rms_exact} in"
        );
    }
}
