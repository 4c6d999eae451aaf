//! Thumbnails of chessboard photos with their detected corners drawn on them, for the HTML
//! reports: the corner order (first corner ringed, a polyline along the order), the
//! reprojection residual of each corner as a magnified vector, and the laser pixels a fit used.

use std::path::Path;

use base64::Engine;
use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_circle_mut, draw_hollow_circle_mut, draw_line_segment_mut};
use nalgebra::Vector2;

use crate::CameraError;
use crate::channel_image::decode_image_file;

/// Width of a report thumbnail in pixels (smaller photos are not enlarged).
pub const THUMBNAIL_WIDTH: u32 = 320;
/// A residual is drawn this many times its length, in thumbnail pixels: a 1 px reprojection
/// residual becomes a 20 px vector whatever the downscaling.
pub const RESIDUAL_SCALE: f64 = 20.0;

/// Colour of a corner in use.
pub const CORNER_COLOUR: Rgb<u8> = Rgb([0, 220, 0]);
/// Colour of a corner rejected as an outlier.
pub const OUTLIER_COLOUR: Rgb<u8> = Rgb([255, 0, 0]);
/// Colour of the first corner and the ring around it.
pub const FIRST_CORNER_COLOUR: Rgb<u8> = Rgb([255, 0, 255]);
/// Colour of a laser pixel used by a fit.
pub const LASER_COLOUR: Rgb<u8> = Rgb([255, 110, 0]);
const ORDER_COLOUR: Rgb<u8> = Rgb([255, 200, 0]);
const RESIDUAL_COLOUR: Rgb<u8> = Rgb([0, 200, 255]);

/// What to draw of one photo's detection, in the photo's pixel coordinates.
#[derive(Debug, Clone, Copy)]
pub struct CornerOverlay<'a> {
    /// Detected corners in detection order.
    pub corners: &'a [Vector2<f64>],
    /// Reprojection residual (projected - observed) of each corner, pixels; empty to draw none.
    pub residuals: &'a [[f64; 2]],
    /// Whether each corner was used; empty when all were.
    pub inlier: &'a [bool],
    /// Laser pixels a fit used, drawn under the corners; empty to draw none.
    pub laser: &'a [Vector2<f64>],
}

/// The photo downscaled to at most `width` pixels wide with `overlay` drawn on it (nothing
/// drawn when `overlay` is `None`, e.g. for a photo without a board). The order polyline goes
/// under the residual vectors, and the corner dots on top so each corner pixel shows its
/// marker colour.
pub fn detection_thumbnail(
    photo: &RgbImage,
    overlay: Option<CornerOverlay<'_>>,
    width: u32,
) -> RgbImage {
    let scale = (f64::from(width) / f64::from(photo.width().max(1))).min(1.0);
    let mut thumb = if scale < 1.0 {
        let w = (f64::from(photo.width()) * scale).round().max(1.0) as u32;
        let h = (f64::from(photo.height()) * scale).round().max(1.0) as u32;
        image::imageops::resize(photo, w, h, image::imageops::FilterType::Triangle)
    } else {
        photo.clone()
    };
    let Some(overlay) = overlay else {
        return thumb;
    };
    // Photo pixel centres are at integer coordinates, as in the thumbnail.
    let at = |p: &Vector2<f64>| ((p.x * scale) as f32, (p.y * scale) as f32);
    for p in overlay.laser {
        let (x, y) = at(p);
        let (u, v) = (x.round(), y.round());
        if u >= 0.0 && v >= 0.0 && (u as u32) < thumb.width() && (v as u32) < thumb.height() {
            thumb.put_pixel(u as u32, v as u32, LASER_COLOUR);
        }
    }
    for pair in overlay.corners.windows(2) {
        draw_line_segment_mut(&mut thumb, at(&pair[0]), at(&pair[1]), ORDER_COLOUR);
    }
    for (p, r) in overlay.corners.iter().zip(overlay.residuals) {
        let (x, y) = at(p);
        let tip = (
            x + (r[0] * RESIDUAL_SCALE) as f32,
            y + (r[1] * RESIDUAL_SCALE) as f32,
        );
        draw_line_segment_mut(&mut thumb, (x, y), tip, RESIDUAL_COLOUR);
    }
    for (i, p) in overlay.corners.iter().enumerate() {
        let (x, y) = at(p);
        let centre = (x.round() as i32, y.round() as i32);
        let colour = if i == 0 {
            draw_hollow_circle_mut(&mut thumb, centre, 5, FIRST_CORNER_COLOUR);
            FIRST_CORNER_COLOUR
        } else if overlay.inlier.get(i).copied().unwrap_or(true) {
            CORNER_COLOUR
        } else {
            OUTLIER_COLOUR
        };
        draw_filled_circle_mut(&mut thumb, centre, 1, colour);
    }
    thumb
}

