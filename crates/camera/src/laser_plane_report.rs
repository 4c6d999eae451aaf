//! A self-contained HTML report of a laser-plane fit: the plane and head frame, a map of the
//! radius standard uncertainty over the image, and a thumbnail of every photo with its corners
//! (order and magnified reprojection residuals, the board posed with the camera fixed) and the
//! laser pixels the plane used; rejected photos with the reason.

use std::fmt::Write;

use nalgebra::Vector2;

use crate::detection_drawing::{CornerOverlay, LASER_COLOUR, RESIDUAL_SCALE, THUMBNAIL_WIDTH};
use crate::head::PinholeHead;
use crate::intrinsics_report::{
    PhotoOutcome, ReportPhoto, html_escape, photo_figure, rejected_section,
};

/// What the report draws of one photo whose board or laser line was used.
#[derive(Debug, Clone, Default)]
pub struct PhotoDetection {
    /// The board's corners (none for a jig photo).
    pub corners: Vec<Vector2<f64>>,
    /// Reprojection residual of each corner, pixels (projected - observed).
    pub residuals: Vec<[f64; 2]>,
    /// The laser pixels the fit used.
    pub laser: Vec<Vector2<f64>>,
}

/// Cells of the uncertainty map along the image's width (the height follows the aspect).
pub const MAP_COLUMNS: usize = 48;

/// The radius standard uncertainty over the image: `(columns, rows, cell size in pixels, value
/// per cell row-major)`, `None` in a cell whose ray misses the laser plane; `None` when the
/// head has no frame (no radius without one).
pub type UncertaintyMap = (usize, usize, f64, Vec<Option<f64>>);

/// [`PinholeHead::radius_at`]'s standard uncertainty at the centre of each of a grid of cells
/// over the image, [`MAP_COLUMNS`] across; `None` when the head has no frame.
pub fn radius_uncertainty_map(head: &PinholeHead) -> Option<UncertaintyMap> {
    head.frame.as_ref()?;
    let (w, h) = (f64::from(head.camera.width), f64::from(head.camera.height));
    let cell = w / MAP_COLUMNS as f64;
    let rows = ((h / cell).round() as usize).max(1);
    let values = (0..rows)
        .flat_map(|j| (0..MAP_COLUMNS).map(move |i| (i, j)))
        .map(|(i, j)| {
            let px = Vector2::new((i as f64 + 0.5) * cell - 0.5, (j as f64 + 0.5) * cell - 0.5);
            head.radius_at(&px).ok().map(|r| r.u)
        })
        .collect();
    Some((MAP_COLUMNS, rows, cell, values))
}

/// The report. `plane_photos` are the laser-plane photos (a [`PhotoOutcome::View`] indexes
/// `plane_detections`), `jig_photos` the jig photos (indexing `jig_detections`); `unit` is
/// the head's length unit.
pub fn laser_plane_report(
    head: &PinholeHead,
    unit: &str,
    plane_photos: &[ReportPhoto],
    plane_detections: &[PhotoDetection],
    jig_photos: &[ReportPhoto],
    jig_detections: &[PhotoDetection],
) -> String {
    let mut h = String::new();
    let p = &head.plane;
    let camera_note = if p.camera_covariance.is_some() {
        "includes the camera's parameters, correlated with the plane"
    } else {
        "is the plane's and the head frame's only: the camera's own uncertainty is not included"
    };
    let _ = write!(
        h,
        "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>Laser plane</title>\
         <style>body{{font-family:sans-serif;margin:2em}}td,th{{padding:2px 8px;text-align:right}}</style></head><body>\
         <h1>Laser plane ({:?}, {}x{})</h1>\
         <p>Normal ({:.6}, {:.6}, {:.6}), distance {:.6} {unit} from the camera centre; {} points used, \
         {} rejected, residual SD {:.3e} {unit}. The uncertainty {camera_note}.</p>",
        head.camera.lens,
        head.camera.width,
        head.camera.height,
        p.normal.x,
        p.normal.y,
        p.normal.z,
        p.distance,
        p.n_points,
        p.n_rejected,
        p.residual_sd,
    );
    match &head.frame {
        Some(f) => {
            let _ = write!(
                h,
                "<p>Head frame from {} jig samples: RMS {:.6} {unit} (radius against the known distance).</p>",
                f.n_samples, f.rms
            );
        }
        None => h.push_str("<p>No head frame (no jig images): radii and their map need one.</p>"),
    }
    if let Some(map) = radius_uncertainty_map(head) {
        uncertainty_svg(&mut h, head, &map, unit);
    }
    let legend = format!(
        "Thumbnails {THUMBNAIL_WIDTH} px wide. Corners in green, the first corner ringed in magenta, a yellow \
         line along the corner order, the reprojection residual of each corner (board posed with the camera \
         fixed) in cyan, drawn {RESIDUAL_SCALE}x its length; the laser pixels the fit used in orange \
         (rgb{:?}).",
        LASER_COLOUR.0
    );
    photos_section(
        &mut h,
        "Laser-plane photos",
        &legend,
        plane_photos,
        plane_detections,
    );
    photos_section(
        &mut h,
        "Jig photos",
        "The laser pixels of each jig photo in orange.",
        jig_photos,
        jig_detections,
    );
    let all: Vec<ReportPhoto> = plane_photos.iter().chain(jig_photos).cloned().collect();
    rejected_section(&mut h, &all);
    h.push_str("</body></html>\n");
    h
}

