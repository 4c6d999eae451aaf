//! End-to-end tests of `corners`, `intrinsics` and `export` on sim chessboards, and their
//! errors on bad input.

// Test helpers outside #[test] functions may unwrap: a failure is a test failure.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::process::Command;

use laserprof_sim::chessboard::{
    Look, ViewEncoding, render_set, test_board_9x6, vga_test_camera, vga_test_poses,
};

fn tool(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_laserprof-jig"))
        .args(args)
        .output()
        .expect("run laserprof-jig")
}

fn write_views(dir: &Path, n: usize) -> Vec<String> {
    let k = vga_test_camera();
    let board = test_board_9x6();
    let range = vga_test_poses();
    let (files, _) = render_set(
        &k,
        &board,
        None,
        &Look::default(),
        &range,
        (n, 0),
        ViewEncoding::Png,
        5,
        &|| {},
    )
    .unwrap();
    files
        .into_iter()
        .map(|(name, bytes)| {
            let p = dir.join(name);
            std::fs::write(&p, bytes).unwrap();
            p.display().to_string()
        })
        .collect()
}

#[test]
fn corners_intrinsics_export_and_their_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let mut views = write_views(tmp.path(), 6);
    // A blank image and a corrupt file: reported, one record each, exit 1.
    let blank = tmp.path().join("blank.png");
    image::GrayImage::from_pixel(320, 240, image::Luma([128]))
        .save(&blank)
        .unwrap();
    let corrupt = tmp.path().join("corrupt.png");
    std::fs::write(&corrupt, b"not a png").unwrap();
    views.push(blank.display().to_string());
    views.push(corrupt.display().to_string());
    let corners = tmp.path().join("corners.json");
    let mut args = vec!["corners", "--board", "9x6", "-o", corners.to_str().unwrap()];
    args.extend(views.iter().map(String::as_str));
    let out = tool(&args);
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("blank.png") && stderr.contains("chessboard not found"),
        "{stderr}"
    );
    assert!(
        stderr.contains("corrupt.png") && stderr.contains("decode"),
        "{stderr}"
    );
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&corners).unwrap()).unwrap();
    let images = file["images"].as_array().unwrap();
    assert_eq!(images.len(), 8);
    assert!(
        images[..6]
            .iter()
            .all(|r| r["corners"].as_array().is_some_and(|c| c.len() == 54))
    );
    assert!(images[6]["corners"].is_null() && images[6]["error"].is_string());

    // Wrong board size: every image fails with the size seen and the size asked.
    let out = tool(&["corners", "--board", "8x6", &views[0]]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("9x6") && stderr.contains("8x6 asked") && stderr.contains("board size"),
        "{stderr}"
    );

    // Intrinsics from the corners file (the failed images are skipped: exit 1).
    let camera = tmp.path().join("camera.json");
    let report = tmp.path().join("camera.html");
    let out = tool(&[
        "intrinsics",
        "--corners",
        corners.to_str().unwrap(),
        "--board",
        "9x6",
        "--square",
        "20mm",
        "--out",
        camera.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
        "--cross-validate",
    ]);
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let cam: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&camera).unwrap()).unwrap();
    assert!((cam["fx"].as_f64().unwrap() - 620.0).abs() < 2.0, "{cam}");
    assert_eq!(cam["distortion"].as_array().unwrap().len(), 5);
    assert_eq!(cam["std"]["distortion"].as_array().unwrap().len(), 5);
    assert_eq!(cam["per_view_rms"].as_array().unwrap().len(), 6);
    assert!(cam["rms_px"].as_f64().unwrap() < 0.05);
    let html = std::fs::read_to_string(&report).unwrap();
    assert!(html.contains("<svg"));
    // A thumbnail for each of the 6 views and for the blank photo; the corrupt one cannot be
    // decoded, so it gets its reason and no image.
    assert_eq!(
        html.matches("<img alt=").count(),
        7,
        "one thumbnail per decodable photo"
    );
    assert_eq!(html.matches("src=\"data:image/png;base64,").count(), 7);
    for record in &images[6..] {
        let reason = record["error"].as_str().unwrap();
        assert!(
            html.contains(reason),
            "rejected photo's reason '{reason}' not in the report"
        );
    }
    assert!(html.contains("Rejected photos") && html.contains("no thumbnail"));
    // Thumbnails keep the report small: well under 150 kB per photo.
    assert!(html.len() < 8 * 150_000, "report is {} bytes", html.len());

    // Intrinsics from too few usable images: exit 2 with the reason.
    let intrinsics_of = |images: &[&str]| {
        let mut args = vec![
            "intrinsics",
            "--board",
            "9x6",
            "--square",
            "20mm",
            "--out",
            camera.to_str().unwrap(),
        ];
        args.extend_from_slice(images);
        tool(&args)
    };
    // Fewer than 3 views.
    let out = intrinsics_of(&[&views[0], &views[1]]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("found in 2 of 2 images") && stderr.contains("at least 3 views"),
        "{stderr}"
    );

    // No board in any image: says so first, and knows the image size from the files.
    let out = intrinsics_of(&[&views[6], &views[6], &views[6]]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("found in 0 of 3 images") && !stderr.contains("--image-size"),
        "{stderr}"
    );

    // Export to each format and back through export (import of the same): same numbers.
    for to in ["opencv", "ros", "mrcal"] {
        let f = tmp.path().join(format!("cam.{to}"));
        let out = tool(&[
            "export",
            camera.to_str().unwrap(),
            "--to",
            to,
            "-o",
            f.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let again = tool(&["export", f.to_str().unwrap(), "--to", to]);
        assert!(again.status.success());
        assert_eq!(
            String::from_utf8_lossy(&again.stdout),
            std::fs::read_to_string(&f).unwrap()
        );
    }
}
