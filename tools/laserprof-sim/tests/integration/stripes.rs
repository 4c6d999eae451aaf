//! End-to-end tests of `laserprof-sim stripes`.

#![allow(clippy::unwrap_used)] // Test helpers: a failed unwrap is a failed test.

#[path = "../../../../crates/cli/tests/support/tool_checks.rs"]
mod tool_checks;

use std::fs;
use std::path::Path;
use std::process::{Command, Output};

use laserprof_sim::stripes::{StripeSet, StripeStyle};

fn sim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_laserprof-sim"))
        .args(args)
        .output()
        .unwrap()
}

fn stripes(out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["stripes", "--out", out.to_str().unwrap(), "-q"];
    args.extend_from_slice(extra);
    let output = sim(&args);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

/// `(file, row, centre)` rows of truth.csv, header checked.
fn truth(dir: &Path) -> Vec<(String, usize, f64)> {
    let text = fs::read_to_string(dir.join("truth.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("file,row,centre"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), 3, "{l}");
            (
                f[0].to_string(),
                f[1].parse().unwrap(),
                f[2].parse().unwrap(),
            )
        })
        .collect()
}

#[test]
fn writes_images_and_truth_that_agree_with_the_library() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("set");
    stripes(
        &out,
        &[
            "--count",
            "5",
            "--size",
            "96x40",
            "--seed",
            "9",
            "--noise",
            "0",
            "--crosstalk-green",
            "0",
            "--crosstalk-blue",
            "0",
            "--slope",
            "-0.2:0.2",
        ],
    );
    let rows = truth(&out);
    assert_eq!(rows.len(), 5 * 40);
    // The same set through the library: same lines (only (seed, index) matter).
    let set = StripeSet {
        width: 96,
        height: 40,
        x0_px: 24.0..72.0,
        slope: -0.2..0.2,
        curvature: -5e-5..5e-5,
        style: StripeStyle::default(),
        seed: 9,
    };
    for (i, chunk) in rows.chunks(40).enumerate() {
        let name = format!("stripe_{i:05}.png");
        let (line, _) = set.line(i);
        let img = image::open(out.join(&name)).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (96, 40));
        for (row, (file, r, centre)) in chunk.iter().enumerate() {
            assert_eq!((file.as_str(), *r), (name.as_str(), row));
            assert_eq!(*centre, line.centre(row, 40));
            // Noise-free: the red row's centroid above the background (10 DN) is the centre
            // to within the 8-bit rounding (+/-0.5 DN on a row summing to ~1000 DN).
            let (mut m0, mut m1) = (0.0, 0.0);
            for u in 0..96 {
                let excess = f64::from(img.get_pixel(u, row as u32)[0]) - 10.0;
                m0 += excess;
                m1 += f64::from(u) * excess;
            }
            assert!(
                (m1 / m0 - centre).abs() < 0.05,
                "{file} row {row}: {}",
                m1 / m0
            );
        }
    }
    assert_eq!(
        fs::read_dir(&out).unwrap().count(),
        6,
        "5 images + truth.csv, no temporaries"
    );
}

#[test]
fn output_is_the_same_for_any_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let common = [
        "--count",
        "6",
        "--size",
        "80x30",
        "--seed",
        "4",
        "--speckle",
        "0.2",
        "--texture",
        "5",
        "--reflection",
        "0.3",
        "--shot-gain",
        "0.5",
    ];
    let (one, two) = (dir.path().join("one"), dir.path().join("two"));
    stripes(&one, &[&common[..], &["--jobs", "1"]].concat());
    stripes(&two, &[&common[..], &["--jobs", "2"]].concat());
    let mut names: Vec<_> = fs::read_dir(&one)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    names.sort();
    assert_eq!(names.len(), 7);
    for name in names {
        assert_eq!(
            fs::read(one.join(&name)).unwrap(),
            fs::read(two.join(&name)).unwrap(),
            "{name:?}"
        );
    }
}

#[test]
fn every_format_decodes_at_its_depth() {
    let dir = tempfile::tempdir().unwrap();
    for (format, ext) in [
        ("png", "png"),
        ("png16", "png"),
        ("jpg", "jpg"),
        ("bmp", "bmp"),
        ("exr", "exr"),
    ] {
        let out = dir.path().join(format);
        stripes(
            &out,
            &["--count", "2", "--size", "64x16", "--format", format],
        );
        let path = out.join(format!("stripe_00001.{ext}"));
        assert_eq!(truth(&out).len(), 2 * 16);
        if format == "exr" {
            // `image` is built without its EXR codec; check the magic number and size here (the
            // library's tests decode the f32 channels with `exr`).
            let bytes = fs::read(&path).unwrap();
            assert_eq!(&bytes[..4], &[0x76, 0x2f, 0x31, 0x01]);
            continue;
        }
        let img = image::open(&path).unwrap();
        assert_eq!((img.width(), img.height()), (64, 16));
        let expected = if format == "png16" {
            image::ColorType::Rgb16
        } else {
            image::ColorType::Rgb8
        };
        assert_eq!(img.color(), expected, "{format}");
    }
}