/// The used photos of one kind with their overlays (nothing when none was used).
fn photos_section(
    h: &mut String,
    title: &str,
    legend: &str,
    photos: &[ReportPhoto],
    detections: &[PhotoDetection],
) {
    if !photos
        .iter()
        .any(|p| matches!(p.outcome, PhotoOutcome::View(_)))
    {
        return;
    }
    let _ = write!(
        h,
        "<h2>{}</h2><p>{}</p><div style=\"display:flex;flex-wrap:wrap;gap:8px\">",
        html_escape(title),
        html_escape(legend)
    );
    for photo in photos {
        let PhotoOutcome::View(v) = photo.outcome else {
            continue;
        };
        let detection = detections.get(v);
        let overlay = detection.map(|d| CornerOverlay {
            corners: &d.corners,
            residuals: &d.residuals,
            inlier: &[],
            laser: &d.laser,
        });
        let caption = match detection {
            Some(d) if !d.residuals.is_empty() => {
                let ss: f64 = d.residuals.iter().map(|r| r[0] * r[0] + r[1] * r[1]).sum();
                format!(
                    "{} (corner RMS {:.4} px, {} laser pixels)",
                    photo.path.display(),
                    (ss / d.residuals.len() as f64).sqrt(),
                    d.laser.len()
                )
            }
            Some(d) => format!("{} ({} laser pixels)", photo.path.display(), d.laser.len()),
            None => photo.path.display().to_string(),
        };
        photo_figure(h, photo, overlay, &caption);
    }
    h.push_str("</div>");
}

/// The map as an SVG heat map (dark blue lowest, yellow highest, grey where the ray misses the
/// plane) with its scale.
fn uncertainty_svg(h: &mut String, head: &PinholeHead, map: &UncertaintyMap, unit: &str) {
    let (cols, _, cell, values) = map;
    let finite = values.iter().flatten().copied().filter(|v| v.is_finite());
    let (lo, hi) = finite.fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
    let _ = write!(
        h,
        "<h2>Radius standard uncertainty over the image</h2><p>At the centre of each {cell:.1} px cell, \
         the radius standard uncertainty of a laser point seen there (pixel noise {} px included): \
         from {lo:.3e} {unit} (dark blue) to {hi:.3e} {unit} (yellow); grey where the pixel's ray does not \
         meet the laser plane in front of the camera.</p>",
        head.pixel_sigma
    );
    let scale = 640.0 / f64::from(head.camera.width);
    let (w, ht) = (
        f64::from(head.camera.width) * scale,
        f64::from(head.camera.height) * scale,
    );
    let _ = write!(
        h,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w:.0}\" height=\"{:.0}\">",
        ht + 30.0
    );
    let side = cell * scale;
    for (k, v) in values.iter().enumerate() {
        let (i, j) = (k % cols, k / cols);
        let fill = match v {
            Some(u) if hi > lo => heat_colour((u - lo) / (hi - lo)),
            Some(_) => heat_colour(0.0),
            None => "#bbbbbb".to_string(),
        };
        let _ = write!(
            h,
            "<rect x=\"{:.2}\" y=\"{:.2}\" width=\"{:.2}\" height=\"{:.2}\" fill=\"{fill}\"/>",
            i as f64 * side,
            j as f64 * side,
            side + 0.05,
            side + 0.05
        );
    }
    for k in 0..=10 {
        let _ = write!(
            h,
            "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"20\" height=\"10\" fill=\"{}\"/>",
            f64::from(k) * 20.0,
            ht + 8.0,
            heat_colour(f64::from(k) / 10.0)
        );
    }
    let _ = write!(
        h,
        "<text x=\"230\" y=\"{:.1}\" font-size=\"11\">{lo:.3e} to {hi:.3e} {unit}</text></svg>",
        ht + 17.0
    );
}

