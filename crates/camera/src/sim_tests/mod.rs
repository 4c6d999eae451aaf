//! Tests of the camera crate against `laserprof-sim` chessboards and jig heads (ground truth by
//! simulation), with the helpers they share.

mod corners;
mod hard_boards;
mod head;
mod intrinsics;
mod joint;

use laserprof_sim::camera::{Camera, Intrinsics};
use laserprof_sim::chessboard::{self, Board, Look, PoseRange};
use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::*;

pub(crate) fn sim_intrinsics() -> Intrinsics {
    chessboard::vga_test_camera()
}

pub(crate) fn sim_board() -> Board {
    chessboard::test_board_9x6()
}

pub(crate) fn sim_range() -> PoseRange {
    chessboard::vga_test_poses()
}

/// `n` random board poses of the test rig, drawn from `rng`.
fn sim_poses(n: usize, rng: &mut ChaCha8Rng) -> Vec<laserprof_sim::camera::CameraPose> {
    chessboard::random_poses(&sim_intrinsics(), &sim_board(), &sim_range(), None, n, rng).unwrap()
}

/// Renders `n` views; returns (image, true corners) per view.
pub(crate) fn render_views(
    n: usize,
    seed: u64,
    look: &Look,
) -> Vec<(ChannelImage, Vec<Vector2<f64>>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let poses = sim_poses(n, &mut rng);
    poses
        .into_iter()
        .map(|pose| {
            let cam = Camera {
                intrinsics: sim_intrinsics(),
                pose,
            };
            let v = chessboard::render_view(&cam, &sim_board(), None, look, &mut rng).unwrap();
            let truth = v.corners.iter().map(|c| Vector2::new(c[0], c[1])).collect();
            (
                ChannelImage::from_dynamic(&v.image, ColourChannel::Luma),
                truth,
            )
        })
        .collect()
}

/// RMS distance from found corners to the truth, matching each to the nearest true corner.
pub(crate) fn corner_rms(found: &[Vector2<f64>], truth: &[Vector2<f64>]) -> f64 {
    let ss: f64 = found
        .iter()
        .map(|f| {
            truth
                .iter()
                .map(|t| (f - t).norm_squared())
                .fold(f64::MAX, f64::min)
        })
        .sum();
    (ss / found.len() as f64).sqrt()
}

/// The library camera equal to a sim camera's intrinsics.
pub(crate) fn library_camera(k: &Intrinsics) -> PinholeCamera {
    PinholeCamera::new(
        k.width,
        k.height,
        LensModel::Opencv5,
        k.focal_and_principal(),
        &k.distortion.opencv(),
    )
    .unwrap()
}
