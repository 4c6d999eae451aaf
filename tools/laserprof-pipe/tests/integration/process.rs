//! End-to-end tests of `laserprof-pipe process` on a small simulated scan: a raw data file and
//! laser images generated through laserprof-sim, head models calibrated through the same peak
//! detector, and bad input (missing and corrupt images, unknown head letters, stops out of
//! order, a zero |PQ|, an all-zero ring).

// Test helpers may panic on failure: that is how a test reports it.
#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::process::Command;

use laserprof_pipe::output::ply::read_ascii_cloud;

use crate::scan_gen;
use scan_gen::{GenSpec, TACTILE_ZERO_IN, copy_with_two_bad_images, generate};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_laserprof-pipe"))
}

fn run(args: &[&str]) -> (i32, String, String) {
    let out = bin().args(args).output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn read_csv(path: &Path) -> Vec<std::collections::HashMap<String, String>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let headers = r.headers().unwrap().clone();
    r.records()
        .map(|row| {
            let row = row.unwrap();
            headers
                .iter()
                .map(String::from)
                .zip(row.iter().map(String::from))
                .collect()
        })
        .collect()
}

#[test]
fn a_simulated_scan_goes_from_images_to_a_report() {
    let dir = tempfile::tempdir().unwrap();
    let n = 16;
    let g = generate(
        &dir.path().join("scan"),
        &GenSpec {
            stops: 3,
            angular_stops: n,
            threads: 2,
            meander_deg: 6.0,
        },
    )
    .unwrap();
    let out = dir.path().join("out");
    let tz = format!("{TACTILE_ZERO_IN}in");
    let pq = format!("{}in", g.pq);
    let base = |out: &Path, images: &Path| -> Vec<String> {
        [
            "process",
            "--raw",
            s(&g.raw),
            "--images",
            s(images),
            "--front",
            s(&g.front_model),
            "--rear",
            s(&g.rear_model),
            "--pq",
            &pq,
            "--tactile-zero-front",
            &tz,
            "--tactile-zero-rear",
            &tz,
            "--quiet",
            "--out",
            s(out),
        ]
        .iter()
        .map(|a| a.to_string())
        .collect()
    };
    // Three bump scans for the measured-versus-predicted plot.
    let bumps = dir.path().join("bumps.csv");
    std::fs::write(
        &bumps,
        "bump_in,measured_pct,uncertainty_pct\n0,0.340,0.017\n0.5,0.346,0.017\n1.25,0.378,0.017\n",
    )
    .unwrap();
    let mut args = base(&out, &g.images);
    args.extend(["--bumps".to_string(), s(&bumps).to_string()]);
    let (code, stdout, stderr) = run(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let bump_svg = std::fs::read_to_string(out.join("bump_ovality.svg")).unwrap();
    assert!(bump_svg.contains("predicted (Eq. 7.2)") && bump_svg.contains("measured"));
    assert!(
        stdout.contains("front images: 48 expected, 0 missing"),
        "{stdout}"
    );

    // The ring table: both sources, every ring, poses close to the simulated truth.
    let rings = read_csv(&out.join("rings.csv"));
    assert_eq!(rings.len(), 2 * 3 * 2);
    for row in &rings {
        assert_eq!(row["status"], "ok", "{row:?}");
        let stop: usize = row["stop"].parse().unwrap();
        let truth = &g.truth.stops[stop - 1];
        let theta_h: f64 = row["theta_h_deg"].parse().unwrap();
        let theta_v: f64 = row["theta_v_deg"].parse().unwrap();
        // 16 points per ring and a cubic head model fitted to 12 jig images: a few
        // hundredths of a degree.
        assert!(
            (theta_h - truth.theta_h.to_degrees()).abs() < 0.05,
            "{row:?} vs {}",
            truth.theta_h.to_degrees()
        );
        assert!(
            (theta_v - truth.theta_v.to_degrees()).abs() < 0.05,
            "{row:?}"
        );
        let q: f64 = row["ovality_pct"].parse().unwrap();
        assert!((q - 0.34).abs() < 0.05, "corrected ovality {q} {row:?}");
        let u: f64 = row["ovality_uncertainty_pct"].parse().unwrap();
        assert!(u > 0.01 && u < 0.03, "{u}");
        // The 1-D head models read one row; the tactile probe none.
        let rows_used = if row["source"] == "laser" { "1" } else { "" };
        assert_eq!(row["rows_used"], rows_used, "{row:?}");
    }
    // The point clouds hold every point, the radius map one pixel per point.
    for name in [
        "laser_uncorrected.ply",
        "laser_corrected.ply",
        "tactile_corrected.ply",
    ] {
        let path = out.join(name);
        let text = std::fs::read_to_string(&path).unwrap();
        let cloud = read_ascii_cloud(&text, &path).unwrap();
        assert_eq!(cloud.vertices.len(), 3 * 2 * n, "{name}");
    }
    let png = image::open(out.join("laser_radius_map.png")).unwrap();
    assert_eq!((png.width(), png.height()), ((2 * n as u32 + 2) * 3, 3 * 3));
    let exr = std::fs::read(out.join("laser_radius_map.exr")).unwrap();
    assert_eq!(&exr[..4], &[0x76, 0x2f, 0x31, 0x01]); // the OpenEXR magic number
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("<svg") && html.contains("data:image/png;base64,"));
    let points = read_csv(&out.join("scan_points.csv"));
    assert_eq!(points.len(), 2 * 3 * 2 * n);

    // Rows a 1-D head model was not calibrated on: exit 2 before any image is read, saying why.
    let mut args = base(&dir.path().join("out_rows"), &g.images);
    args.extend(["--rows".to_string(), "300-400".to_string()]);
    let (code, stdout, stderr) = run(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, 2, "{stdout}\n{stderr}");
    assert!(
        stderr.contains(
            "the front model is 1-D (poly:3), valid on row 384 only; --rows 300-400 asks for \
             others: use a pinhole model for several rows"
        ),
        "{stderr}"
    );

    // A missing image and a corrupt one: flagged, repaired from the ring, exit 1.
    let images = dir.path().join("images_bad");
    copy_with_two_bad_images(&g.images, &images).unwrap();
    let out_bad = dir.path().join("out_bad");
    let args = base(&out_bad, &images);
    let (code, stdout, stderr) = run(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, 1, "{stdout}\n{stderr}");
    assert!(
        stdout.contains("front images: 48 expected, 1 missing, 0 unreadable"),
        "{stdout}"
    );
    assert!(
        stdout.contains("rear images: 48 expected, 0 missing, 1 unreadable"),
        "{stdout}"
    );
    assert!(
        stdout.contains("laser repair: 2 flagged (2 missing"),
        "{stdout}"
    );
    assert!(
        stderr.contains("2FL5.png") && stderr.contains("3RL9.png"),
        "{stderr}"
    );
    let points = read_csv(&out_bad.join("scan_points.csv"));
    let flagged: Vec<_> = points
        .iter()
        .filter(|p| p["source"] == "laser" && p["defect"] == "missing")
        .map(|p| {
            (
                p["stop"].as_str(),
                p["head"].as_str(),
                p["angular_stop"].as_str(),
                p["status"].as_str(),
            )
        })
        .collect();
    assert_eq!(
        flagged,
        [
            ("2", "F", "5", "repaired_ring"),
            ("3", "R", "9", "repaired_ring")
        ]
    );
}

