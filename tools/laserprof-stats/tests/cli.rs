//! End-to-end runs of `laserprof-stats` on small files it is given.
#![allow(clippy::unwrap_used)]

#[path = "../../../crates/cli/tests/support/tool_checks.rs"]
mod tool_checks;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_laserprof-stats"))
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().unwrap()
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// The dissertation's Table 7.2 cubic over 31 points with a deterministic +/-0.0075 wiggle.
fn cubic_csv(dir: &Path) -> PathBuf {
    let mut s = String::from("pixel,distance_in\n");
    for i in 0..31 {
        let x = 100.0 + 20.0 * i as f64;
        let wiggle = 0.0075 * ((i * 7) % 5) as f64 / 2.0 - 0.0075;
        let y = 3.096 + 6.148e-3 * x - 7.254e-6 * x * x + 1.696e-8 * x * x * x + wiggle;
        s.push_str(&format!("{x},{y}\n"));
    }
    write(dir, "jig.csv", &s)
}

fn json(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn fit_json_has_every_key_of_the_issue() {
    let dir = tempfile::tempdir().unwrap();
    let data = cubic_csv(dir.path());
    let out = run(&[
        "fit",
        data.to_str().unwrap(),
        "--x",
        "pixel",
        "--y",
        "distance_in",
        "--degree",
        "3",
        "--confidence",
        "0.99",
        "--predict-at",
        "150,600",
        "--format",
        "json",
    ]);
    let v = json(&out);
    for key in [
        "n",
        "df_model",
        "df_residual",
        "coefficients",
        "r_squared",
        "adj_r_squared",
        "residual_sd",
        "ss_regression",
        "ss_residual",
        "ss_total",
        "f",
        "f_p",
        "t_crit",
        "f_crit",
        "log_likelihood",
        "aic",
        "bic",
        "condition_number",
        "durbin_watson",
        "jarque_bera",
        "jarque_bera_p",
        "seed_average_error",
        "observations",
        "predictions",
    ] {
        assert!(v.get(key).is_some(), "missing key {key}");
    }
    assert_eq!(v["n"], 31);
    assert_eq!(v["df_residual"], 27);
    // 99 % critical values on 27 residual dof: the dissertation's 2.7707 and 4.6009 (an
    // erratum: its table prints 24).
    assert!((v["t_crit"].as_f64().unwrap() - 2.7707).abs() < 5e-5);
    assert!((v["f_crit"].as_f64().unwrap() - 4.6009).abs() < 5e-5);
    let coefs = v["coefficients"].as_array().unwrap();
    let names: Vec<&str> = coefs.iter().map(|c| c["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["intercept", "x", "x^2", "x^3"]);
    for c in coefs {
        for k in ["estimate", "std_error", "t", "p", "ci_low", "ci_high"] {
            assert!(c[k].is_number(), "{k}");
        }
    }
    let obs = &v["observations"][0];
    for k in [
        "x",
        "y",
        "fitted",
        "residual",
        "leverage",
        "studentized",
        "cooks_d",
    ] {
        assert!(obs[k].is_number(), "{k}");
    }
    assert_eq!(obs["x"], 100.0);
    let p = &v["predictions"].as_array().unwrap()[1];
    assert_eq!(p["x"], 600.0);
    let (m, lo, hi) = (
        p["mean"].as_f64().unwrap(),
        p["pi_low"].as_f64().unwrap(),
        p["pi_high"].as_f64().unwrap(),
    );
    let want = 3.096 + 6.148e-3 * 600.0 - 7.254e-6 * 360000.0 + 1.696e-8 * 2.16e8;
    assert!(lo < want && want < hi && (m - want).abs() < 0.01);
    let sse = v["ss_residual"].as_f64().unwrap();
    assert_eq!(v["seed_average_error"].as_f64().unwrap(), sse.sqrt() / 31.0);
    // The text form is a table with the same numbers.
    let text = run(&[
        "fit",
        data.to_str().unwrap(),
        "--x",
        "pixel",
        "--y",
        "distance_in",
        "--degree",
        "3",
    ]);
    let text = String::from_utf8(text.stdout).unwrap();
    assert!(
        text.contains("x^3") && text.contains("seed average error"),
        "{text}"
    );
}

#[test]
fn exact_fit_reports_infinite_f_as_a_string() {
    let dir = tempfile::tempdir().unwrap();
    let mut s = String::from("x,y\n");
    for i in 0..8 {
        s.push_str(&format!("{i},{}\n", 1 + 2 * i));
    }
    let data = write(dir.path(), "line.csv", &s);
    let v = json(&run(&[
        "fit",
        data.to_str().unwrap(),
        "--x",
        "x",
        "--y",
        "y",
        "--format",
        "json",
    ]));
    assert_eq!(v["f"], "inf");
    assert_eq!(v["f_p"], 0.0);
    assert_eq!(v["residual_sd"], 0.0);
    assert_eq!(v["exact_fit"], true);
    assert_eq!(v["coefficients"][1]["t"], "inf");
}

fn fails_with(args: &[&str], needle: &str) {
    let out = run(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(
        err.contains(needle),
        "{args:?}: expected '{needle}' in: {err}"
    );
}

/// A device that never ends is refused at once, not read until memory runs out.
#[cfg(unix)]
#[test]
fn an_endless_binary_input_ends_with_a_clear_error() {
    fails_with(
        &["summary", "/dev/zero", "--col", "x"],
        "/dev/zero: not a text/CSV file (it holds NUL bytes)",
    );
}

/// A file with two columns of one name is ambiguous: refused, not read by its first column.
#[test]
fn a_duplicated_column_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let dup = write(dir.path(), "dup.csv", "x,y,x\n1,2,3\n2,3,4\n");
    fails_with(
        &["summary", dup.to_str().unwrap(), "--col", "x"],
        "dup.csv:1: column 3 'x': duplicated column name (also column 1)",
    );
}

#[test]
fn bad_input_is_a_clear_error_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let bad = write(dir.path(), "bad.csv", "x,y\n1,2\n2,abc\n3,4\n4,5\n");
    let b = bad.to_str().unwrap();
    fails_with(
        &["fit", b, "--x", "x", "--y", "y"],
        "bad.csv:3: column 2 'y': 'abc' is not a number",
    );
    let missing = write(dir.path(), "missing.csv", "x,y\n1,2\n2\n3,4\n");
    fails_with(
        &["fit", missing.to_str().unwrap(), "--x", "x", "--y", "y"],
        "missing.csv:3: column 2 'y': missing cell: the row has 1 cells, the table 2 columns",
    );
    let nan = write(dir.path(), "nan.csv", "x,y\n1,2\n2,NaN\n3,4\n");
    fails_with(
        &["fit", nan.to_str().unwrap(), "--x", "x", "--y", "y"],
        "nan.csv:3: column 2 'y': 'NaN' is not a finite number",
    );
    let few = write(dir.path(), "few.csv", "x,y\n1,2\n2,3\n3,5\n");
    fails_with(
        &[
            "fit",
            few.to_str().unwrap(),
            "--x",
            "x",
            "--y",
            "y",
            "--degree",
            "3",
        ],
        "too few points",
    );
    let constant = write(dir.path(), "const.csv", "x,y\n2,2\n2,3\n2,5\n2,6\n");
    fails_with(
        &["fit", constant.to_str().unwrap(), "--x", "x", "--y", "y"],
        "rank deficient",
    );
    fails_with(
        &["fit", few.to_str().unwrap(), "--x", "z", "--y", "y"],
        "no column 'z'",
    );
    let empty = write(dir.path(), "empty.csv", "");
    fails_with(
        &["summary", empty.to_str().unwrap(), "--col", "x"],
        "empty file",
    );
    fails_with(
        &["propagate", "--expr", "q = a + c", "--input", "a=1,0.1"],
        "unknown name 'c'",
    );
    fails_with(
        &[
            "propagate",
            "--expr",
            "q = a / b",
            "--input",
            "a=1,0.1",
            "--input",
            "b=0,0.1",
        ],
        "division by zero",
    );
    fails_with(
        &["propagate", "--expr", "q = (a", "--input", "a=1,0.1"],
        "expected ')'",
    );
    fails_with(
        &["propagate", "--expr", "q = a", "--input", "a=1"],
        "expected VALUE,U",
    );
}

#[test]
fn propagate_seed_ovality_and_gum_h2_samples() {
    let v = json(&run(&[
        "propagate",
        "--expr",
        "q = 100*(dmax - dmean)/dmean",
        "--input",
        "dmax=12.040,0.001446",
        "--input",
        "dmean=12.000,0.001446",
        "--format",
        "json",
    ]));
    let q = &v["outputs"][0];
    assert!((q["u"].as_f64().unwrap() - 0.017070).abs() < 5e-7);
    assert_eq!(q["dof_eff"], "inf");
    assert_eq!(q["contributions"].as_array().unwrap().len(), 2);

    let dir = tempfile::tempdir().unwrap();
    let samples = write(
        dir.path(),
        "vi.csv",
        "V,I,phi\n5.007,19.663e-3,1.0456\n4.994,19.639e-3,1.0438\n5.005,19.640e-3,1.0468\n\
         4.990,19.685e-3,1.0428\n4.999,19.678e-3,1.0433\n",
    );
    let v = json(&run(&[
        "propagate",
        "--expr",
        "R = V/I*cos(phi)",
        "--expr",
        "X = V/I*sin(phi)",
        "--expr",
        "Z = V/I",
        "--samples",
        samples.to_str().unwrap(),
        "--monte-carlo",
        "20000",
        "--seed",
        "3",
        "--format",
        "json",
    ]));
    let r = &v["outputs"][0];
    assert!((r["value"].as_f64().unwrap() - 127.732).abs() < 5e-4);
    assert!((r["u"].as_f64().unwrap() - 0.0711).abs() < 5e-5);
    let mc = &r["monte_carlo"];
    assert!(
        (mc["u"].as_f64().unwrap() / 0.0711 - 1.0).abs() < 0.05,
        "{mc}"
    );
    assert!((v["correlation"][1][2].as_f64().unwrap() - 0.993).abs() < 5e-4);
}

#[test]
fn summary_and_degree_tables() {
    let dir = tempfile::tempdir().unwrap();
    let s = write(dir.path(), "s.csv", "r\n1.0\n1.2\n0.9\n1.1\n");
    let v = json(&run(&[
        "summary",
        s.to_str().unwrap(),
        "--col",
        "r",
        "--format",
        "json",
    ]));
    assert_eq!(v["n"], 4);
    assert!((v["mean"].as_f64().unwrap() - 1.05).abs() < 1e-15);
    let half_t = v["ci_t"]["half_width"].as_f64().unwrap();
    let half_z = v["ci_z"]["half_width"].as_f64().unwrap();
    assert!(half_t > half_z);
    assert!((v["ci_z"]["critical"].as_f64().unwrap() - 1.959963984540054).abs() < 1e-14);

    let data = cubic_csv(dir.path());
    let v = json(&run(&[
        "degree",
        data.to_str().unwrap(),
        "--x",
        "pixel",
        "--y",
        "distance_in",
        "--max-degree",
        "5",
        "--format",
        "json",
    ]));
    assert_eq!(v["rows"].as_array().unwrap().len(), 6);
    assert!(
        v["rows"][3]["loo_rmse"].as_f64().unwrap() < v["rows"][1]["loo_rmse"].as_f64().unwrap()
    );
    let text = run(&[
        "degree",
        data.to_str().unwrap(),
        "--x",
        "pixel",
        "--y",
        "distance_in",
        "--max-degree",
        "5",
    ]);
    assert!(
        String::from_utf8(text.stdout)
            .unwrap()
            .contains("best degree by LOO RMSE")
    );
}

#[test]
fn output_file_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let s = write(dir.path(), "s.csv", "r\n1.0\n1.2\n0.9\n1.1\n");
    let target = dir.path().join("out.json");
    let out = run(&[
        "summary",
        s.to_str().unwrap(),
        "--col",
        "r",
        "--format",
        "json",
        "-o",
        target.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    assert!(out.stdout.is_empty());
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&target).unwrap()).unwrap();
    assert_eq!(v["format"], "laserprof-stats/summary");
}

#[test]
fn out_of_range_numbers_exit_2_with_the_range() {
    for (args, range) in [
        (&["propagate", "--monte-carlo", "1"][..], "2..=100000000"),
        (&["propagate", "--coverage", "1.5"], "(0, 1)"),
        (&["fit", "--degree", "21"], "0..=20"),
        (&["fit", "--confidence", "NaN"], "(0, 1)"),
        (
            &["degree", "--max-degree", "18446744073709551615"],
            "0..=20",
        ),
        (&["summary", "--confidence", "0"], "(0, 1)"),
    ] {
        fails_with(args, range);
    }
}

#[test]
fn top_level_help_says_what_the_tool_is_for_with_examples() {
    tool_checks::assert_help_is_for_users(env!("CARGO_BIN_EXE_laserprof-stats"), "laserprof-stats");
}