/// A colour from dark blue (0) through green to yellow (1).
fn heat_colour(t: f64) -> String {
    let t = t.clamp(0.0, 1.0);
    let r = (255.0 * (1.5 * t - 0.5).clamp(0.0, 1.0)) as u8;
    let g = (40.0 + 200.0 * t) as u8;
    let b = (140.0 * (1.0 - t)) as u8;
    format!("#{r:02x}{g:02x}{b:02x}")
}

#[cfg(test)]
mod tests {
    use base64::Engine;
    use nalgebra::Vector3;

    use super::*;
    use crate::head::HeadFrame;
    use crate::plane::LaserPlane;
    use crate::{LensModel, PinholeCamera};

    /// A 160x120 head whose laser plane `x = 50` is seen on the right of the image only.
    fn head() -> PinholeHead {
        let camera = PinholeCamera::new(
            160,
            120,
            LensModel::Opencv5,
            [150.0, 150.0, 79.5, 59.5],
            &[-0.1, 0.01, 0.0, 0.0, 0.0],
        )
        .unwrap();
        let mut plane = LaserPlane::exact(Vector3::x(), 50.0);
        plane.covariance = [[1e-6, 0.0, 0.0], [0.0, 1e-6, 0.0], [0.0, 0.0, 1e-2]];
        PinholeHead {
            camera,
            camera_std: Vec::new(),
            plane,
            frame: Some(HeadFrame {
                radial: Vector3::z(),
                offset: 100.0,
                covariance: [[1e-8, 0.0], [0.0, 1e-4]],
                rms: 0.0,
                n_samples: 3,
            }),
            pixel_sigma: 0.05,
        }
    }

    fn first_thumbnail(html: &str) -> image::RgbImage {
        let start = html.find("data:image/png;base64,").unwrap() + 22;
        let end = start + html[start..].find('"').unwrap();
        let png = base64::engine::general_purpose::STANDARD
            .decode(&html[start..end])
            .unwrap();
        image::load_from_memory(&png).unwrap().to_rgb8()
    }

    #[test]
    fn the_map_is_the_radius_uncertainty_where_rays_meet_the_plane() {
        let head = head();
        let (cols, rows, cell, values) = radius_uncertainty_map(&head).unwrap();
        assert_eq!((cols, rows), (MAP_COLUMNS, 36));
        // Left of the principal point the rays go away from the plane x = 50.
        assert!(values[18 * cols].is_none());
        let (i, j) = (40, 10);
        let px = Vector2::new((i as f64 + 0.5) * cell - 0.5, (j as f64 + 0.5) * cell - 0.5);
        let u = values[j * cols + i].unwrap();
        assert_eq!(u, head.radius_at(&px).unwrap().u);
        // Farther out along the plane (nearer the image centre) the radius is less certain.
        assert!(values[18 * cols + 26].unwrap() > values[18 * cols + 47].unwrap());
        let no_frame = PinholeHead {
            frame: None,
            ..head
        };
        assert!(radius_uncertainty_map(&no_frame).is_none());
    }

    #[test]
    fn the_report_shows_every_photo_its_laser_pixels_and_the_rejected_reason() {
        let dir = tempfile::tempdir().unwrap();
        let used = dir.path().join("laser0.png");
        image::RgbImage::from_pixel(160, 120, image::Rgb([90, 90, 90]))
            .save(&used)
            .unwrap();
        let rejected = dir.path().join("laser1.png");
        image::RgbImage::from_pixel(160, 120, image::Rgb([90, 90, 90]))
            .save(&rejected)
            .unwrap();
        let detection = PhotoDetection {
            corners: vec![Vector2::new(20.0, 20.0), Vector2::new(40.0, 20.0)],
            residuals: vec![[0.03, 0.04], [0.0, 0.0]],
            laser: vec![Vector2::new(100.0, 60.0)],
        };
        let photos = [
            ReportPhoto {
                path: used,
                outcome: PhotoOutcome::View(0),
            },
            ReportPhoto {
                path: rejected,
                outcome: PhotoOutcome::Rejected("chessboard not found: saw 3 X-junctions".into()),
            },
        ];
        let html = laser_plane_report(&head(), "mm", &photos, &[detection], &[], &[]);
        assert_eq!(html.matches("<img ").count(), 2);
        assert!(html.contains("laser1.png: chessboard not found: saw 3 X-junctions"));
        assert!(html.contains("corner RMS 0.0354 px, 1 laser pixels"));
        assert!(html.contains("the camera's own uncertainty is not included"));
        // The used photo's thumbnail (not downscaled) has the laser pixel on its pixel.
        assert_eq!(*first_thumbnail(&html).get_pixel(100, 60), LASER_COLOUR);
        // One heat-map cell per map cell, plus the 11 of the colour scale.
        let cells = MAP_COLUMNS * 36;
        assert_eq!(html.matches("<rect ").count(), cells + 11);
    }
}