/// A tactile-only raw file of `stops` stops and 12 angular stops: a 6 in pipe seen from heads
/// 0.2 in above its axis.
fn tactile_raw(stops: u32) -> String {
    let mut t = String::from(
        "C:\\scan.csv\n10/26/2006,08:28:,PM\nImage file type:,PNG\n\
         Stop #,Front/Rear,Angular Stop,Distance Traveled,Roll Angle,Pitch Angle,Tactile Probe Measurement\n",
    );
    for stop in 1..=stops {
        for k in 0..12 {
            let a = f64::from(k) * std::f64::consts::TAU / 12.0;
            let b = -a.sin() * 0.2;
            let r = b + (b * b - (0.04 - 36.0)).sqrt();
            for head in ["F", "R"] {
                t.push_str(&format!(
                    "{stop},{head},{k},5.0E-01,0.0E+00,0.0E+00,{:E}\n",
                    r - 5.0
                ));
            }
        }
    }
    t
}

/// Runs `process` on a tactile-only raw file (probes zeroed at 5 in) with `extra` arguments.
fn process_tactile(raw: &Path, out: &Path, pq: &str, extra: &[&str]) -> (i32, String, String) {
    let mut args = vec![
        "process",
        "--raw",
        s(raw),
        "--pq",
        pq,
        "--tactile-zero-front",
        "5in",
        "--tactile-zero-rear",
        "5in",
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    run(&args)
}

#[test]
fn bad_raw_files_give_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("raw.csv");
    let out = dir.path().join("out");
    let go = |text: &str, pq: &str| {
        std::fs::write(&raw, text).unwrap();
        process_tactile(&raw, &out, pq, &[])
    };
    let good = tactile_raw(3);
    let (code, stdout, stderr) = go(&good, "32.358in");
    assert_eq!(code, 0, "{stdout}{stderr}");
    // A round pipe: the 12-point rings give next to no ovality.
    let mean: f64 = stdout
        .lines()
        .find_map(|l| l.strip_prefix("tactile mean ovality: "))
        .and_then(|l| l.split(' ').next())
        .and_then(|q| q.parse().ok())
        .unwrap();
    assert!(mean.abs() < 0.001, "{stdout}");

    // An unknown head letter: exit 2, naming the file, the line and the column.
    let bad = good.replacen("2,R,3,", "2,Q,3,", 1);
    let (code, _, stderr) = go(&bad, "32.358in");
    assert_eq!(code, 2);
    let line = good.lines().position(|l| l.starts_with("2,R,3,")).unwrap() + 1;
    assert!(
        stderr.contains(&format!("raw.csv:{line}")) && stderr.contains("Front/Rear"),
        "{stderr}"
    );

    // Stops out of order.
    let mut swapped = tactile_raw(3);
    swapped.push_str("1,F,0,5.0E-01,0.0E+00,0.0E+00,1.0E+00\n");
    let (code, _, stderr) = go(&swapped, "32.358in");
    assert_eq!(code, 2);
    assert!(stderr.contains("out of order"), "{stderr}");

    // A |PQ| of zero.
    let (code, _, stderr) = go(&good, "0in");
    assert_eq!(code, 2);
    assert!(stderr.contains("|PQ|"), "{stderr}");

    // An all-zero ring (the rear probe logged nothing at stop 2) and a missing record: the ring
    // is rejected, its stop has no pose, everything else is processed; exit 1.
    let zeroed: String = good
        .lines()
        .map(|l| {
            if l.starts_with("2,R,") {
                let mut cells: Vec<&str> = l.split(',').collect();
                cells[6] = "0";
                cells.join(",")
            } else {
                l.to_string()
            }
        })
        .filter(|l| !l.starts_with("3,F,4,"))
        .collect::<Vec<_>>()
        .join("\n");
    let (code, stdout, stderr) = go(&zeroed, "32.358in");
    assert_eq!(code, 1, "{stdout}{stderr}");
    assert!(stdout.contains("records (missing): 71 (1)"), "{stdout}");
    assert!(stdout.contains("1 missing, 12 zero"), "{stdout}");
    assert!(stdout.contains("1 rings rejected"), "{stdout}");
    assert!(
        stdout.contains("tactile stops without a pose: 1"),
        "{stdout}"
    );
    let rings = read_csv(&out.join("rings.csv"));
    assert_eq!(rings.len(), 6);
    let rear2 = rings
        .iter()
        .find(|r| r["stop"] == "2" && r["head"] == "R")
        .unwrap();
    assert!(rear2["status"].contains("rejected"), "{rear2:?}");
    assert_eq!(rings.iter().filter(|r| r["status"] == "ok").count(), 4);
}

