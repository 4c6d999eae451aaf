//! End-to-end tests of `ring`, `pose`, `predict` and `simulate`.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

#[path = "../../../../crates/cli/tests/support/tool_checks.rs"]
mod tool_checks;

use std::process::Command;

fn tool() -> Command {
    Command::new(env!("CARGO_BIN_EXE_laserprof-pipe"))
}

fn json(out: &std::process::Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn seed_example_simulated_then_estimated() {
    let dir = tempfile::tempdir().unwrap();
    let out = tool()
        .args(["simulate", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for model in ["seed", "raycast"] {
        let d = dir.path().join(model);
        let s = tool()
            .args(["simulate", "--model", model, "--points", "30", "--out"])
            .arg(&d)
            .status()
            .unwrap();
        assert!(s.success());
        let v = json(
            &tool()
                .args(["pose", "--pq", "821.8932mm", "--front"])
                .arg(d.join("front.csv"))
                .arg("--rear")
                .arg(d.join("rear.csv"))
                .output()
                .unwrap(),
        );
        let close = |k: &str, x: f64| (v[k].as_f64().unwrap() - x).abs() < 5e-7;
        assert!(
            close("theta_h_deg", 4.417932) && close("theta_v_deg", 2.654125),
            "{v}"
        );
        assert!((v["front_offset"]["z"].as_f64().unwrap() - 3.0).abs() < 1e-9);
        assert!((v["rear_offset"]["y"].as_f64().unwrap() - 2.0).abs() < 1e-9);
    }
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("truth.json")).unwrap())
            .unwrap();
    assert!((truth["h_front"].as_f64().unwrap() + 4.373214).abs() < 5e-7);
    let ring = json(
        &tool()
            .args(["ring", "--format", "json"])
            .arg(dir.path().join("rear.csv"))
            .output()
            .unwrap(),
    );
    assert!((ring["centroid_y"].as_f64().unwrap() + 2.0).abs() < 1e-9);
    assert!((ring["d_min"].as_f64().unwrap() - 12.0).abs() < 1e-3);
    // The dissertation's rear ring is an exact ellipse: the direct fit returns A and B.
    let e = &ring["ellipse_fit"];
    assert!(
        (e["major_semi_axis"].as_f64().unwrap() - 6.024305).abs() < 5e-7,
        "{ring}"
    );
    assert!((e["minor_semi_axis"].as_f64().unwrap() - 6.0).abs() < 1e-9);
    assert!((e["centre"]["y"].as_f64().unwrap() + 2.0).abs() < 1e-9);
}

#[test]
fn predict_reports_the_chapter_3_vectors() {
    let v = json(
        &tool()
            .args(["predict", "--theta-h-deg", "20", "--format", "json"])
            .output()
            .unwrap(),
    );
    let close = |k: &str, x: f64, tol: f64| (v[k].as_f64().unwrap() - x).abs() < tol;
    assert!(close("erroneous_ovality_pct", 3.109120, 5e-7), "{v}");
    assert!(close("liner_thickness", 0.273761, 5e-7));
    assert!(close("liner_over_design_pct", 9.505, 5e-4));
    assert!(close("liner_thickness_seed_eq_3_32", 0.228261, 5e-7));
    let v = json(
        &tool()
            .args([
                "predict", "--bump", "1", "--length", "32.358in", "--format", "json",
            ])
            .output()
            .unwrap(),
    );
    assert!((v["theta_v_deg"].as_f64().unwrap() - 1.770966).abs() < 5e-7);
    assert!((v["erroneous_ovality_pct"].as_f64().unwrap() - 0.023888).abs() < 5e-7);
    let v = json(
        &tool()
            .args([
                "predict",
                "--theta-h-deg",
                "4.418",
                "--theta-v-deg",
                "2.654",
                "--format",
                "json",
            ])
            .output()
            .unwrap(),
    );
    assert!((v["distance_error"].as_f64().unwrap() - 0.540603).abs() < 5e-7);
    let bad = tool()
        .args(["predict", "--bump", "40in", "--length", "32in"])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("bump height"));
}

