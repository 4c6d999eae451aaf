//! End-to-end runs of `laserprof-accel`.

#![allow(clippy::unwrap_used)] // test helpers: a failure is the test's verdict

#[path = "../../../crates/cli/tests/support/tool_checks.rs"]
mod tool_checks;

use std::path::Path;
use std::process::{Command, Output};

fn tool(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_laserprof-accel"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

fn ok(args: &[&str], dir: &Path) -> String {
    let out = tool(args, dir);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// Runs and expects exit code 2 with `needle` in the error message.
fn fails(args: &[&str], dir: &Path, needle: &str) {
    let out = tool(args, dir);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(
        err.contains(needle),
        "{args:?}: expected '{needle}' in: {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn simulate_calibrate_angles_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(
        &[
            "simulate",
            "--poses",
            "30",
            "--seed",
            "7",
            "--out",
            "poses.csv",
            "--truth",
            "truth.json",
        ],
        d,
    );
    let report = ok(&["calibrate", "poses.csv", "--out", "accel.json"], d);
    assert!(report.contains("lowest AIC: imu-tk-9"), "{report}");
    // The 12-parameter model's file loads and applies too (its gauge singular values are zero).
    ok(
        &[
            "calibrate",
            "poses.csv",
            "--model",
            "12",
            "--out",
            "affine.json",
        ],
        d,
    );
    let cal: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("accel.json")).unwrap()).unwrap();
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("truth.json")).unwrap()).unwrap();
    assert_eq!(cal["format"], "laserprof/accel-calibration");
    assert_eq!(cal["version"], 1);
    assert_eq!(cal["model"], "imu-tk-9");
    assert_eq!(cal["poses"].as_array().unwrap().len(), 30);
    for axis in 0..3 {
        let b = cal["parameters"][axis]["value"].as_f64().unwrap();
        let se = cal["parameters"][axis]["se"].as_f64().unwrap();
        let t = truth["bias_v"][axis].as_f64().unwrap();
        assert!(
            (b - t).abs() < 4.0 * se,
            "bias {axis}: {b} vs {t} (SE {se})"
        );
    }
    // Readings at known attitudes of the same sensor (same seed): angles within 0.1 deg per sample.
    ok(
        &[
            "simulate",
            "--attitude",
            "10,-5",
            "--attitude",
            "-40,25",
            "--seed",
            "7",
            "--samples-per-pose",
            "20",
            "--out",
            "att.csv",
        ],
        d,
    );
    let affine = ok(&["angles", "--cal", "affine.json", "att.csv"], d);
    assert_eq!(affine.lines().count(), 41);
    let csv = ok(&["angles", "--cal", "accel.json", "att.csv"], d);
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("t,pitch_deg,roll_deg,u_pitch_deg,u_roll_deg")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 40);
    for (i, r) in rows.iter().enumerate() {
        let (p, q) = if i < 20 { (10.0, -5.0) } else { (-40.0, 25.0) };
        assert!((r[1] - p).abs() < 0.3 && (r[2] - q).abs() < 0.3, "{r:?}");
        // 1 mg noise -> about 0.06 deg standard uncertainty per sample.
        assert!(r[3] > 0.04 && r[3] < 0.1, "{r:?}");
    }
}

#[test]
fn continuous_log_reports_the_thresholds() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(
        &[
            "simulate", "--poses", "15", "--log", "--seed", "3", "--out", "log.csv",
        ],
        d,
    );
    let report = ok(&["calibrate", "log.csv", "--out", "cal.json"], d);
    assert!(
        report.contains("thresholds tried") && report.contains("<- chosen"),
        "{report}"
    );
    assert!(report.contains("from 15 poses"), "{report}");
}

