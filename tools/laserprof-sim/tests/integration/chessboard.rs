//! End-to-end test of `laserprof-sim chessboard`.

// Test helpers may unwrap: a failure is a test failure.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

#[test]
fn chessboard_set_with_truth_and_its_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("set");
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_laserprof-sim"))
            .args(args)
            .output()
            .unwrap()
    };
    let o = run(&[
        "chessboard",
        "--camera",
        "front",
        "--views",
        "2",
        "--laser-views",
        "1",
        "--format",
        "jpg",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("truth.json")).unwrap()).unwrap();
    assert_eq!(truth["unit"], "in");
    assert_eq!(truth["views"].as_array().unwrap().len(), 2);
    assert_eq!(
        truth["laser_views"][0]["corners"].as_array().unwrap().len(),
        54
    );
    assert!(truth["laser"]["normal"].is_array());
    let img = image::open(out.join("laser_00.jpg")).unwrap();
    assert_eq!((img.width(), img.height()), (1024, 768));
    assert!(out.join("board_01.jpg").exists());
    // The test camera has no laser; 16-bit JPEG and a bad board are usage errors.
    for bad in [
        vec!["chessboard", "--camera", "test", "--laser-views", "1"],
        vec![
            "chessboard",
            "--camera",
            "test",
            "--bit-depth",
            "16",
            "--format",
            "jpg",
            "--views",
            "1",
        ],
        vec!["chessboard", "--camera", "test", "--board", "9by6"],
        vec!["chessboard", "--camera", "nikon"],
        vec!["chessboard", "--camera", "test", "--max-tilt-deg", "0"],
    ] {
        let mut a = bad.clone();
        a.extend(["--out", out.to_str().unwrap()]);
        let o = run(&a);
        assert_eq!(o.status.code(), Some(2), "{bad:?}");
        assert!(!o.stderr.is_empty());
    }
}
