//! End-to-end tests of `laserprof-peak` on laserprof-sim stripe images.

#![allow(clippy::unwrap_used)] // Test code: a failed unwrap is a failed test.

use std::io::Write;
use std::path::Path;
use std::process::{Command, Output, Stdio};

use laserprof_sim::encode::{ImageFormat, encode_raster};
use laserprof_sim::stripes::{StripeLine, StripeStyle, render_stripe};

const BIN: &str = env!("CARGO_BIN_EXE_laserprof-peak");
const HEADER: &str =
    "path,row,status,peaks_found,location,amplitude,second_derivative,width_used,message,threshold";

/// Writes `count` stripe PNGs of 200 x 60 into `dir`; returns each image's true centre line.
fn write_images(dir: &Path, count: usize) -> Vec<StripeLine> {
    (0..count)
        .map(|i| {
            let line = StripeLine {
                x0: 60.0 + 7.37 * i as f64,
                slope: 0.05,
                curvature: 0.0,
            };
            let style = StripeStyle {
                read_noise: 1.0,
                ..StripeStyle::default()
            };
            let raster = render_stripe(200, 60, &line.centres(60), &style, i as u64).unwrap();
            std::fs::write(
                dir.join(format!("img{i:03}.png")),
                encode_raster(&raster, ImageFormat::Png8).unwrap(),
            )
            .unwrap();
            line
        })
        .collect()
}

fn run(args: &[&str], stdin: Option<&str>) -> Output {
    let mut child = Command::new(BIN)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut input = child.stdin.take().unwrap();
    if let Some(text) = stdin {
        input.write_all(text.as_bytes()).unwrap();
    }
    drop(input);
    child.wait_with_output().unwrap()
}

fn rows(out: &Output) -> Vec<csv::StringRecord> {
    let mut reader = csv::Reader::from_reader(out.stdout.as_slice());
    assert_eq!(
        reader
            .headers()
            .unwrap()
            .iter()
            .collect::<Vec<_>>()
            .join(","),
        HEADER
    );
    reader.records().map(|r| r.unwrap()).collect()
}

#[test]
fn detect_finds_the_true_centre_in_a_directory_in_order_for_any_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let lines = write_images(dir.path(), 12);
    let d = dir.path().to_str().unwrap();
    let one = run(
        &[
            "detect",
            "--method",
            "gauss-fit",
            "--threshold",
            "40",
            "--jobs",
            "1",
            d,
        ],
        None,
    );
    assert_eq!(
        one.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&one.stderr)
    );
    let two = run(
        &[
            "detect",
            "--method",
            "gauss-fit",
            "--threshold",
            "40",
            "--jobs",
            "2",
            d,
        ],
        None,
    );
    assert_eq!(one.stdout, two.stdout);
    let records = rows(&one);
    assert_eq!(records.len(), 12);
    for (i, (rec, line)) in records.iter().zip(&lines).enumerate() {
        assert!(rec[0].ends_with(&format!("img{i:03}.png")));
        assert_eq!(&rec[1], "30");
        assert_eq!(&rec[2], "ok");
        let location: f64 = rec[4].parse().unwrap();
        assert!(
            (location - line.centre(30, 60)).abs() < 0.05,
            "{location} vs {}",
            line.centre(30, 60)
        );
        assert_eq!(&rec[7], "", "gauss-fit has no width");
        assert_eq!(&rec[9], "40", "the threshold given");
    }
}

#[test]
fn detect_ni_all_rows_jsonl_to_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let lines = write_images(dir.path(), 1);
    let img = dir.path().join("img000.png");
    let out_path = dir.path().join("out.jsonl");
    let out = run(
        &[
            "detect",
            "--all-rows",
            "--band",
            "1",
            "--width",
            "5",
            "--threshold",
            "50",
            "--format",
            "jsonl",
            "-o",
            out_path.to_str().unwrap(),
            img.to_str().unwrap(),
        ],
        None,
    );
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.stdout.is_empty());
    let text = std::fs::read_to_string(&out_path).unwrap();
    let records: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(records.len(), 60);
    for (r, rec) in records.iter().enumerate() {
        assert_eq!(rec["row"], r);
        assert_eq!(rec["status"], "ok");
        assert_eq!(rec["width_used"], 5);
        let location = rec["location"].as_f64().unwrap();
        // NI width 5 on sigma 2: within its published bias (0.043 px) plus noise.
        assert!((location - lines[0].centre(r, 60)).abs() < 0.1);
        assert!(rec["second_derivative"].as_f64().unwrap() < 0.0);
    }
}