#[test]
fn six_position_and_alignment() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(
        &[
            "simulate",
            "--six-position",
            "--seed",
            "2",
            "--out",
            "six.csv",
        ],
        d,
    );
    let report = ok(
        &[
            "calibrate",
            "six.csv",
            "--model",
            "six-position",
            "--out",
            "six.json",
        ],
        d,
    );
    assert!(report.contains("six-position"), "{report}");
    ok(
        &[
            "simulate",
            "--attitude",
            "0,0",
            "--sensor",
            "ideal",
            "--mount-deg",
            "1,-2,3",
            "--samples-per-pose",
            "5000",
            "--seed",
            "3",
            "--out",
            "level.csv",
        ],
        d,
    );
    ok(
        &[
            "simulate",
            "--attitude",
            "30,0",
            "--sensor",
            "ideal",
            "--mount-deg",
            "1,-2,3",
            "--samples-per-pose",
            "5000",
            "--seed",
            "4",
            "--out",
            "pitched.csv",
        ],
        d,
    );
    let text = ok(
        &[
            "align",
            "--level",
            "level.csv",
            "--reference",
            "pitched.csv",
            "--tilt-deg",
            "30",
            "--axis",
            "y",
            "--vmin",
            "0.99",
            "--vmax",
            "2.31",
            "--out",
            "align.json",
        ],
        d,
    );
    assert!(text.contains("Wahba"), "{text}");
    let a: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("align.json")).unwrap()).unwrap();
    assert_eq!(a["format"], "laserprof/accel-alignment");
    assert!(
        (a["mount_yaw_deg"].as_f64().unwrap() - 3.0).abs() < 0.02,
        "{a}"
    );
    assert!(
        (a["mount_pitch_deg"].as_f64().unwrap() + 2.0).abs() < 0.02,
        "{a}"
    );
    // The level reading alone: yaw unobservable.
    ok(
        &[
            "align",
            "--level",
            "level.csv",
            "--vmin",
            "0.99",
            "--vmax",
            "2.31",
            "--out",
            "level.json",
        ],
        d,
    );
    let l: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("level.json")).unwrap()).unwrap();
    assert!(l["mount_yaw_deg"].is_null());
    // Angles of the level readings through the alignment: 0 deg.
    let csv = ok(
        &[
            "angles",
            "--align",
            "align.json",
            "--noise-sd",
            "0.00066",
            "level.csv",
        ],
        d,
    );
    for line in csv.lines().skip(1).take(50) {
        let r: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        assert!(r[1].abs() < 0.3 && r[2].abs() < 0.3, "{line}");
    }
}

#[test]
fn the_seed_matrix_gives_its_defect_and_its_angles() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let m = "0.9922,-0.1233,-0.0182;0.1232,0.9924,-5.5546e-3;0.0191,3.0409e-3,1.0225";
    let text = ok(&["align", "--matrix", m, "--out", "seed.json"], d);
    assert!(text.contains("column norms 1.0000 1.0000 1.0227"), "{text}");
    // A level reading in the dissertation's convention, solved from Eq. 6.4 (v M = (0,0,-1)).
    std::fs::write(
        d.join("level.csv"),
        "t,vx,vy,vz\n0,0.01816754,0.00525289,-0.97764320\n1,0.01816754,0.00525289,-0.97764320\n",
    )
    .unwrap();
    let csv = ok(
        &[
            "angles",
            "--align",
            "seed.json",
            "--form",
            "seed",
            "level.csv",
        ],
        d,
    );
    let row: Vec<f64> = csv
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    assert!(
        (row[1] - 90.0).abs() < 1e-3 && (row[2] - 90.0).abs() < 1e-3,
        "{csv}"
    );
    let csv = ok(&["angles", "--align", "seed.json", "level.csv"], d);
    let row: Vec<f64> = csv
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    assert!(row[1].abs() < 1e-3 && row[2].abs() < 1e-3, "{csv}");
}