/// Writes a calibration file for a simulated sensor with datasheet-size errors (30 random
/// static poses of 200 samples) and returns the sensor.
fn calibrated_sensor(path: &Path) -> laserprof_sim::accel::AccelSensor {
    use laserprof_accel::{
        CalibrationFile, CalibrationModel, Normalisation, ReadingSetup, ReadingUnit, Sample,
        average_window, calibrate_multi_position,
    };
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let sensor = laserprof_sim::accel::AccelSensor::random(1e-3, &mut rng);
    let dirs = laserprof_sim::accel::random_directions(30, &mut rng);
    let sim = laserprof_sim::accel::static_set(&sensor, &dirs, 200, 100.0, 4).unwrap();
    let norm = Normalisation::default();
    let poses: Vec<_> = sim
        .chunks(200)
        .map(|c| {
            let samples: Vec<Sample> = c
                .iter()
                .map(|s| Sample {
                    t: s.t,
                    v: nalgebra::Vector3::from(s.v),
                    pose: None,
                    line: 0,
                })
                .collect();
            average_window(&samples, "pose", &norm).unwrap()
        })
        .collect();
    let cal = calibrate_multi_position(&poses, CalibrationModel::Triangular9).unwrap();
    let setup = ReadingSetup {
        unit: ReadingUnit::Volts,
        normalisation: norm,
    };
    let file = CalibrationFile::new("test", setup, cal);
    std::fs::write(path, file.to_json().unwrap()).unwrap();
    sensor
}

