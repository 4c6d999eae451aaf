//! End-to-end runs of `laserprof-jig calibrate | apply | certify | compare` on small sim jig
//! sets, including bad input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "../../../../crates/cli/tests/support/tool_checks.rs"]
mod tool_checks;

use std::path::Path;
use std::process::{Command, Output};

use laserprof_jig::JigModel;
use laserprof_sim::encode::{ImageFormat, encode_raster};
use laserprof_sim::jig::{JigSet, seed_like_heads};
use laserprof_sim::stripes::StripeStyle;

fn jig() -> Command {
    Command::new(env!("CARGO_BIN_EXE_laserprof-jig"))
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Writes a 12-image PNG jig set of head `k` (0 front, 1 rear) into `dir`; returns the images'
/// names and the recorded distances.
fn write_set(dir: &Path, k: usize) -> Vec<(String, f64)> {
    let head = seed_like_heads().unwrap()[k].clone();
    let set = JigSet {
        distances: (0..12).map(|i| 4.5 + 0.25 * f64::from(i)).collect(),
        caliper_sd: 2e-4,
        caliper_resolution: 1e-4,
        style: StripeStyle {
            read_noise: 0.5,
            ..StripeStyle::default()
        },
        reflection_images: vec![],
        seed: 5 + k as u64,
        head,
    };
    std::fs::create_dir_all(dir).unwrap();
    let rec = set.recorded_distances();
    (0..12)
        .map(|i| {
            let name = format!("{}_{i:02}.png", set.head.name);
            let img = set.render(i).unwrap();
            std::fs::write(
                dir.join(&name),
                encode_raster(&img.raster, ImageFormat::Png8).unwrap(),
            )
            .unwrap();
            (name, rec[i])
        })
        .collect()
}

fn write_table(path: &Path, rows: &[(String, f64)]) {
    let mut s = String::from("image,distance_in\n");
    for (n, d) in rows {
        s.push_str(&format!("{n},{d:.4}\n"));
    }
    std::fs::write(path, s).unwrap();
}

fn calibrate(args: &[&str], sets: &[(&Path, &Path, &str)], extra: &[&str]) -> Output {
    let mut c = jig();
    c.arg("calibrate");
    for (images, table, head) in sets {
        c.arg("--images")
            .arg(images)
            .arg("--distances")
            .arg(table)
            .args(["--head", head]);
    }
    c.args(["--method", "gauss-fit", "--quiet"])
        .args(args)
        .args(extra);
    c.output().unwrap()
}

#[test]
fn two_heads_one_call_then_apply_certify_compare() {
    let tmp = tempfile::tempdir().unwrap();
    let (f, r) = (tmp.path().join("front"), tmp.path().join("rear"));
    let ft = write_set(&f, 0);
    let rt = write_set(&r, 1);
    write_table(&tmp.path().join("front.csv"), &ft);
    write_table(&tmp.path().join("rear.csv"), &rt);
    let out = tmp.path().join("out");
    let report = tmp.path().join("report.html");
    let o = calibrate(
        &["--model", "pinhole1d:1", "--tolerance", "0.002in", "--out"],
        &[
            (&f, &tmp.path().join("front.csv"), "front"),
            (&r, &tmp.path().join("rear.csv"), "rear"),
        ],
        &[out.to_str().unwrap(), "--report", report.to_str().unwrap()],
    );
    let (stdout, stderr) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{stdout}\n{stderr}");
    assert!(
        stdout.contains("head front: pinhole1d:1") && stdout.contains("head rear: pinhole1d:1")
    );
    assert_eq!(
        stdout.matches("PASS at tolerance 0.002 in").count(),
        2,
        "{stdout}"
    );
    assert!(
        stdout.contains("seed average error") && stdout.contains("standard error of regression")
    );
    let html = std::fs::read_to_string(&report).unwrap();
    assert_eq!(html.matches("<svg").count(), 6, "three plots per head");
    assert!(html.contains("Head front") && html.contains("Head rear") && html.contains("Q-Q"));
    let front = out.join("front.json");
    let model = JigModel::from_json_file(&front).unwrap();
    assert_eq!(model.head, "front");
    assert_eq!(model.peak_settings["method"], "gauss-fit");
    assert_eq!(model.calibration.len(), 12);

    // apply: one record per pixel, extrapolation flagged.
    let lo = model.valid_range.pixel_min;
    let o = jig()
        .args(["apply", "--model"])
        .arg(&front)
        .args([
            "--pixel",
            &format!("{}", lo + 10.0),
            "--pixel",
            &format!("{}", lo - 30.0),
        ])
        .output()
        .unwrap();
    let (stdout, _) = text(&o);
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines[0], "pixel,distance_in,u_in,extrapolated,error");
    assert!(
        lines[1].ends_with(",false,") && lines[2].ends_with(",true,"),
        "{stdout}"
    );

    // certify: a loose tolerance passes (exit 0), a tight one fails (exit 1) with the reason.
    let certify = |tol: &str| {
        jig()
            .args(["certify", "--model"])
            .arg(&front)
            .args(["--tolerance", tol])
            .output()
            .unwrap()
    };
    assert_eq!(certify("0.002in").status.code(), Some(0));
    let o = certify("0.00001in");
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).0.contains("reason:"));

    // compare: a model with itself has no drift; front against rear is far beyond 0.002 in.
    let o = jig()
        .args(["compare"])
        .arg(&front)
        .arg(&front)
        .args(["--tolerance", "0.002in"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    let o = jig()
        .args(["compare"])
        .arg(&front)
        .arg(out.join("rear.json"))
        .args(["--tolerance", "0.002in"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).0.contains("BEYOND"));
}

#[test]
fn bad_images_are_reported_and_skipped_and_the_fit_goes_on() {
    let tmp = tempfile::tempdir().unwrap();
    let f = tmp.path().join("front");
    let mut rows = write_set(&f, 0);
    // A corrupt file, a blank image (no laser), and a table row naming no image.
    std::fs::write(f.join("front_03.png"), b"\x89PNG\r\n\x1a\nnot really").unwrap();
    let blank = image::RgbImage::new(1024, 768);
    blank.save(f.join("front_05.png")).unwrap();
    rows.push(("front_99.png".into(), 8.0));
    let table = tmp.path().join("d.csv");
    write_table(&table, &rows);
    let out = tmp.path().join("m.json");
    let o = calibrate(
        &["--model", "pinhole1d", "--out"],
        &[(&f, &table, "front")],
        &[out.to_str().unwrap()],
    );
    let (stdout, stderr) = text(&o);
    // Skipped images are warnings; with --strict they are errors.
    assert_eq!(o.status.code(), Some(0), "{stdout}\n{stderr}");
    assert!(
        stderr.contains("front_03.png") && stderr.contains("skipped"),
        "{stderr}"
    );
    assert!(
        stderr.contains("front_05.png") && stderr.contains("no peak"),
        "{stderr}"
    );
    assert!(
        stderr.contains("front_99.png") && stderr.contains("not among the images"),
        "{stderr}"
    );
    assert!(stdout.contains("images skipped: 2"));
    assert_eq!(
        JigModel::from_json_file(&out).unwrap().calibration.len(),
        10
    );
    let strict = calibrate(
        &["--model", "pinhole1d", "--strict", "--out"],
        &[(&f, &table, "front")],
        &[out.to_str().unwrap()],
    );
    let (stdout, stderr) = text(&strict);
    assert_eq!(strict.status.code(), Some(1), "{stdout}\n{stderr}");
    assert!(
        stderr.contains("--strict: 3 image(s) or distances row(s) skipped"),
        "{stderr}"
    );
}

#[test]
fn an_image_without_a_distance_is_a_warning_and_an_error_with_strict() {
    let tmp = tempfile::tempdir().unwrap();
    let f = tmp.path().join("front");
    let rows = write_set(&f, 0);
    // The table leaves out the first image.
    let table = tmp.path().join("d.csv");
    write_table(&table, &rows[1..]);
    let out = tmp.path().join("m.json");
    for (flags, code) in [(&["--out"][..], 0), (&["--strict", "--out"][..], 1)] {
        let mut args = vec!["--model", "pinhole1d"];
        args.extend(flags);
        let o = calibrate(&args, &[(&f, &table, "front")], &[out.to_str().unwrap()]);
        let (stdout, stderr) = text(&o);
        assert_eq!(o.status.code(), Some(code), "{flags:?}: {stdout}\n{stderr}");
        assert!(
            stderr.contains(&rows[0].0) && stderr.contains("no distance in the table"),
            "{stderr}"
        );
    }
}

#[test]
fn bad_tables_and_too_few_points_are_clear_fatal_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let f = tmp.path().join("front");
    let rows = write_set(&f, 0);
    let out = tmp.path().join("m.json");
    let run = |table: &str, model: &str| -> (Option<i32>, String) {
        let path = tmp.path().join("t.csv");
        std::fs::write(&path, table).unwrap();
        let o = calibrate(
            &["--model", model, "--out"],
            &[(&f, &path, "front")],
            &[out.to_str().unwrap()],
        );
        (o.status.code(), text(&o).1)
    };
    let mut good = String::from("image,distance\n");
    for (n, d) in &rows {
        good.push_str(&format!("{n},{d:.4}in\n"));
    }
    // Mixed units name the line.
    let mut mixed = String::from("image,distance\n");
    for (i, (n, d)) in rows.iter().enumerate() {
        if i == 4 {
            mixed.push_str(&format!("{n},{:.3}mm\n", d * 25.4));
        } else {
            mixed.push_str(&format!("{n},{d:.4}in\n"));
        }
    }
    let (code, err) = run(&mixed, "poly:3");
    assert_eq!(code, Some(2));
    assert!(
        err.contains("mixed units") && err.contains("t.csv:6"),
        "{err}"
    );
    // A duplicated image.
    let dup = format!("{good}{},{:.4}in\n", rows[0].0, rows[0].1);
    let (code, err) = run(&dup, "poly:3");
    assert_eq!(code, Some(2));
    assert!(err.contains("listed twice"), "{err}");
    // Swapped distances: not monotonic.
    let mut swapped = rows.clone();
    let d = swapped[2].1;
    swapped[2].1 = swapped[3].1;
    swapped[3].1 = d;
    let mut s = String::from("image,distance_in\n");
    for (n, d) in &swapped {
        s.push_str(&format!("{n},{d:.4}\n"));
    }
    let (code, err) = run(&s, "poly:3");
    assert_eq!(code, Some(2));
    assert!(
        err.contains("not monotonic") && err.contains("front_02.png"),
        "{err}"
    );
    // Too few points for the model.
    let few: String = good.lines().take(5).map(|l| format!("{l}\n")).collect();
    let (code, err) = run(&few, "poly:5");
    assert_eq!(code, Some(2));
    assert!(
        err.contains("too few points") && err.contains("poly:5"),
        "{err}"
    );
    // No unit at all.
    let (code, err) = run("image,distance\nfront_00.png,4.5\n", "poly:1");
    assert_eq!(code, Some(2));
    assert!(err.contains("no unit"), "{err}");
}