#[test]
fn bad_input_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("nan.csv"), "t,vx,vy,vz\n0,1,2,3\n1,1,NaN,3\n").unwrap();
    fails(
        &["angles", "nan.csv"],
        d,
        ":3: column 3 'vy': 'NaN' is not a finite number",
    );
    std::fs::write(d.join("missing.csv"), "t,vx,vy,vz\n0,1,,3\n").unwrap();
    fails(
        &["angles", "missing.csv"],
        d,
        ":2: column 3 'vy': empty cell; expected a number",
    );
    std::fs::write(d.join("counts.csv"), "t,vx,vy,vz\n0,9541,9550,10200\n").unwrap();
    fails(&["angles", "counts.csv"], d, "--unit counts");
    let constant: String = std::iter::once("t,vx,vy,vz\n".to_string())
        .chain((0..500).map(|i| format!("{i},1.65,1.65,2.31\n")))
        .collect();
    std::fs::write(d.join("constant.csv"), constant).unwrap();
    fails(
        &["calibrate", "constant.csv", "--out", "c.json"],
        d,
        "constant",
    );
    fails(
        &["align", "--matrix", "1,2,3;2,4,6;0,0,1", "--out", "a.json"],
        d,
        "singular",
    );
    fails(
        &["align", "--matrix", "1,0,0;0,1,0", "--out", "a.json"],
        d,
        "3 rows",
    );
    // Poses all within about 20 deg of level.
    ok(
        &[
            "simulate",
            "--poses",
            "20",
            "--max-tilt-deg",
            "10",
            "--out",
            "narrow.csv",
        ],
        d,
    );
    fails(
        &["calibrate", "narrow.csv", "--out", "n.json"],
        d,
        "directions",
    );
    std::fs::write(
        d.join("notcal.json"),
        "{\"format\": \"something-else\", \"version\": 1}",
    )
    .unwrap();
    fails(
        &["angles", "--cal", "notcal.json", "nan.csv"],
        d,
        "expected 'laserprof/accel-calibration'",
    );
    assert!(!d.join("c.json").exists() && !d.join("a.json").exists() && !d.join("n.json").exists());
}

#[test]
fn out_of_range_numbers_exit_2_with_the_range() {
    let dir = tempfile::tempdir().unwrap();
    for (args, range) in [
        (&["simulate", "--poses", "0"][..], "1..=100000"),
        (&["simulate", "--bits", "33"], "0..=32"),
        (&["simulate", "--rate", "NaN"], "> 0"),
        (&["simulate", "--noise-mg", "NaN"], ">= 0"),
        (&["simulate", "--max-tilt-deg", "400"], "0 to 180"),
        (&["calibrate", "--window", "0"], "1..=1000000"),
        (&["calibrate", "--tilt-deg", "inf"], "-180 to 180"),
        (&["angles", "--noise-sd", "0"], "> 0"),
    ] {
        fails(args, dir.path(), range);
    }
}

#[test]
fn contradictory_flags_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let m = "1,0,0;0,1,0;0,0,1";
    for args in [
        &[
            "align",
            "--matrix",
            m,
            "--level",
            "level.csv",
            "--out",
            "a.json",
        ][..],
        &[
            "align",
            "--matrix",
            m,
            "--tilt-deg",
            "30",
            "--out",
            "a.json",
        ],
        &[
            "simulate",
            "--six-position",
            "--poses",
            "6",
            "--out",
            "s.csv",
        ],
        &[
            "simulate",
            "--attitude",
            "10,5",
            "--max-tilt-deg",
            "20",
            "--out",
            "s.csv",
        ],
    ] {
        fails(args, dir.path(), "cannot be used with");
    }
    // --move-s without --log: clap names the missing flag.
    let out = tool(&["simulate", "--move-s", "2", "--out", "s.csv"], dir.path());
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--log"));
    assert!(std::fs::read_dir(dir.path()).unwrap().next().is_none());
}

#[test]
fn top_level_help_says_what_the_tool_is_for_with_examples() {
    tool_checks::assert_help_is_for_users(env!("CARGO_BIN_EXE_laserprof-accel"), "laserprof-accel");
}
