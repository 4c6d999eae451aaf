//! End-to-end tests of `laserprof-peak` on laserprof-sim stripe images.

#![allow(clippy::unwrap_used)] // Test code: a failed unwrap is a failed test.

use crate::tool_checks;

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
    tool_checks::assert_exit_code(&one, 0);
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
    tool_checks::assert_exit_code(&out, 0);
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
    tool_checks::assert_exit_code(&out, 0);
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
    tool_checks::assert_exit_code(&out, 0);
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
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("stdin:3: column 1: 'NaN' is not a finite number"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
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
    tool_checks::assert_exit_code(&out, 0);
    assert!(
        out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The names in `dir`, sorted.
fn names_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// Writes one stripe image into `dir` and runs `detect -q -o out` on it.
fn detect_one_into(dir: &Path, out: &Path) -> Output {
    write_images(dir, 1);
    let image = dir.join("img000.png");
    run(
        &[
            "detect",
            "-q",
            "-o",
            out.to_str().unwrap(),
            image.to_str().unwrap(),
        ],
        None,
    )
}

/// Makes a FIFO with the system's `mkfifo` (no unsafe code in tests).
fn mkfifo(path: &Path) {
    let made = Command::new("mkfifo").arg(path).status().unwrap();
    assert!(made.success(), "mkfifo {}", path.display());
}

#[test]
fn output_through_a_symlink_writes_its_target_and_keeps_the_link() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("peaks.csv");
    std::fs::write(&target, "old").unwrap();
    let link = dir.path().join("link.csv");
    std::os::unix::fs::symlink("peaks.csv", &link).unwrap();
    let o = detect_one_into(dir.path(), &link);
    tool_checks::assert_exit_code(&o, 0);
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    let written = std::fs::read_to_string(&target).unwrap();
    assert!(written.starts_with(HEADER), "{written}");
    assert_eq!(
        names_in(dir.path()),
        ["img000.png", "link.csv", "peaks.csv"]
    );
}

#[test]
fn output_to_a_fifo_is_written_in_place_and_it_stays_a_fifo() {
    use std::os::unix::fs::FileTypeExt;
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("peaks.fifo");
    mkfifo(&fifo);
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read_to_string(fifo).unwrap())
    };
    let o = detect_one_into(dir.path(), &fifo);
    tool_checks::assert_exit_code(&o, 0);
    let read = reader.join().unwrap();
    assert!(
        read.starts_with(HEADER) && read.contains("img000.png"),
        "{read}"
    );
    assert!(
        std::fs::symlink_metadata(&fifo)
            .unwrap()
            .file_type()
            .is_fifo()
    );
    assert_eq!(names_in(dir.path()), ["img000.png", "peaks.fifo"]);
}

#[test]
fn output_to_devices_and_stdout_never_replaces_them() {
    use std::os::unix::fs::{FileTypeExt, MetadataExt};
    let dir = tempfile::tempdir().unwrap();
    let null = Path::new("/dev/null");
    let before = std::fs::symlink_metadata(null).unwrap();
    let o = detect_one_into(dir.path(), null);
    tool_checks::assert_exit_code(&o, 0);
    let after = std::fs::symlink_metadata(null).unwrap();
    assert!(after.file_type().is_char_device());
    assert_eq!((before.ino(), before.rdev()), (after.ino(), after.rdev()));

    let full = Path::new("/dev/full");
    let before = std::fs::symlink_metadata(full).unwrap();
    let o = detect_one_into(dir.path(), full);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/dev/full"));
    let after = std::fs::symlink_metadata(full).unwrap();
    assert!(after.file_type().is_char_device());
    assert_eq!(before.ino(), after.ino());

    // /dev/stdout is the process's stdout (here a pipe), written in place.
    let stdout_link = std::fs::symlink_metadata("/dev/stdout").unwrap();
    let o = detect_one_into(dir.path(), Path::new("/dev/stdout"));
    tool_checks::assert_exit_code(&o, 0);
    assert_eq!(rows(&o).len(), 1);
    let after = std::fs::symlink_metadata("/dev/stdout").unwrap();
    assert_eq!(stdout_link.file_type(), after.file_type());
    assert_eq!(stdout_link.ino(), after.ino());
}

