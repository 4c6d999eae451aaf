//! Corner detection and corner files on rendered boards.

use super::*;

#[test]
fn corners_on_noisy_8bit_boards_are_within_005_px_rms() {
    let look = Look::default(); // noise 2 counts of 255, blur 0.8 px, vignetting 0.2
    let views = render_views(4, 11, &look);
    let board = BoardSize { cols: 9, rows: 6 };
    for method in [Refinement::Gradient, Refinement::Saddle] {
        let opts = CornerOptions {
            refinement: method,
            ..CornerOptions::default()
        };
        let mut all = Vec::new();
        for (img, truth) in &views {
            let found = find_corners(img, board, &opts).unwrap();
            assert_eq!(found.len(), 54);
            all.push(corner_rms(&found, truth));
        }
        let rms = (all.iter().map(|r| r * r).sum::<f64>() / all.len() as f64).sqrt();
        eprintln!("{method:?}: corner RMS {rms:.4} px per view {all:?}");
        assert!(rms <= 0.05, "{method:?} rms {rms}");
    }
}

#[test]
fn corners_are_ordered_row_major_right_handed_from_the_image_origin() {
    let views = render_views(3, 5, &Look::default());
    let board = BoardSize { cols: 9, rows: 6 };
    for (img, truth) in &views {
        let found = find_corners(img, board, &CornerOptions::default()).unwrap();
        // Either the truth order or its 180-degree rotation (the board is symmetric under it).
        let same = (0..54).all(|k| (found[k] - truth[k]).norm() < 0.5);
        let rotated = (0..54).all(|k| (found[k] - truth[53 - k]).norm() < 0.5);
        assert!(same || rotated);
        assert!(found[0].norm() <= found[53].norm());
    }
}

#[test]
fn wrong_board_size_and_partial_board_are_clear_errors() {
    let views = render_views(1, 3, &Look::default());
    let (img, truth) = &views[0];
    let err = find_corners(
        img,
        BoardSize { cols: 7, rows: 6 },
        &CornerOptions::default(),
    )
    .unwrap_err();
    assert!(
        err.to_string().contains("9x6") || err.to_string().contains("6x9"),
        "{err}"
    );
    // Blank out the right third of the board: the grid is incomplete.
    let mut cut = img.clone();
    let umin = truth.iter().map(|p| p.x).fold(f64::MAX, f64::min);
    let umax = truth.iter().map(|p| p.x).fold(f64::MIN, f64::max);
    let cut_at = (umin + 0.7 * (umax - umin)) as usize;
    for v in 0..cut.height {
        for u in cut_at..cut.width {
            cut.data[v * cut.width + u] = 0.35;
        }
    }
    let err = find_corners(
        &cut,
        BoardSize { cols: 9, rows: 6 },
        &CornerOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(err, crate::CameraError::BoardNotFound(_)), "{err}");
    // No board at all.
    let blank = ChannelImage {
        width: 200,
        height: 100,
        data: vec![0.5; 20000],
    };
    assert!(
        find_corners(
            &blank,
            BoardSize { cols: 9, rows: 6 },
            &CornerOptions::default()
        )
        .is_err()
    );
}

#[test]
#[ignore = "tuning study: cargo test -p laserprof-camera --lib corner_refinement_study -- --ignored --nocapture"]
fn corner_refinement_study() {
    let views = render_views(8, 11, &Look::default());
    let board = BoardSize { cols: 9, rows: 6 };
    for method in [Refinement::Gradient, Refinement::Saddle] {
        for window in [3.0, 5.0, 9.0] {
            for saddle_sigma in [0.0, 1.2, 2.0, 2.5] {
                if method == Refinement::Gradient && saddle_sigma > 0.0 {
                    continue;
                }
                let opts = CornerOptions {
                    refinement: method,
                    window: Some(window),
                    saddle_sigma,
                    ..CornerOptions::default()
                };
                let ss: f64 = views
                    .iter()
                    .map(|(img, truth)| {
                        corner_rms(&find_corners(img, board, &opts).unwrap(), truth).powi(2)
                    })
                    .sum();
                eprintln!(
                    "{method:?} window {window} sigma {saddle_sigma}: RMS {:.4} px",
                    (ss / views.len() as f64).sqrt()
                );
            }
        }
    }
}

#[test]
fn batch_corners_equal_sequential_and_mrgingham_files_read_back() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let views = render_views(3, 31, &Look::default());
    let mut paths = Vec::new();
    for (i, (img, _)) in views.iter().enumerate() {
        let p = dir.join(format!("v{i}.png"));
        let bytes: Vec<u8> = img.data.iter().map(|v| (v * 255.0).round() as u8).collect();
        image::GrayImage::from_raw(img.width as u32, img.height as u32, bytes)
            .unwrap()
            .save(&p)
            .unwrap();
        paths.push(p);
    }
    let board = BoardSize { cols: 9, rows: 6 };
    let opts = CornerOptions::default();
    let batch =
        crate::corners::find_corners_batch(&paths, board, ColourChannel::Luma, &opts, &|| {});
    let mut text = String::from("# filename x y level\n");
    for (p, r) in &batch {
        let seq =
            crate::corners::find_corners_in_file(p, board, ColourChannel::Luma, &opts).unwrap();
        assert_eq!(r.as_ref().unwrap(), &seq);
        for c in &seq.0 {
            text.push_str(&format!("{} {:?} {:?} 0\n", p.display(), c.x, c.y));
        }
    }
    text.push_str("missing.png - - -\n");
    let file = dir.join("corners.vnl");
    std::fs::write(&file, &text).unwrap();
    let back = corner_file::read_corners(&file, board).unwrap();
    assert_eq!(back.len(), 4);
    assert!(back[3].corners.is_none());
    assert_eq!(
        back[1].corners.as_ref().unwrap()[5],
        [
            batch[1].1.as_ref().unwrap().0[5].x,
            batch[1].1.as_ref().unwrap().0[5].y
        ]
    );
    // A file with a wrong count names the board.
    let bad = dir.join("bad.vnl");
    std::fs::write(&bad, "a.png 1 2 0\na.png 3 4 0\n").unwrap();
    let e = corner_file::read_corners(&bad, board).unwrap_err();
    assert!(
        e.to_string().contains("9x6") && e.to_string().contains("bad.vnl"),
        "{e}"
    );
    let bad = dir.join("bad2.vnl");
    std::fs::write(&bad, "a.png 1 nan 0\n").unwrap();
    let e = corner_file::read_corners(&bad, board).unwrap_err();
    assert!(e.to_string().contains(":1:"), "{e}");
}

#[test]
fn corners_on_16_bit_boards() {
    let look = Look {
        bit_depth: 16,
        noise_counts: 2.0 * 257.0,
        ..Look::default()
    };
    let views = render_views(1, 41, &look);
    let (img, truth) = &views[0];
    let found = find_corners(
        img,
        BoardSize { cols: 9, rows: 6 },
        &CornerOptions::default(),
    )
    .unwrap();
    let rms = corner_rms(&found, truth);
    assert!(rms <= 0.05, "16-bit rms {rms}");
}
