//! A chessboard view that ends early is an error naming "truncated" (what `laserprof-jig
//! corners` and `intrinsics` report for it), in every format `image` decodes here: JPEG alone
//! would otherwise decode padded, as if whole.
#![allow(clippy::unwrap_used)]

use std::io::Cursor;
use std::path::{Path, PathBuf};

use laserprof_camera::corners::find_corners_batch;
use laserprof_camera::{BoardSize, ColourChannel, CornerOptions};

/// A shipped chessboard view, read only.
fn shipped_view() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../calib-data/chessboard/front/board_00.jpg")
}

#[test]
fn cut_views_are_errors_naming_truncated_and_the_whole_view_reads() {
    let dir = tempfile::tempdir().unwrap();
    let jpeg = std::fs::read(shipped_view()).unwrap();
    let view = image::load_from_memory(&jpeg).unwrap();
    let mut encoded = vec![("view.jpg", jpeg)];
    for (name, format) in [
        ("view.png", image::ImageFormat::Png),
        ("view.bmp", image::ImageFormat::Bmp),
        ("view.tif", image::ImageFormat::Tiff),
    ] {
        let mut bytes = Cursor::new(Vec::new());
        view.write_to(&mut bytes, format).unwrap();
        encoded.push((name, bytes.into_inner()));
    }
    let mut paths = vec![dir.path().join("view.jpg")];
    std::fs::write(&paths[0], &encoded[0].1).unwrap();
    for (name, bytes) in &encoded {
        for cut in [0.3, 0.6, 0.99] {
            let path = dir
                .path()
                .join(format!("cut{:02}_{name}", (cut * 100.0) as u32));
            std::fs::write(&path, &bytes[..(cut * bytes.len() as f64) as usize]).unwrap();
            paths.push(path);
        }
    }
    let board: BoardSize = "9x6".parse().unwrap();
    let records = find_corners_batch(
        &paths,
        board,
        ColourChannel::Luma,
        &CornerOptions::default(),
        &|| {},
    );
    assert_eq!(records.len(), paths.len());
    let (whole, found) = &records[0];
    assert!(
        found.is_ok(),
        "{}: {:?}",
        whole.display(),
        found.as_ref().err()
    );
    for (path, found) in &records[1..] {
        let message = found
            .as_ref()
            .err()
            .map(ToString::to_string)
            .unwrap_or_default();
        let name = path.file_name().unwrap().to_str().unwrap();
        assert!(
            message.contains(name) && message.contains("truncated"),
            "{name}: {message:?}"
        );
    }
}
