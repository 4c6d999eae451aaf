//! Chessboards in real photographs: OpenCV's 13 classic left-camera samples (640x480 JPEG, a
//! printed 9x6 board with almost no white margin, held at up to ~45 degrees under uneven
//! light), with OpenCV's own corners for comparison (see `tests/data/README.md`).
#![allow(clippy::unwrap_used, clippy::panic)]

use std::path::{Path, PathBuf};

use laserprof_camera::{
    BoardGeometry, BoardSize, CalibrationOptions, ChannelImage, ColourChannel, CornerOptions,
    CornerOrder, LensModel, View, calibrate_intrinsics, estimate_pose, find_corners,
};
use nalgebra::Vector2;

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data")
}

/// OpenCV's corners: (image path, corners in OpenCV's order).
fn opencv_reference() -> Vec<(PathBuf, Vec<Vector2<f64>>)> {
    let text = std::fs::read_to_string(data_dir().join("opencv-left-corners.json")).unwrap();
    let value: serde_json::Value = serde_json::from_str(&text).unwrap();
    value["images"]
        .as_array()
        .unwrap()
        .iter()
        .map(|im| {
            let corners = im["corners"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| Vector2::new(p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
                .collect();
            (data_dir().join(im["image"].as_str().unwrap()), corners)
        })
        .collect()
}

const BOARD: BoardSize = BoardSize { cols: 9, rows: 6 };

fn corners_of(path: &Path, order: CornerOrder) -> Vec<Vector2<f64>> {
    let img = ChannelImage::open(path, ColourChannel::Luma).unwrap();
    let opts = CornerOptions {
        order,
        ..CornerOptions::default()
    };
    find_corners(&img, BOARD, &opts).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn every_board_is_found_in_opencv_order_within_half_a_pixel_of_opencv() {
    for (path, reference) in opencv_reference() {
        let ours = corners_of(&path, CornerOrder::Opencv);
        assert_eq!(ours.len(), 54);
        let worst = ours
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        assert!(
            worst < 0.5,
            "{}: worst corner {worst:.3} px from OpenCV's",
            path.display()
        );
        // The default order is the same corners, the first nearest the image origin.
        let default = corners_of(&path, CornerOrder::Laserprof);
        let same = (0..54).all(|k| (default[k] - ours[k]).norm() < 1e-9);
        let rotated = (0..54).all(|k| (default[k] - ours[53 - k]).norm() < 1e-9);
        assert!(same || rotated, "{}", path.display());
        assert!(default[0].norm() <= default[53].norm());
    }
}

fn view_rms(
    camera: &laserprof_camera::PinholeCamera,
    board: &BoardGeometry,
    c: &[Vector2<f64>],
) -> f64 {
    let pose = estimate_pose(camera, board, c).unwrap();
    let ss: f64 = board
        .object_points()
        .iter()
        .zip(c)
        .map(|(x, p)| (camera.project(&pose.apply(x)).unwrap() - p).norm_squared())
        .sum();
    (ss / c.len() as f64).sqrt()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

#[test]
fn per_view_reprojection_is_no_worse_than_opencvs_corners() {
    let reference = opencv_reference();
    let ours: Vec<Vec<Vector2<f64>>> = reference
        .iter()
        .map(|(p, _)| corners_of(p, CornerOrder::Opencv))
        .collect();
    let board = BoardGeometry {
        size: BOARD,
        square: 1.0,
    };
    let views: Vec<View> = ours
        .iter()
        .zip(&reference)
        .map(|(c, (p, _))| View {
            name: p.display().to_string(),
            corners: c.clone(),
        })
        .collect();
    let opts = CalibrationOptions {
        lens: LensModel::Opencv5,
        fixed: vec!["k3".into()],
        reject_outliers: false,
    };
    // Intrinsics fitted once, from our corners; each view's pose refitted to each corner set.
    let cal = calibrate_intrinsics(&views, &board, 640, 480, &opts).unwrap();
    let ours_rms: Vec<f64> = ours
        .iter()
        .map(|c| view_rms(&cal.camera, &board, c))
        .collect();
    let opencv_rms: Vec<f64> = reference
        .iter()
        .map(|(_, c)| view_rms(&cal.camera, &board, c))
        .collect();
    let (m_ours, m_opencv) = (median(ours_rms.clone()), median(opencv_rms.clone()));
    eprintln!(
        "per-view reprojection RMS, median over 13 views: ours {m_ours:.4} px, OpenCV's {m_opencv:.4} px\n ours {ours_rms:.3?}\n opencv {opencv_rms:.3?}"
    );
    assert!(
        m_ours <= m_opencv,
        "ours {m_ours:.4} px, OpenCV's {m_opencv:.4} px"
    );
}
