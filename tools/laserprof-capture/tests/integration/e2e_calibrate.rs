//! End to end: a simulated jig session captured unattended, then calibrated and certified by
//! laserprof-jig exactly as `laserprof-jig calibrate --images DIR --distances
//! DIR/distances.csv --model auto --method gauss-fit --tolerance 0.002in` does.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Test helpers: a failed unwrap is a failed test.

use std::process::Command;
use std::time::Instant;

use laserprof_jig::jigset::{DistanceTable, list_images, match_images};
use laserprof_jig::{CalibrationInput, ModelSpec, calibrate, certify, detect_jig_peaks};
use laserprof_peak::{DetectorOptions, Method, PeakOptions};

/// The shipped jig plan: 4.500 to 7.250 in every 0.125 in, with repeats at 5.0, 6.0, 6.5 and
/// 7.0 in: 27 positions.
fn plan_text() -> String {
    let mut text = String::from("distance_in\n");
    for i in 0..23 {
        let d = 4.5 + 0.125 * f64::from(i);
        text.push_str(&format!("{d}\n"));
        if [5.0, 6.0, 6.5, 7.0].contains(&d) {
            text.push_str(&format!("{d}\n"));
        }
    }
    text
}

#[test]
fn a_simulated_session_of_27_positions_by_8_frames_calibrates_and_passes_at_2_thou() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan.csv");
    std::fs::write(&plan, plan_text()).unwrap();
    let out = dir.path().join("session");
    let started = Instant::now();
    let output = Command::new(env!("CARGO_BIN_EXE_laserprof-capture"))
        .args(["jig", "--source", "sim", "--head", "front", "--plan"])
        .arg(&plan)
        .args(["--frames", "8", "--out"])
        .arg(&out)
        .arg("--yes")
        .output()
        .unwrap();
    let captured = started.elapsed();
    assert_eq!(
        output.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(
        String::from_utf8_lossy(&output.stdout).contains("27 captured, 0 skipped, 0 left of 27")
    );

    let table = DistanceTable::from_csv(&out.join("distances.csv"), None).unwrap();
    assert_eq!(table.rows.len(), 27);
    let images = list_images(&out).unwrap();
    let (matched, unmatched) = match_images(&table, &images);
    assert!(unmatched.is_empty(), "{unmatched:?}");
    let options = PeakOptions {
        detector: DetectorOptions {
            method: Method::GaussFit,
            ..DetectorOptions::default()
        },
        ..PeakOptions::default()
    };
    let peaks = detect_jig_peaks(&matched, &options, 1, None, || {}).unwrap();
    assert_eq!(
        (peaks.points.len(), peaks.skipped),
        (27, 0),
        "{:?}",
        peaks.warnings
    );
    let input = CalibrationInput {
        head: "front".into(),
        unit: table.unit,
        row: peaks.row.map(|r| r as f64),
        image_width: peaks.image_width(&matched),
        peak_settings: serde_json::Value::Null,
        created: "2026-01-01T00:00:00Z".into(),
        tool_version: "test".into(),
        points: peaks.points,
    };
    let calibration = calibrate(&input, ModelSpec::Auto).unwrap();
    let verdict = certify(&calibration.model, 0.002, 0.95).unwrap();
    let total = started.elapsed();
    eprintln!(
        "capture {:.1} s, capture + calibration {:.1} s; {}",
        captured.as_secs_f64(),
        total.as_secs_f64(),
        verdict.summary()
    );
    assert!(verdict.pass, "{}", verdict.summary());
}
