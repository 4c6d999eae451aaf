//! Boards as real photographs show them, rendered: no white margin on dark, mid-grey or white
//! backgrounds, outer squares cut by the frame, strong tilt, blur, uneven light, JPEG, small
//! images, other board sizes, and a second chessboard-like pattern in the scene.

use laserprof_sim::camera::{BrownConrady, CameraPose};
use nalgebra::{Rotation3, Unit, Vector3};

use super::*;

/// A view of `board` centred `depth` in front of the camera (offset `shift` in the camera's x,
/// y), tilted `tilt_deg` about the axis at `axis_deg` in the image plane, rolled `roll_deg`.
fn pose(
    board: &Board,
    depth: f64,
    shift: (f64, f64),
    tilt_deg: f64,
    axis_deg: f64,
    roll_deg: f64,
) -> CameraPose {
    let a = axis_deg.to_radians();
    let axis = Unit::new_normalize(Vector3::new(a.cos(), a.sin(), 0.0));
    let rotation = Rotation3::from_axis_angle(&axis, tilt_deg.to_radians())
        * Rotation3::from_axis_angle(&Vector3::z_axis(), roll_deg.to_radians());
    CameraPose {
        rotation: *rotation.matrix(),
        translation: Vector3::new(shift.0, shift.1, depth) - rotation * board.centre(),
    }
}

/// Renders one view; (image, true corners).
fn render(
    intrinsics: &Intrinsics,
    board: &Board,
    pose: CameraPose,
    look: &Look,
) -> (ChannelImage, Vec<Vector2<f64>>) {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let cam = Camera {
        intrinsics: *intrinsics,
        pose,
    };
    let v = chessboard::render_view(&cam, board, None, look, &mut rng).unwrap();
    let truth: Vec<Vector2<f64>> = v.corners.iter().map(|c| Vector2::new(c[0], c[1])).collect();
    let w = f64::from(intrinsics.width);
    let h = f64::from(intrinsics.height);
    assert!(
        truth
            .iter()
            .all(|p| p.x > 2.0 && p.y > 2.0 && p.x < w - 3.0 && p.y < h - 3.0),
        "every inner corner must be in view"
    );
    (
        ChannelImage::from_dynamic(&v.image, ColourChannel::Luma),
        truth,
    )
}

fn no_margin(cols: usize, rows: usize, square: f64) -> Board {
    Board {
        cols,
        rows,
        square,
        margin: 0.0,
    }
}

/// Noise-free look on a background of `background`.
fn clean(background: f64) -> Look {
    Look {
        background,
        noise_counts: 0.0,
        ..Look::default()
    }
}

fn found_rms(img: &ChannelImage, board: &Board, truth: &[Vector2<f64>], case: &str) -> f64 {
    let size = BoardSize {
        cols: board.cols,
        rows: board.rows,
    };
    let found = find_corners(img, size, &CornerOptions::default())
        .unwrap_or_else(|e| panic!("{case}: {e}"));
    assert_eq!(found.len(), size.count());
    let rms = corner_rms(&found, truth);
    println!("{case}: corner RMS {rms:.4} px");
    rms
}

#[test]
fn boards_without_margin_on_any_background_and_cut_by_the_frame_are_found() {
    let k = sim_intrinsics();
    let board = no_margin(9, 6, 20.0);
    for background in [0.03, 0.35, 0.9] {
        // Whole board in view, its outer squares running into the background.
        let (img, truth) = render(
            &k,
            &board,
            pose(&board, 400.0, (0.0, 0.0), 25.0, 30.0, 10.0),
            &clean(background),
        );
        let rms = found_rms(&img, &board, &truth, "case");
        assert!(rms <= 0.03, "background {background}: rms {rms}");
        // So close that the frame cuts the outer squares on every side.
        let (img, truth) = render(
            &k,
            &board,
            pose(&board, 185.0, (0.0, 0.0), 8.0, 0.0, 0.0),
            &clean(background),
        );
        let rms = found_rms(&img, &board, &truth, "case");
        assert!(
            rms <= 0.03,
            "cut by the frame, background {background}: rms {rms}"
        );
    }
}