#[test]
fn seed_style_base_name_sequence() {
    let tmp = tempfile::tempdir().unwrap();
    let f = tmp.path().join("front");
    write_set(&f, 0);
    // The dissertation's scheme: base name + consecutive index, start + increment.
    for i in 0..12 {
        std::fs::rename(
            f.join(format!("front_{i:02}.png")),
            f.join(format!("img{}.png", i + 1)),
        )
        .unwrap();
    }
    // One head, `--out` a folder that does not exist yet: `<folder>/<head>.json`.
    let out_dir = format!("{}/models/", tmp.path().display());
    let out = tmp.path().join("models").join("front.json");
    let o = jig()
        .args(["calibrate", "--head", "front", "--images"])
        .arg(f.join("img*.png"))
        .args([
            "--base-name",
            "img",
            "--first",
            "1",
            "--last",
            "12",
            "--start",
            "4.5in",
            "--step",
            "0.25in",
        ])
        .args([
            "--model",
            "pinhole1d:1",
            "--method",
            "gauss-fit",
            "--quiet",
            "--out",
        ])
        .arg(&out_dir)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    let m = JigModel::from_json_file(&out).unwrap();
    assert_eq!(m.calibration.len(), 12);
    assert_eq!(m.valid_range.distance_max, 7.25);
    assert!(m.statistics.residual_sd < 0.001);
}

