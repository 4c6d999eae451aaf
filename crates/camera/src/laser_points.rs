//! Laser points: the laser line's pixels in an image (red minus green, every row), and their
//! back-projection onto a chessboard's plane (camera frame) for the laser-plane fit.

use std::path::{Path, PathBuf};

use nalgebra::{Vector2, Vector3};

use crate::CameraError;
use crate::board::BoardGeometry;
use crate::channel_image::{ChannelImage, ColourChannel, decode_image_file};
use crate::corners::{CornerOptions, find_corners};
use crate::intrinsics::estimate_pose;
use crate::pinhole::PinholeCamera;
use crate::plane::LaserPlane;
use crate::pose::Pose;

/// Laser pixels: in each row, the peak of `laser - background` (for a red line on a grey
/// board, the red channel minus the green), located by `laserprof-peak`'s Gaussian fit, kept
/// when its amplitude reaches `threshold` (0..1 of full scale).
pub fn laser_pixels(
    laser: &ChannelImage,
    background: &ChannelImage,
    threshold: f64,
) -> Vec<Vector2<f64>> {
    let opts = laserprof_peak::DetectorOptions {
        method: laserprof_peak::Method::GaussFit,
        threshold: Some(threshold),
        ..Default::default()
    };
    (0..laser.height)
        .filter_map(|v| {
            let row: Vec<f64> = (0..laser.width)
                .map(|u| {
                    let i = v * laser.width + u;
                    f64::from(laser.data[i]) - f64::from(background.data[i])
                })
                .collect();
            let found = laserprof_peak::detect(&row, &opts).ok()?;
            let p = found.peaks.first()?;
            Some(Vector2::new(p.location, v as f64))
        })
        .collect()
}

/// Back-projects laser pixels onto the board plane of a view; keeps the points that fall on the
/// board (within half a square of the outer corners) at least 3 px from any square's edge, where
/// the step in reflectance would bias the laser peak.
///
/// # Errors
/// [`CameraError::Calibration`] when a pixel cannot be undistorted.
pub fn board_points(
    camera: &PinholeCamera,
    pose: &Pose,
    board: &BoardGeometry,
    pixels: &[Vector2<f64>],
) -> Result<Vec<Vector3<f64>>, CameraError> {
    let n = pose.normal();
    let plane = LaserPlane::exact(n, n.dot(&pose.translation));
    let s = board.square;
    let (xmax, ymax) = (
        (board.size.cols - 1) as f64 * s,
        (board.size.rows - 1) as f64 * s,
    );
    let mut out = Vec::new();
    for p in pixels {
        let ray = camera.ray(p)?;
        let Some(x) = plane.intersect_ray(&ray) else {
            continue;
        };
        let b = pose.rotation.inverse() * (x - pose.translation);
        // Keep clear of the squares' edges, where the reflectance step biases the laser peak:
        // 3 px on the board, from the point's depth and the focal length.
        let clear = 3.0 * x.z / camera.fx();
        let edge_gap = |c: f64| {
            let f = (c / s).rem_euclid(1.0);
            f.min(1.0 - f) * s
        };
        if b.x > -0.5 * s
            && b.y > -0.5 * s
            && b.x < xmax + 0.5 * s
            && b.y < ymax + 0.5 * s
            && edge_gap(b.x) > clear
            && edge_gap(b.y) > clear
        {
            out.push(x);
        }
    }
    Ok(out)
}

/// What one image of the laser line on the chessboard gives: its corners, the board pose, the
/// laser pixels and their back-projections onto the board (the points the plane is fitted to).
#[derive(Debug, Clone, PartialEq)]
pub struct LaserView {
    /// Corner pixels, row-major as the board's object points.
    pub corners: Vec<Vector2<f64>>,
    /// Board -> camera, the camera fixed.
    pub pose: Pose,
    /// Laser pixels `(u, v)`, one per row where the line was found.
    pub pixels: Vec<Vector2<f64>>,
    /// The laser points on the board (camera frame), clear of the squares' edges.
    pub points: Vec<Vector3<f64>>,
}

impl LaserView {
    /// The pixels of [`LaserView::points`]: each point projects back onto the laser pixel it
    /// came from.
    pub fn plane_pixels(&self, camera: &PinholeCamera) -> Vec<Vector2<f64>> {
        self.points
            .iter()
            .filter_map(|x| camera.project(x))
            .collect()
    }
}

/// One image of the laser line on the chessboard: corners in the green channel, the board pose
/// from them, laser pixels from red minus green, back-projected onto the board plane.
///
/// # Errors
/// The image cannot be read, the board is not found, or the pose cannot be estimated.
pub fn laser_view_from_image(
    camera: &PinholeCamera,
    board: &BoardGeometry,
    path: &Path,
    threshold: f64,
    opts: &CornerOptions,
) -> Result<LaserView, CameraError> {
    let img = decode_image_file(path)?;
    let green = ChannelImage::from_dynamic(&img, ColourChannel::Green);
    let red = ChannelImage::from_dynamic(&img, ColourChannel::Red);
    let corners = find_corners(&green, board.size, opts)?;
    let pose = estimate_pose(camera, board, &corners)?;
    let pixels = laser_pixels(&red, &green, threshold);
    let points = board_points(camera, &pose, board, &pixels)?;
    Ok(LaserView {
        corners,
        pose,
        pixels,
        points,
    })
}

/// The laser points (camera frame) of one image of the laser line on the chessboard (the
/// `points` of [`laser_view_from_image`]).
///
/// # Errors
/// As [`laser_view_from_image`].
pub fn laser_points_from_image(
    camera: &PinholeCamera,
    board: &BoardGeometry,
    path: &Path,
    threshold: f64,
    opts: &CornerOptions,
) -> Result<Vec<Vector3<f64>>, CameraError> {
    laser_view_from_image(camera, board, path, threshold, opts).map(|v| v.points)
}

/// [`laser_view_from_image`] over many images (`rayon`), one result per image in input order.
pub fn laser_views_batch(
    camera: &PinholeCamera,
    board: &BoardGeometry,
    paths: &[PathBuf],
    threshold: f64,
    opts: &CornerOptions,
) -> Vec<Result<LaserView, CameraError>> {
    use rayon::prelude::*;
    paths
        .par_iter()
        .map(|p| laser_view_from_image(camera, board, p, threshold, opts))
        .collect()
}

/// Laser pixels (red minus green, every row) of one jig image with its known distance.
///
/// # Errors
/// The image cannot be read or decoded, or has no laser pixel.
pub fn jig_samples_from_image(
    path: &Path,
    distance: f64,
    threshold: f64,
) -> Result<Vec<(Vector2<f64>, f64)>, CameraError> {
    let img = decode_image_file(path)?;
    let red = ChannelImage::from_dynamic(&img, ColourChannel::Red);
    let green = ChannelImage::from_dynamic(&img, ColourChannel::Green);
    let px = laser_pixels(&red, &green, threshold);
    if px.is_empty() {
        return Err(CameraError::NoLaserPixel {
            path: path.to_path_buf(),
            threshold,
        });
    }
    Ok(px.into_iter().map(|p| (p, distance)).collect())
}