/// Decodes a photo file and makes its [`detection_thumbnail`], [`THUMBNAIL_WIDTH`] wide.
///
/// # Errors
/// [`CameraError::Io`] when the file cannot be read, [`CameraError::ImageDecode`] when it
/// cannot be decoded.
pub fn thumbnail_of_file(
    path: &Path,
    overlay: Option<CornerOverlay<'_>>,
) -> Result<RgbImage, CameraError> {
    let photo = decode_image_file(path)?.to_rgb8();
    Ok(detection_thumbnail(&photo, overlay, THUMBNAIL_WIDTH))
}

/// The image as a `data:image/png;base64,...` URI for an `<img src>`.
///
/// # Errors
/// The PNG encoder's error (it writes to memory, so only for an image it cannot encode).
pub fn png_data_uri(img: &RgbImage) -> image::ImageResult<String> {
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)?;
    Ok(format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(png)
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grey(w: u32, h: u32) -> RgbImage {
        RgbImage::from_pixel(w, h, Rgb([100, 100, 100]))
    }

    #[test]
    fn corner_markers_sit_on_the_corner_pixels() {
        let corners = [
            Vector2::new(10.0, 10.0),
            Vector2::new(30.0, 12.0),
            Vector2::new(50.0, 40.0),
        ];
        let overlay = CornerOverlay {
            corners: &corners,
            residuals: &[[0.5, 0.0], [0.0, 0.5], [0.2, 0.2]],
            inlier: &[true, true, false],
            laser: &[Vector2::new(40.0, 30.0), Vector2::new(200.0, 30.0)],
        };
        // No downscaling: thumbnail pixels are photo pixels.
        let thumb = detection_thumbnail(&grey(64, 48), Some(overlay), 320);
        assert_eq!(thumb.dimensions(), (64, 48));
        assert_eq!(*thumb.get_pixel(10, 10), FIRST_CORNER_COLOUR);
        assert_eq!(*thumb.get_pixel(30, 12), CORNER_COLOUR);
        assert_eq!(*thumb.get_pixel(50, 40), OUTLIER_COLOUR);
        // The first corner's ring (radius 5) and the 20x residual of the second corner
        // (0.5 px down -> 10 px long).
        assert_eq!(*thumb.get_pixel(15, 10), FIRST_CORNER_COLOUR);
        assert_eq!(*thumb.get_pixel(30, 20), RESIDUAL_COLOUR);
        // A laser pixel on its pixel; one off the photo is not drawn (and does not panic).
        assert_eq!(*thumb.get_pixel(40, 30), LASER_COLOUR);
        // Away from every drawing the photo is untouched.
        assert_eq!(*thumb.get_pixel(60, 2), Rgb([100, 100, 100]));
    }

    #[test]
    fn a_large_photo_is_downscaled_and_corners_follow() {
        let corners = [Vector2::new(100.0, 50.0), Vector2::new(500.0, 300.0)];
        let overlay = CornerOverlay {
            corners: &corners,
            residuals: &[],
            inlier: &[],
            laser: &[],
        };
        let thumb = detection_thumbnail(&grey(640, 480), Some(overlay), 320);
        assert_eq!(thumb.dimensions(), (320, 240));
        assert_eq!(*thumb.get_pixel(50, 25), FIRST_CORNER_COLOUR);
        assert_eq!(*thumb.get_pixel(250, 150), CORNER_COLOUR);
        let bare = detection_thumbnail(&grey(640, 480), None, 320);
        assert!(bare.pixels().all(|p| *p == Rgb([100, 100, 100])));
    }

    #[test]
    fn the_data_uri_decodes_back_to_the_thumbnail() {
        let mut img = grey(8, 4);
        img.put_pixel(3, 2, Rgb([1, 2, 3]));
        let uri = png_data_uri(&img).unwrap();
        let data = uri.strip_prefix("data:image/png;base64,").unwrap();
        let png = base64::engine::general_purpose::STANDARD
            .decode(data)
            .unwrap();
        let back = image::load_from_memory(&png).unwrap().to_rgb8();
        assert_eq!(back, img);
    }
}