#[test]
fn saturated_stripes_are_flat_topped() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sat");
    stripes(
        &out,
        &[
            "--count",
            "1",
            "--size",
            "64x8",
            "--amplitude",
            "500",
            "--noise",
            "0",
        ],
    );
    let img = image::open(out.join("stripe_00000.png")).unwrap().to_rgb8();
    let full = (0..64).filter(|&u| img.get_pixel(u, 4)[0] == 255).count();
    assert!(full >= 3, "{full} saturated pixels");
}

#[test]
fn bad_arguments_exit_2_with_a_message() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x");
    let out = out.to_str().unwrap();
    for (args, needle) in [
        (vec!["--width-px", "-1"], "--width-px"),
        (vec!["--noise", "nan"], "--noise"),
        (vec!["--slope", "0.1:0"], "LO must not exceed HI"),
        (vec!["--size", "12"], "WIDTHxHEIGHT"),
        (vec!["--format", "jpg", "--quality", "0"], "quality"),
        (vec!["--format", "gif"], "gif"),
    ] {
        let mut all = vec!["stripes", "--count", "1", "--out", out];
        all.extend(args.iter());
        let output = sim(&all);
        assert_eq!(output.status.code(), Some(2), "{args:?}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
    }
    // An output "directory" that is a file: a fatal error naming it.
    let file = dir.path().join("plain-file");
    fs::write(&file, b"x").unwrap();
    let output = sim(&["stripes", "--count", "1", "--out", file.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("plain-file"));
    let help = sim(&["stripes", "--help"]);
    assert!(String::from_utf8_lossy(&help.stdout).contains("laserprof-sim stripes --count 2000"));
}

#[test]
fn out_of_range_numbers_exit_2_with_the_range() {
    tool_checks::assert_out_of_range_exits_2(
        env!("CARGO_BIN_EXE_laserprof-sim"),
        &[
            (&["stripes", "--count", "0"][..], "1..=1000000"),
            (&["stripes", "--jobs", "10000"], "0 (one per core) to 4096"),
            (&["stripes", "--quality", "0"], "1..=100"),
            (&["stripes", "--noise", "NaN"], ">= 0"),
            (&["stripes", "--size", "1000000x10"], "each 1 to 100000"),
            (&["chessboard", "--views", "0"], "1..=10000"),
            (&["chessboard", "--vignetting", "2"], "0 to 1"),
            (&["jig", "--sigma", "-1"], "> 0"),
        ],
    );
}

#[test]
fn top_level_help_says_what_the_tool_is_for_with_examples() {
    tool_checks::assert_help_is_for_users(env!("CARGO_BIN_EXE_laserprof-sim"), "laserprof-sim");
}

#[test]
fn ambient_gradient_and_top_hat_beam_flags_shape_the_image() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("hat");
    stripes(
        &out,
        &[
            "--count",
            "1",
            "--size",
            "64x4",
            "--format",
            "png16",
            "--noise",
            "0",
            "--background",
            "100",
            "--background-slope",
            "0.5",
            "--background-curvature",
            "0.001",
            "--beam",
            "top-hat",
            "--top-hat-half-width-px",
            "4",
            "--width-px",
            "0.5",
            "--amplitude",
            "100",
        ],
    );
    let img = image::open(out.join("stripe_00000.png"))
        .unwrap()
        .to_rgb16();
    let red = |u: u32| f64::from(img.get_pixel(u, 1)[0]) * 255.0 / 65535.0;
    // Far from the stripe (centred in the middle half) the ambient level is 100 + 0.5 d + 0.001 d^2.
    for u in [0u32, 63] {
        let d = f64::from(u) - 32.0;
        let want = 100.0 + 0.5 * d + 0.001 * d * d;
        assert!(
            (red(u) - want).abs() < 0.01,
            "column {u}: {} vs {want}",
            red(u)
        );
    }
    // The flat top: at least five columns within 1 DN of ambient + 100 at their place.
    let flat = (0..64u32)
        .filter(|&u| {
            let d = f64::from(u) - 32.0;
            (red(u) - (200.0 + 0.5 * d + 0.001 * d * d)).abs() < 1.0
        })
        .count();
    assert!(flat >= 5, "{flat} flat columns");
}
