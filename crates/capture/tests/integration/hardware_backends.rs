//! The hardware backends through the crate's public `open`, on a machine without the device
//! named: clear errors, never a panic. Built only with the `v4l` and `kamera` features (CI's
//! test build has both).
#![cfg(all(feature = "v4l", feature = "kamera", target_os = "linux"))]
#![allow(clippy::expect_used, clippy::panic)] // test helpers: a failure is the test's verdict

use laserprof_capture::{CaptureError, SourceSpec, open};

fn open_error(text: &str) -> CaptureError {
    let spec = SourceSpec::parse(text).expect("the source text parses");
    match open(&spec) {
        Ok(source) => panic!("{text} opened {:?}", source.info()),
        Err(err) => err,
    }
}

#[test]
fn a_v4l_path_without_a_device_names_the_path() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let missing = dir.path().join("video42");
    let text = format!("v4l:{},format=GREY,exposure=2000", missing.display());
    let err = open_error(&text);
    assert!(
        matches!(&err, CaptureError::NoCameraAt { device } if *device == missing.display().to_string()),
        "{err:?}"
    );
}

#[test]
fn a_v4l_setting_out_of_range_names_the_key_before_any_device_is_touched() {
    let err = open_error("v4l:/dev/video0,bits=24").to_string();
    assert_eq!(
        err,
        "source `v4l:/dev/video0,bits=24`: bits `24` is not a bit depth in 1..=16"
    );
}

#[test]
fn kamera_names_the_backend_to_use_for_another_camera() {
    let err = open_error("kamera:2").to_string();
    assert!(err.contains("v4l:/dev/videoN"), "{err}");
}