#[test]
fn pitch_and_roll_come_from_the_calibrated_accelerometer() {
    use rand::SeedableRng;
    let dir = tempfile::tempdir().unwrap();
    let (raw, cal, readings) = (
        dir.path().join("raw.csv"),
        dir.path().join("accel.json"),
        dir.path().join("accel_readings.csv"),
    );
    let out = dir.path().join("out");
    // The raw file logs zero roll and pitch; the accelerometer knows better.
    std::fs::write(&raw, tactile_raw(3)).unwrap();
    let sensor = calibrated_sensor(&cal);
    // (pitch nose up, roll CCW seen from behind) in degrees, this crate's convention.
    let truth = [(2.0, 5.0), (-3.0, 10.0), (1.0, -20.0)];
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let mut csv = String::from("stop,vx,vy,vz\n");
    for (i, &(p, r)) in truth.iter().enumerate() {
        let up = laserprof_pipe::Attitude {
            pitch: f64::to_radians(p),
            roll: f64::to_radians(r),
        }
        .up_in_robot();
        // laserprof-accel's frame: x forward, y left, z up.
        let g = nalgebra::Vector3::new(up.x, -up.z, up.y);
        for _ in 0..20 {
            let v = sensor.read(&g, &mut rng);
            csv.push_str(&format!("{},{},{},{}\n", i + 1, v[0], v[1], v[2]));
        }
    }
    let go = |readings_text: &str, cal: &Path| {
        std::fs::write(&readings, readings_text).unwrap();
        process_tactile(
            &raw,
            &out,
            "32.358in",
            &["--accel", s(cal), "--accel-readings", s(&readings)],
        )
    };
    let (code, stdout, stderr) = go(&csv, &cal);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert!(
        stdout.contains("pitch and roll from: accelerometer"),
        "{stdout}"
    );
    let rings = read_csv(&out.join("rings.csv"));
    assert_eq!(rings.len(), 6);
    for row in &rings {
        let (p, r) = truth[row["stop"].parse::<usize>().unwrap() - 1];
        let num = |k: &str| row[k].parse::<f64>().unwrap();
        // Heads on the pipe's axis line (no yaw, no pitch relative to the pipe): the chain's
        // roll is the robot's and the pipe's pitch the robot's. 0.1 deg: the calibrated tilt
        // of laserprof-accel's study is within 0.05 deg RMS; a sign or frame slip is degrees.
        assert!((num("roll_deg") - r).abs() < 0.1, "{row:?}");
        assert!((num("pipe_pitch_deg") - p).abs() < 0.1, "{row:?}");
        assert!(
            num("u_roll_deg") > 0.0 && num("u_roll_deg") < 0.05,
            "{row:?}"
        );
        assert!(
            num("u_pitch_deg") > 0.0 && num("u_pitch_deg") < 0.05,
            "{row:?}"
        );
    }

    // A reading of a stop the raw file does not have: exit 2 naming the line.
    let (code, _, stderr) = go(&format!("{csv}7,1.6,1.6,2.3\n"), &cal);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("accel_readings.csv:62") && stderr.contains("stop 7"),
        "{stderr}"
    );
    // A stop without readings.
    let no_stop_2: String = csv
        .lines()
        .filter(|l| !l.starts_with("2,"))
        .map(|l| format!("{l}\n"))
        .collect();
    let (code, _, stderr) = go(&no_stop_2, &cal);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("stop 2: no accelerometer readings"),
        "{stderr}"
    );
    // A JSON file that is not a calibration.
    std::fs::write(
        dir.path().join("not_cal.json"),
        r#"{"format":"laserprof/jig-model","version":1}"#,
    )
    .unwrap();
    let (code, _, stderr) = go(&csv, &dir.path().join("not_cal.json"));
    assert_eq!(code, 2);
    assert!(stderr.contains("laserprof/accel-calibration"), "{stderr}");
    // --accel-readings without --accel is a usage error.
    let (code, _, _) = run(&[
        "process",
        "--raw",
        s(&raw),
        "--pq",
        "1in",
        "--out",
        s(&out),
        "--accel-readings",
        s(&readings),
    ]);
    assert_eq!(code, 2);
}

