//! A self-contained HTML report of an intrinsic calibration (inline SVG).

use std::fmt::Write;
use std::path::PathBuf;

use crate::View;
use crate::cross_validation::CrossValidation;
use crate::detection_drawing::{
    CornerOverlay, RESIDUAL_SCALE, THUMBNAIL_WIDTH, png_data_uri, thumbnail_of_file,
};
use crate::intrinsics::CameraCalibration;

/// One photo offered to the calibration, for the report's thumbnails.
#[derive(Debug, Clone)]
pub struct ReportPhoto {
    /// The photo file, read again for its thumbnail.
    pub path: PathBuf,
    /// What became of it.
    pub outcome: PhotoOutcome,
}

/// Whether a photo became a calibration view.
#[derive(Debug, Clone)]
pub enum PhotoOutcome {
    /// Used as the view of this index in the calibration.
    View(usize),
    /// Not used, and the detector's reason.
    Rejected(String),
}

/// The report: parameters with standard deviations, per-view RMS, a residual scatter (rejected
/// corners in red), the cross-validation when given, and a thumbnail of every photo in
/// `photos` with its corners (order and magnified residuals; `views` are the observed
/// corners `cal` was fitted to) or, for a rejected photo, the detector's reason.
pub fn intrinsics_report(
    cal: &CameraCalibration,
    cv: Option<&CrossValidation>,
    views: &[View],
    photos: &[ReportPhoto],
) -> String {
    let mut h = String::new();
    let names = cal.camera.lens.param_names();
    let _ = write!(
        h,
        "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>Camera calibration</title>\
         <style>body{{font-family:sans-serif;margin:2em}}td,th{{padding:2px 8px;text-align:right}}</style></head><body>\
         <h1>Camera calibration ({:?}, {}x{})</h1><p>{} views, {} residuals, {} free parameters, {} corners rejected. \
         RMS {:.4} px, sigma {:.4} px, worst corner {:.4} px (view {}, corner {}).</p>\
         <h2>Parameters</h2><table><tr><th>name</th><th>value</th><th>std</th></tr>",
        cal.camera.lens,
        cal.camera.width,
        cal.camera.height,
        cal.poses.len(),
        cal.n_residuals,
        cal.n_free,
        cal.rejected,
        cal.rms_px,
        cal.sigma_px,
        cal.worst.residual_px,
        cal.worst.view,
        cal.worst.corner
    );
    for (i, n) in names.iter().enumerate() {
        let _ = write!(
            h,
            "<tr><td>{n}</td><td>{:.6}</td><td>{:.2e}</td></tr>",
            cal.camera.params[i], cal.std[i]
        );
    }
    h.push_str("</table><h2>Per-view RMS (px)</h2><table><tr><th>view</th><th>RMS</th></tr>");
    for (name, r) in cal.view_names.iter().zip(&cal.per_view_rms) {
        let _ = write!(h, "<tr><td>{}</td><td>{r:.4}</td></tr>", html_escape(name));
    }
    h.push_str("</table><h2>Residuals (px)</h2>");
    let lim = cal
        .residuals
        .iter()
        .flatten()
        .map(|e| e[0].abs().max(e[1].abs()))
        .fold(1e-9, f64::max);
    let _ = write!(
        h,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"420\" height=\"420\" viewBox=\"-210 -210 420 420\">\
        <rect x=\"-200\" y=\"-200\" width=\"400\" height=\"400\" fill=\"none\" stroke=\"#888\"/>\
        <line x1=\"-200\" y1=\"0\" x2=\"200\" y2=\"0\" stroke=\"#ccc\"/><line x1=\"0\" y1=\"-200\" x2=\"0\" y2=\"200\" stroke=\"#ccc\"/>\
        <text x=\"-200\" y=\"-203\" font-size=\"10\">±{lim:.3} px</text>"
    );
    for (v, rs) in cal.residuals.iter().enumerate() {
        for (c, e) in rs.iter().enumerate() {
            let colour = if cal.inlier[v][c] {
                "#1f77b4"
            } else {
                "#d62728"
            };
            let _ = write!(
                h,
                "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"1.5\" fill=\"{colour}\"/>",
                e[0] / lim * 200.0,
                e[1] / lim * 200.0
            );
        }
    }
    h.push_str("</svg>");
    if let Some(cv) = cv {
        let _ = write!(
            h,
            "<h2>Cross-validation</h2><p>Even views vs odd views: projection difference over the image RMS {:.4} px, max {:.4} px. \
             fx {:.3} vs {:.3}, cx {:.3} vs {:.3}, cy {:.3} vs {:.3}.</p>",
            cv.rms_difference_px,
            cv.max_difference_px,
            cv.first.camera.fx(),
            cv.second.camera.fx(),
            cv.first.camera.cx(),
            cv.second.camera.cx(),
            cv.first.camera.cy(),
            cv.second.camera.cy()
        );
    }
    photo_section(&mut h, cal, views, photos);
    h.push_str("</body></html>\n");
    h
}

