//! End-to-end: `laserprof-pipe ring-scan` on ring records projected from a known ring head in a
//! round pipe, with a frame that has no ring and, separately, an image missing from the frames
//! table.

// Test helpers outside #[test] functions may unwrap: a failure is a test failure.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::f64::consts::TAU;
use std::fmt::Write as _;
use std::process::Command;

use laserprof_camera::ring_head_calibration::RingHeadCalibration;
use laserprof_camera::ring_head_file::RingHeadFile;
use laserprof_camera::{LaserSurface, LensModel, PinholeCamera, RingHead};
use nalgebra::Vector3;

fn head() -> RingHead {
    let camera = PinholeCamera::new(
        960,
        720,
        LensModel::Opencv5,
        [420.0, 420.0, 480.0, 360.0],
        &[0.0; 5],
    )
    .unwrap();
    RingHead::exact(
        camera,
        LaserSurface::Plane {
            normal: Vector3::z(),
            distance: 150.0,
        },
    )
}

fn pipe(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_laserprof-pipe"))
        .args(args)
        .output()
        .expect("run laserprof-pipe")
}

#[test]
fn ring_scan_writes_one_row_per_frame_and_says_which_lack_a_ring() {
    let tmp = tempfile::tempdir().unwrap();
    let head = head();
    let model = RingHeadFile::new(
        "mm",
        RingHeadCalibration {
            head: head.clone(),
            points: Vec::new(),
            residual_sd: 0.0,
            dof: 0,
            surface_rms: 0.0,
            views_used: 0,
            source: Default::default(),
        },
        None,
        Vec::new(),
    );
    let model_path = tmp.path().join("ring-head.json");
    std::fs::write(&model_path, model.to_json().unwrap()).unwrap();
    // Two frames of a 200 mm pipe, the head 5 mm right of its axis.
    let mut records =
        String::from("path,ray,angle_deg,status,u,v,radius_px,amplitude,width_used,message\n");
    for frame in ["f0.png", "f1.png"] {
        for k in 0..360 {
            let t = TAU * f64::from(k) / 360.0;
            let b = 5.0 * t.cos();
            let r = -b + (b * b + 100.0f64.powi(2) - 25.0).sqrt();
            let px = head.pixel_of(t, r).unwrap();
            let _ = writeln!(records, "{frame},{k},{k},ok,{},{},0,1,5,", px.x, px.y);
        }
    }
    let rings = tmp.path().join("rings.csv");
    std::fs::write(&rings, &records).unwrap();
    let frames = tmp.path().join("frames.csv");
    std::fs::write(&frames, "frame,distance\nf0.png,0\nf1.png,50\nf2.png,100\n").unwrap();
    let out = tmp.path().join("out");
    let p = |x: &std::path::Path| x.display().to_string();
    let args = [
        "ring-scan",
        "--rings",
        &p(&rings),
        "--frames",
        &p(&frames),
        "--model",
        &p(&model_path),
        "--baseline",
        "40mm",
        "--out",
        &p(&out),
    ];
    let run = pipe(&args);
    let stderr = String::from_utf8_lossy(&run.stderr);
    // f2.png has no records: exit 1, and its row says so.
    assert_eq!(run.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("frame f2.png: no ring"), "{stderr}");
    let table = std::fs::read_to_string(out.join("ring_frames.csv")).unwrap();
    let lines: Vec<&str> = table.lines().collect();
    assert_eq!(lines.len(), 4, "{table}");
    assert!(lines[3].contains("no ring records"), "{}", lines[3]);
    // The round pipe's mean diameter, 200 mm, in the first frame's row.
    let header: Vec<&str> = lines[0].split(',').collect();
    let col = header.iter().position(|c| *c == "d_mean").unwrap();
    let d_mean: f64 = lines[1].split(',').nth(col).unwrap().parse().unwrap();
    assert!((d_mean - 200.0).abs() < 0.05, "{d_mean}");
    for name in [
        "ring_uncorrected.ply",
        "ring_corrected.ply",
        "ring_radius_map.exr",
        "ring_radius_map.png",
        "report.html",
    ] {
        assert!(out.join(name).is_file(), "{name}");
    }

    // The same frames as encoder counts, 4 pulses per mm: the same table.
    let counts = tmp.path().join("counts.csv");
    std::fs::write(&counts, "frame,counts\nf0.png,0\nf1.png,200\nf2.png,400\n").unwrap();
    let by_counts = tmp.path().join("by_counts");
    let (counts_text, by_counts_text) = (p(&counts), p(&by_counts));
    let mut count_args = args.to_vec();
    count_args[3] = "--counts";
    count_args[4] = &counts_text;
    count_args[10] = &by_counts_text;
    count_args.extend(["--pulses-per-unit", "4"]);
    let run = pipe(&count_args);
    assert_eq!(
        run.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert_eq!(
        std::fs::read_to_string(by_counts.join("ring_frames.csv")).unwrap(),
        table
    );
    // Counts that go back: exit 2 naming the file, line and column.
    std::fs::write(&counts, "frame,counts\nf0.png,10\nf1.png,5\n").unwrap();
    let run = pipe(&count_args);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("counts.csv:3") && stderr.contains("must not decrease"),
        "{stderr}"
    );

    // An image of the records without a row in the frames table: exit 2 naming the line.
    std::fs::write(&frames, "frame,distance\nf0.png,0\n").unwrap();
    let run = pipe(&args);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("rings.csv:362") && stderr.contains("f1.png"),
        "{stderr}"
    );
}