#[test]
fn bump_scans_become_the_bump_plot_table() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("raw.csv");
    std::fs::write(&raw, tactile_raw(2)).unwrap();
    let process = |out: &Path, extra: &[&str]| {
        let (code, stdout, stderr) = process_tactile(&raw, out, "32.358in", extra);
        assert_eq!(code, 0, "{stdout}{stderr}");
    };
    let (run_a, run_b) = (dir.path().join("bump0"), dir.path().join("bump1"));
    process(&run_a, &[]);
    process(&run_b, &["--angle-offset-deg", "7"]);
    let table = dir.path().join("bumps.csv");
    let (code, _, stderr) = run(&[
        "bumps",
        &format!("{}=0in", s(&run_a)),
        &format!("{}=12.7mm", s(&run_b)),
        "--source",
        "tactile",
        "-o",
        s(&table),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let points = read_csv(&table);
    assert_eq!(points.len(), 2);
    for (point, (run_dir, h)) in points.iter().zip([(&run_a, 0.0), (&run_b, 0.5)]) {
        // Recomputed here from the run's own ring table.
        let rings = read_csv(&run_dir.join("rings.csv"));
        let q: Vec<f64> = rings
            .iter()
            .map(|r| r["ovality_uncorrected_pct"].parse().unwrap())
            .collect();
        let u: Vec<f64> = rings
            .iter()
            .map(|r| r["ovality_uncertainty_pct"].parse().unwrap())
            .collect();
        let mean = q.iter().sum::<f64>() / q.len() as f64;
        let rms = (u.iter().map(|x| x * x).sum::<f64>() / u.len() as f64).sqrt();
        let num = |k: &str| point[k].parse::<f64>().unwrap();
        assert!((num("bump_in") - h).abs() < 1e-12, "{point:?}");
        assert!((num("measured_pct") - mean).abs() < 1e-9, "{point:?}");
        assert!(
            (num("uncertainty_pct") - rms).abs() < 1e-9 && rms > 0.0,
            "{point:?}"
        );
        assert_eq!(point["run"], s(run_dir));
    }
    // The table feeds the plot.
    let plotted = dir.path().join("plotted");
    process(&plotted, &["--bumps", s(&table)]);
    let svg = std::fs::read_to_string(plotted.join("bump_ovality.svg")).unwrap();
    assert!(svg.starts_with("<svg"), "{}", &svg[..svg.len().min(80)]);

    // A run without a height, a directory without a ring table, no laser rings: exit 2.
    for (arg, what) in [
        (s(&run_a).to_string(), "expected DIR=HEIGHT"),
        (format!("{}=1in", s(dir.path())), "rings.csv"),
    ] {
        let (code, _, stderr) = run(&["bumps", &arg, "--source", "tactile"]);
        assert_eq!(code, 2);
        assert!(stderr.contains(what), "{stderr}");
    }
    let (code, _, stderr) = run(&["bumps", &format!("{}=1in", s(&run_a))]);
    assert_eq!(code, 2);
    assert!(stderr.contains("no laser ring"), "{stderr}");
}

#[test]
fn outputs_are_all_written_or_none() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("raw.csv");
    std::fs::write(&raw, tactile_raw(3)).unwrap();
    let out = dir.path().join("out");
    // The second output's name is taken by a folder: staging it fails.
    std::fs::create_dir_all(out.join("scan_points.csv")).unwrap();
    let (code, stdout, stderr) = process_tactile(&raw, &out, "32.358in", &[]);
    assert_eq!(code, 2, "{stdout}{stderr}");
    assert!(stderr.contains("scan_points.csv"), "{stderr}");
    let names: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["scan_points.csv"], "no first output, no temporary");

    // With the name free, every output appears.
    std::fs::remove_dir(out.join("scan_points.csv")).unwrap();
    let (code, stdout, stderr) = process_tactile(&raw, &out, "32.358in", &[]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    for name in ["rings.csv", "scan_points.csv", "summary.json"] {
        assert!(out.join(name).is_file(), "{name}");
    }
}