#[test]
fn detect_reads_paths_from_stdin_and_reports_bad_inputs_with_exit_1() {
    let dir = tempfile::tempdir().unwrap();
    write_images(dir.path(), 2);
    let bad = dir.path().join("bad.png");
    std::fs::write(&bad, b"\x89PNG\r\n\x1a\ngarbage").unwrap();
    let list = format!(
        "{}\n{}\n{}\n\n{}\n",
        dir.path().join("img000.png").display(),
        bad.display(),
        dir.path().join("missing.png").display(),
        dir.path().join("img001.png").display()
    );
    let out = run(
        &["detect", "--rows", "10-11", "--select", "all", "-"],
        Some(&list),
    );
    assert_eq!(out.status.code(), Some(1));
    let records = rows(&out);
    let status: Vec<(&str, &str)> = records.iter().map(|r| (&r[1], &r[2])).collect();
    assert_eq!(
        status,
        vec![
            ("10", "ok"),
            ("11", "ok"),
            ("10", "error"),
            ("11", "error"),
            ("10", "error"),
            ("11", "error"),
            ("10", "ok"),
            ("11", "ok")
        ]
    );
    assert!(records[2][8].contains("bad.png"));
    assert!(records[4][8].contains("missing.png"));
    // A row that was never searched has no threshold.
    assert_eq!(&records[2][9], "");
    assert!(records[0][9].parse::<f64>().is_ok());
}

#[test]
fn detect_without_threshold_reports_each_rows_own() {
    let dir = tempfile::tempdir().unwrap();
    let lines = write_images(dir.path(), 1);
    let img = dir.path().join("img000.png");
    let out = run(
        &[
            "detect",
            "--all-rows",
            "--method",
            "com",
            img.to_str().unwrap(),
        ],
        None,
    );
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let records = rows(&out);
    assert_eq!(records.len(), 60);
    for (r, rec) in records.iter().enumerate() {
        let location: f64 = rec[4].parse().unwrap();
        assert!((location - lines[0].centre(r, 60)).abs() < 0.1, "row {r}");
        // Background 10 DN, noise 1 DN (about one 8-bit step): 5 noise SDs above it.
        let threshold: f64 = rec[9].parse().unwrap();
        assert!(threshold > 13.0 && threshold < 25.0, "row {r}: {threshold}");
    }
    let help = run(&["detect", "--help"], None);
    assert!(String::from_utf8_lossy(&help.stdout).contains("every local maximum"));
}

#[test]
fn usage_errors_exit_2() {
    assert_eq!(run(&["detect"], None).status.code(), Some(2));
    assert_eq!(
        run(&["detect", "--method", "nope", "x.png"], None)
            .status
            .code(),
        Some(2)
    );
    assert_eq!(
        run(&["detect", "--rows", "9-3", "x.png"], None)
            .status
            .code(),
        Some(2)
    );
    let empty = tempfile::tempdir().unwrap();
    let out = run(&["detect", empty.path().to_str().unwrap()], None);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no input images"));
    let help = run(&["detect", "--help"], None);
    assert!(String::from_utf8_lossy(&help.stdout).contains("Examples:"));
}

#[test]
fn series_lists_every_peak_of_a_column_or_a_list() {
    let dir = tempfile::tempdir().unwrap();
    let profile = laserprof_sim::stripes::stripe_profile(80, 20.4, 2.0, 150.0, 5.0).unwrap();
    let second = laserprof_sim::stripes::stripe_profile(80, 61.7, 2.0, 80.0, 0.0).unwrap();
    let mut csv = String::from("u,red\n");
    let mut plain = String::new();
    for (i, (a, b)) in profile.iter().zip(&second).enumerate() {
        csv.push_str(&format!("{i},{}\n", a + b));
        plain.push_str(&format!("{}\n", a + b));
    }
    let path = dir.path().join("row.csv");
    std::fs::write(&path, &csv).unwrap();
    let out = run(
        &[
            "series",
            path.to_str().unwrap(),
            "--column",
            "red",
            "--method",
            "gauss-fit",
            "--threshold",
            "30",
        ],
        None,
    );
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "index,location,amplitude,second_derivative");
    assert_eq!(lines.len(), 3);
    let loc = |l: &str| l.split(',').nth(1).unwrap().parse::<f64>().unwrap();
    assert!((loc(lines[1]) - 20.4).abs() < 1e-3);
    assert!((loc(lines[2]) - 61.7).abs() < 1e-3);
    // The same series on stdin, NI semantics by default.
    let out = run(&["series", "--threshold", "30"], Some(&plain));
    assert_eq!(out.status.code(), Some(0));
    assert_eq!(String::from_utf8(out.stdout).unwrap().lines().count(), 3);
    // Bad input names the line and column.
    let out = run(&["series"], Some("1\n2\nNaN\n"));
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("line 3, column 1"));
    // Nothing found: exit 1.
    let out = run(&["series", "--threshold", "1000"], Some(&plain));
    assert_eq!(out.status.code(), Some(1));
}

#[test]
fn a_closed_stdout_ends_detect_quietly_with_exit_0() {
    use std::io::{BufRead, BufReader};
    let dir = tempfile::tempdir().unwrap();
    write_images(dir.path(), 20);
    // Every noise peak of every row (threshold 0): far more output than a pipe buffers.
    let mut child = Command::new(BIN)
        .args([
            "detect",
            "--all-rows",
            "--select",
            "all",
            "--threshold",
            "0",
            "--jobs",
            "1",
        ])
        .arg(dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert_eq!(first.trim_end(), HEADER);
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
