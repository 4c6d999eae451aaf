//! The shipped data set: calibrate both heads of `calib-data/jig` with each model through the
//! tool, and hold each model to the ground-truth geometry the set was made from, inside the jig
//! range and 10 % beyond each end. Run with `--nocapture` to print the BENCHMARKS.md table.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use laserprof_jig::JigModel;
use laserprof_sim::jig::{JigHead, seed_like_heads};

const MODELS: [&str; 5] = [
    "poly:3",
    "poly:5",
    "pinhole1d",
    "pinhole1d:1",
    "pinhole1d:2",
];

fn calib_data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../calib-data/jig")
}

/// Error statistics of a model against the true geometry over distances `lo..=hi`.
fn errors(model: &JigModel, head: &JigHead, row: f64, lo: f64, hi: f64) -> (f64, f64) {
    let n = 200;
    let mut ss = 0.0;
    let mut max: f64 = 0.0;
    for i in 0..=n {
        let d = lo + (hi - lo) * f64::from(i) / f64::from(n);
        let u = head.column_at_row(d, row).unwrap();
        let e = model.distance_at(u).unwrap().distance - d;
        ss += e * e;
        max = max.max(e.abs());
    }
    ((ss / f64::from(n + 1)).sqrt(), max)
}

#[test]
fn calib_data_models_against_the_true_geometry() {
    let dir = tempfile::tempdir().unwrap();
    let heads = seed_like_heads().unwrap();
    let data = calib_data();
    println!(
        "| head | model | RMS in range (in) | max in range (in) | RMS beyond (in) | max beyond (in) | verdict 0.002 in |"
    );
    println!("|---|---|---|---|---|---|---|");
    for head in &heads {
        let mut beyond_cubic = (0.0, 0.0);
        for model_spec in MODELS {
            let out = dir.path().join(format!(
                "{}-{}.json",
                head.name,
                model_spec.replace(':', "_")
            ));
            let images = data.join(&head.name);
            let status = Command::new(env!("CARGO_BIN_EXE_laserprof-jig"))
                .args(["calibrate", "--images"])
                .arg(&images)
                .arg("--distances")
                .arg(images.join("distances.csv"))
                .args(["--head", &head.name, "--model", model_spec])
                .args(["--method", "gauss-fit", "--band", "2", "--threshold", "60"])
                .args(["--tolerance", "0.002in", "--quiet", "--out"])
                .arg(&out)
                .output()
                .unwrap();
            let code = status.status.code();
            let model = JigModel::from_json_file(&out).unwrap();
            let row = model.row.unwrap();
            assert_eq!(row, 384.0);
            let r = model.valid_range;
            let inside = errors(&model, head, row, r.distance_min, r.distance_max);
            let span = r.distance_max - r.distance_min;
            let below = errors(
                &model,
                head,
                row,
                r.distance_min - 0.1 * span,
                r.distance_min,
            );
            let above = errors(
                &model,
                head,
                row,
                r.distance_max,
                r.distance_max + 0.1 * span,
            );
            let beyond = (
                ((below.0 * below.0 + above.0 * above.0) / 2.0).sqrt(),
                below.1.max(above.1),
            );
            let stdout = String::from_utf8_lossy(&status.stdout);
            let verdict = if stdout.contains("PASS at") {
                "PASS"
            } else {
                "FAIL"
            };
            println!(
                "| {} | {model_spec} | {:.6} | {:.6} | {:.6} | {:.6} | {verdict} |",
                head.name, inside.0, inside.1, beyond.0, beyond.1
            );
            // Exit 1 on a FAIL only: the front head's corrupt image is reported and skipped
            // with a warning.
            let expected_code = if verdict == "FAIL" { 1 } else { 0 };
            assert_eq!(
                code,
                Some(expected_code),
                "{}",
                String::from_utf8_lossy(&status.stderr)
            );
            if head.name == "front" {
                assert!(String::from_utf8_lossy(&status.stderr).contains("front_14.jpg"));
                assert_eq!(model.statistics.n, 26);
            } else {
                assert_eq!(model.statistics.n, 27);
            }
            if model_spec == "poly:3" {
                beyond_cubic = beyond;
                assert_eq!(verdict, "FAIL", "the seed's cubic misfits this geometry");
            }
            if model_spec == "pinhole1d:1" {
                assert!(inside.0 <= 0.0005, "{}: RMS {}", head.name, inside.0);
                assert!(
                    beyond.0 <= 0.5 * beyond_cubic.0,
                    "{}: {beyond:?} vs {beyond_cubic:?}",
                    head.name
                );
                assert!(
                    beyond.1 <= 0.5 * beyond_cubic.1,
                    "{}: {beyond:?} vs {beyond_cubic:?}",
                    head.name
                );
                assert_eq!(verdict, "PASS", "{stdout}");
            }
        }
    }
}