/// The thumbnails: accepted photos with their overlay, then rejected ones with the reason.
fn photo_section(h: &mut String, cal: &CameraCalibration, views: &[View], photos: &[ReportPhoto]) {
    if photos.is_empty() {
        return;
    }
    let _ = write!(
        h,
        "<h2>Detections</h2><p>Thumbnails {THUMBNAIL_WIDTH} px wide. Corners in green (outliers \
         red), the first corner ringed in magenta, a yellow line along the corner order; the \
         reprojection residual of each corner in cyan, drawn {RESIDUAL_SCALE}x its length.</p>\
         <div style=\"display:flex;flex-wrap:wrap;gap:8px\">"
    );
    for photo in photos {
        let PhotoOutcome::View(v) = photo.outcome else {
            continue;
        };
        let overlay = views.get(v).map(|view| CornerOverlay {
            corners: &view.corners,
            residuals: cal.residuals.get(v).map_or(&[], Vec::as_slice),
            inlier: cal.inlier.get(v).map_or(&[], Vec::as_slice),
        });
        let caption = match cal.per_view_rms.get(v) {
            Some(rms) => format!("{} (RMS {rms:.4} px)", photo.path.display()),
            None => photo.path.display().to_string(),
        };
        photo_figure(h, photo, overlay, &caption);
    }
    h.push_str("</div>");
    if photos
        .iter()
        .any(|p| matches!(p.outcome, PhotoOutcome::Rejected(_)))
    {
        h.push_str("<h2>Rejected photos</h2><div style=\"display:flex;flex-wrap:wrap;gap:8px\">");
        for photo in photos {
            if let PhotoOutcome::Rejected(reason) = &photo.outcome {
                let caption = format!("{}: {reason}", photo.path.display());
                photo_figure(h, photo, None, &caption);
            }
        }
        h.push_str("</div>");
    }
}

/// One `<figure>`: the thumbnail when the photo decodes (else why not) and the caption.
fn photo_figure(
    h: &mut String,
    photo: &ReportPhoto,
    overlay: Option<CornerOverlay<'_>>,
    caption: &str,
) {
    let image = thumbnail_of_file(&photo.path, overlay)
        .map_err(|e| e.to_string())
        .and_then(|t| png_data_uri(&t).map_err(|e| e.to_string()));
    let _ = write!(
        h,
        "<figure style=\"margin:0;max-width:{THUMBNAIL_WIDTH}px\">"
    );
    match image {
        Ok(uri) => {
            let _ = write!(h, "<img alt=\"{}\" src=\"{uri}\">", html_escape(caption));
        }
        Err(e) => {
            let _ = write!(h, "<p>no thumbnail: {}</p>", html_escape(&e));
        }
    }
    let _ = write!(
        h,
        "<figcaption>{}</figcaption></figure>",
        html_escape(caption)
    );
}

pub(crate) fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