#[test]
fn a_failed_output_leaves_no_temporary_file() {
    let dir = tempfile::tempdir().unwrap();
    // The target is a directory: refused by name, nothing created beside it.
    let taken = dir.path().join("taken");
    std::fs::create_dir(&taken).unwrap();
    let o = detect_one_into(dir.path(), &taken);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("is a directory"));
    assert_eq!(names_in(dir.path()), ["img000.png", "taken"]);
    assert!(names_in(&taken).is_empty());
}

#[test]
fn sigterm_removes_the_temporary_output_and_exits_143() {
    let dir = tempfile::tempdir().unwrap();
    // An input that never ends: reading a FIFO nobody writes blocks the run.
    let stalled = dir.path().join("stalled.png");
    mkfifo(&stalled);
    let out = dir.path().join("peaks.csv");
    let mut child = Command::new(BIN)
        .args([
            "detect",
            "-q",
            "-o",
            out.to_str().unwrap(),
            stalled.to_str().unwrap(),
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let temporary = || {
        names_in(dir.path())
            .into_iter()
            .any(|n| n.starts_with(".laserprof-") && n.ends_with(".tmp"))
    };
    // Wait (a bounded number of polls, not a timing assertion) for the temporary to exist.
    let mut polls = 0;
    while !temporary() {
        polls += 1;
        assert!(polls < 6000, "no temporary output appeared");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let killed = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(143));
    assert_eq!(names_in(dir.path()), ["stalled.png"]);
}

#[test]
fn out_of_range_numbers_exit_2_with_the_range() {
    tool_checks::assert_out_of_range_exits_2(
        env!("CARGO_BIN_EXE_laserprof-peak"),
        &[
            (
                &["detect", "--jobs", "10000", "x.png"][..],
                "0 (one per core) to 4096",
            ),
            (
                &["detect", "--band", "18446744073709551615", "x.png"],
                "0..=100000",
            ),
            (&["detect", "--rows", "5-1000000", "x.png"], "B <= 999999"),
            (&["detect", "--threshold", "NaN", "x.png"], "finite"),
            (&["detect", "--saturation", "0", "x.png"], "> 0"),
            (&["series", "--width", "10001", "x.csv"], "0..=10000"),
        ],
    );
}

#[test]
fn a_directory_s_dangling_link_and_non_utf8_name_are_records_in_order() {
    use std::os::unix::ffi::OsStrExt;
    let dir = tempfile::tempdir().unwrap();
    write_images(dir.path(), 2);
    std::os::unix::fs::symlink("gone.png", dir.path().join("img000b.png")).unwrap();
    let odd = dir
        .path()
        .join(std::ffi::OsStr::from_bytes(b"img001\xff.png"));
    std::fs::copy(dir.path().join("img001.png"), &odd).unwrap();
    let o = run(&["detect", "-q", dir.path().to_str().unwrap()], None);
    tool_checks::assert_exit_code(&o, 1);
    let records = rows(&o);
    let names: Vec<&str> = records
        .iter()
        .map(|r| r[0].rsplit('/').next().unwrap())
        .collect();
    assert_eq!(
        names,
        ["img000.png", "img000b.png", "img001.png", "img001\\xFF.png"]
    );
    let status: Vec<&str> = records.iter().map(|r| &r[2]).collect();
    assert_eq!(status, ["ok", "error", "ok", "ok"]);
}

#[test]
fn top_level_help_says_what_the_tool_is_for_with_examples() {
    tool_checks::assert_help_is_for_users(env!("CARGO_BIN_EXE_laserprof-peak"), "laserprof-peak");
}