#[test]
fn calibrate_writes_every_model_and_the_report_or_none() {
    let tmp = tempfile::tempdir().unwrap();
    let (f, r) = (tmp.path().join("front"), tmp.path().join("rear"));
    write_table(&tmp.path().join("front.csv"), &write_set(&f, 0));
    write_table(&tmp.path().join("rear.csv"), &write_set(&r, 1));
    let out = tmp.path().join("models");
    // The report, the last output, cannot be written: its folder does not exist.
    let report = tmp.path().join("missing").join("report.html");
    let o = calibrate(
        &["--model", "poly:1", "--out"],
        &[
            (&f, &tmp.path().join("front.csv"), "front"),
            (&r, &tmp.path().join("rear.csv"), "rear"),
        ],
        &[out.to_str().unwrap(), "--report", report.to_str().unwrap()],
    );
    let (stdout, stderr) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{stdout}\n{stderr}");
    assert!(stderr.contains("report.html"), "{stderr}");
    let left: Vec<_> = std::fs::read_dir(&out).unwrap().collect();
    assert!(left.is_empty(), "no model file and no temporary: {left:?}");
}

#[test]
fn out_of_range_numbers_exit_2_with_the_range() {
    tool_checks::assert_out_of_range_exits_2(
        env!("CARGO_BIN_EXE_laserprof-jig"),
        &[
            (
                &["calibrate", "--jobs", "5000"][..],
                "0 (one per core) to 4096",
            ),
            (
                &["calibrate", "--band", "18446744073709551615"],
                "0..=100000",
            ),
            (&["calibrate", "--threshold", "NaN"], "finite"),
            (&["calibrate", "--row", "1000000"], "0..=999999"),
            (&["calibrate", "--width", "20000"], "0..=10000"),
            (&["calibrate", "--confidence", "1"], "(0, 1)"),
            (&["certify", "--confidence", "-0.5"], "(0, 1)"),
            (&["apply", "--pixel", "NaN"], "finite"),
            (&["laser-plane", "--pixel-sigma", "0"], "> 0"),
        ],
    );
}

#[test]
fn top_level_help_says_what_the_tool_is_for_with_examples() {
    tool_checks::assert_help_is_for_users(env!("CARGO_BIN_EXE_laserprof-jig"), "laserprof-jig");
}