#[test]
fn out_of_range_numbers_exit_2_with_the_range() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("raw.csv");
    std::fs::write(&raw, tactile_raw(1)).unwrap();
    let out = dir.path().join("out");
    for (flag, value, range) in [
        ("--stops-per-rev", "1000000000", "1..=100000"),
        ("--jobs", "100000", "0 (one per core) to 4096"),
        ("--robust-threshold", "-1", "> 0"),
        ("--angle-offset-deg", "NaN", "-360 to 360"),
    ] {
        let (code, _, stderr) = process_tactile(&raw, &out, "32.358in", &[flag, value]);
        assert_eq!(code, 2, "{flag} {value}");
        assert!(stderr.contains(range), "{flag} {value}: {stderr}");
    }
    let (code, _, stderr) = run(&["ring", "--directions", "1000000000", s(&raw)]);
    assert_eq!(code, 2);
    assert!(stderr.contains("1..=100000"), "{stderr}");
    // An absurd head-to-head distance is legal but warned about.
    let (_, _, stderr) = process_tactile(&raw, &out, "3mm", &[]);
    assert!(stderr.contains("warning: --pq 3mm"), "{stderr}");
}

#[test]
fn contradictory_flags_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("raw.csv");
    std::fs::write(&raw, tactile_raw(1)).unwrap();
    let out = dir.path().join("out");
    let (code, _, stderr) = process_tactile(&raw, &out, "32.358in", &["--no-tactile"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("cannot be used with"), "{stderr}");
    let (code, _, stderr) = process_tactile(&raw, &out, "32.358in", &["--robust-threshold", "3"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("--robust"), "{stderr}");
    assert!(!out.exists(), "a refused command creates nothing");
}