#[test]
fn bad_rings_and_zero_pq_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let zero = dir.path().join("zero.csv");
    std::fs::write(&zero, "angle_deg,radius\n0,0\n120,0\n240,0\n").unwrap();
    let two = dir.path().join("two.csv");
    std::fs::write(&two, "angle_deg,radius\n0,6\n120,6\n240,0\n").unwrap();
    let nan = dir.path().join("nan.csv");
    std::fs::write(&nan, "angle_deg,radius\n0,6\n120,abc\n").unwrap();
    // A negative radius is not "no measurement": the ring is refused, naming its line.
    let negative = dir.path().join("negative.csv");
    std::fs::write(&negative, "angle_deg,radius\n0,6\n90,6\n180,-6\n270,6\n").unwrap();
    for (file, needle) in [
        (&zero, "0 valid point"),
        (&two, "2 valid point"),
        (&nan, "nan.csv:3: column 2 'radius': 'abc' is not a number"),
        (
            &negative,
            "negative.csv:4: column 2 'radius': radius -6 is negative",
        ),
    ] {
        let out = tool().arg("ring").arg(file).output().unwrap();
        assert_eq!(out.status.code(), Some(2));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{err}");
    }
    let s = tool()
        .args(["simulate", "--out"])
        .arg(dir.path())
        .status()
        .unwrap();
    assert!(s.success());
    let out = tool()
        .args(["pose", "--pq", "0", "--front"])
        .arg(dir.path().join("front.csv"))
        .arg("--rear")
        .arg(dir.path().join("rear.csv"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("|PQ|"));
}

#[test]
fn whole_scan_mode_writes_the_simulation_as_json() {
    use laserprof_sim::pipe::{Bump, PipeShape, ScanSimulation, ScanSpec, SimNoise};
    let dir = tempfile::tempdir().unwrap();
    let spec = ScanSpec {
        pipe: PipeShape::round(6.0),
        pq: 32.358,
        stops: 5,
        stop_spacing: 2.0,
        start_x: 0.0,
        angular_stops: 24,
        axis_height: 1.0,
        lateral_offset: 0.0,
        meander_amplitude_rad: 0.1,
        meander_period_stops: 5.0,
        roll_amplitude_rad: 0.0,
        bumps: vec![Bump {
            x: 8.0,
            height: 1.0,
            length: 4.0,
        }],
        encoder_pulses_per_length: 179.049311,
        noise: SimNoise::default(),
    };
    let spec_path = dir.path().join("spec.json");
    // Writes `text` as the spec file and simulates it.
    let simulate = |text: &str| {
        std::fs::write(&spec_path, text).unwrap();
        tool()
            .args(["simulate", "--scan"])
            .arg(&spec_path)
            .arg("--out")
            .arg(dir.path())
            .output()
            .unwrap()
    };
    let out = simulate(&serde_json::to_string(&spec).unwrap());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let scan: ScanSimulation =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("scan.json")).unwrap())
            .unwrap();
    assert_eq!(scan.stops.len(), 5);
    assert_eq!(scan.spec, spec);
    assert!(
        scan.stops
            .iter()
            .all(|s| s.rear.len() == 24 && s.front.len() == 24)
    );
    // A spec asking for more than any scan (here 99,999,999 stops) is refused before anything
    // is allocated, naming the file and the limit.
    let huge = ScanSpec {
        stops: 99_999_999,
        ..spec.clone()
    };
    let out = simulate(&serde_json::to_string(&huge).unwrap());
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("spec.json: 99999999 stops x 24 angular stops") && err.contains("at most"),
        "{err}"
    );
    // A spec that is not JSON is a clear error.
    let out = simulate("{");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a ScanSpec"));
}

#[test]
fn top_level_help_says_what_the_tool_is_for_with_examples() {
    tool_checks::assert_help_is_for_users(env!("CARGO_BIN_EXE_laserprof-pipe"), "laserprof-pipe");
}