#[test]
fn tilted_blurred_unevenly_lit_boards_are_found_to_003_px() {
    let k = sim_intrinsics();
    let board = no_margin(9, 6, 20.0);
    // Strong tilt, about the vertical and about a diagonal.
    for (tilt, axis) in [(45.0, 90.0), (45.0, 45.0), (60.0, 90.0), (60.0, 45.0)] {
        let (img, truth) = render(
            &k,
            &board,
            pose(&board, 330.0, (0.0, 0.0), tilt, axis, 0.0),
            &clean(0.35),
        );
        let rms = found_rms(&img, &board, &truth, &format!("tilt {tilt} about {axis}"));
        assert!(rms <= 0.03, "tilt {tilt} about {axis} deg: rms {rms}");
    }
    // Defocus blur sigma 1.5 px, strong vignetting.
    let look = Look {
        blur_px: 1.5,
        vignetting: 0.6,
        ..clean(0.2)
    };
    let (img, truth) = render(
        &k,
        &board,
        pose(&board, 420.0, (-20.0, 10.0), 35.0, 120.0, -20.0),
        &look,
    );
    let rms = found_rms(&img, &board, &truth, "blur");
    assert!(rms <= 0.03, "blur 1.5 px: rms {rms}");
    // A lighting gradient: the right of the image three times as bright as the left.
    let (mut img, truth) = render(
        &k,
        &board,
        pose(&board, 400.0, (0.0, 0.0), 30.0, 60.0, 5.0),
        &clean(0.35),
    );
    for v in 0..img.height {
        for u in 0..img.width {
            let gain = 0.3 + 0.7 * u as f32 / img.width as f32;
            img.data[v * img.width + u] *= gain;
        }
    }
    let rms = found_rms(&img, &board, &truth, "gradient");
    assert!(rms <= 0.03, "lighting gradient: rms {rms}");
}

#[test]
fn small_images_other_board_sizes_and_jpeg_are_found() {
    let small = Intrinsics {
        fx: 310.0,
        fy: 308.0,
        cx: 160.5,
        cy: 119.0,
        distortion: BrownConrady {
            k1: -0.12,
            k2: 0.03,
            p1: 0.0,
            p2: 0.0,
            k3: 0.0,
        },
        width: 320,
        height: 240,
    };
    let board = no_margin(7, 5, 20.0);
    let (img, truth) = render(
        &small,
        &board,
        pose(&board, 280.0, (0.0, 0.0), 30.0, 20.0, 8.0),
        &clean(0.3),
    );
    let rms = found_rms(&img, &board, &truth, "case");
    assert!(rms <= 0.03, "7x5 at 320x240: rms {rms}");
    let board = no_margin(11, 8, 15.0);
    let (img, truth) = render(
        &sim_intrinsics(),
        &board,
        pose(&board, 380.0, (0.0, 0.0), 30.0, 100.0, -12.0),
        &clean(0.1),
    );
    let rms = found_rms(&img, &board, &truth, "case");
    assert!(rms <= 0.03, "11x8: rms {rms}");
    // JPEG at quality 60 of a noisy 8-bit view: found, within 0.1 px (blocking is not noise-free).
    let board = no_margin(9, 6, 20.0);
    let (img, truth) = render(
        &sim_intrinsics(),
        &board,
        pose(&board, 420.0, (0.0, 0.0), 40.0, 0.0, 15.0),
        &Look {
            background: 0.3,
            ..Look::default()
        },
    );
    let bytes: Vec<u8> = img.data.iter().map(|v| (v * 255.0).round() as u8).collect();
    let grey = image::GrayImage::from_raw(img.width as u32, img.height as u32, bytes).unwrap();
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 60)
        .encode_image(&grey)
        .unwrap();
    let decoded = image::load_from_memory(&jpeg).unwrap();
    let img = ChannelImage::from_dynamic(&decoded, ColourChannel::Luma);
    let rms = found_rms(&img, &board, &truth, "case");
    assert!(rms <= 0.1, "JPEG q60: rms {rms}");
}

#[test]
fn a_second_chessboard_like_pattern_in_the_scene_is_not_taken_for_the_board() {
    let k = sim_intrinsics();
    let board = no_margin(9, 6, 16.0);
    let (mut img, truth) = render(
        &k,
        &board,
        pose(&board, 420.0, (40.0, 30.0), 25.0, 30.0, 5.0),
        &clean(0.35),
    );
    // A 5x4-square checker (4x3 inner corners) in the top-left of the background.
    let (u0, v0, s) = (20usize, 20usize, 18usize);
    for v in v0..v0 + 4 * s {
        for u in u0..u0 + 5 * s {
            let dark = ((u - u0) / s + (v - v0) / s) % 2 == 0;
            img.data[v * img.width + u] = if dark { 0.1 } else { 0.9 };
        }
    }
    let rms = found_rms(&img, &board, &truth, "case");
    assert!(rms <= 0.03, "rms {rms}");
}
