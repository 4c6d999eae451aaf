//! Pinhole head models (the `pinhole` kind of a jig model file) for the seed-like heads of the
//! scan generator, as `laserprof-jig laser-plane` would make them: the camera's intrinsics,
//! the laser plane, and a head frame fitted to the laser peaks of rendered jig images on every
//! laser row. The intrinsics and the plane are laserprof-sim's truth (their calibration from
//! chessboards is laserprof-camera's own study); the head frame is fitted through the same
//! peak detector as the scan, so the model carries the detector's bias as a real one would.

use std::path::{Path, PathBuf};

use anyhow::Context;
use laserprof_camera::head::fit_head_frame;
use laserprof_camera::plane::fit_plane;
use laserprof_camera::{LensModel, PinholeCamera, PinholeHead};
use laserprof_jig::Unit;
use laserprof_jig::pinhole_model::{JigImageSamples, pinhole_jig_model};
use laserprof_peak::{PeakOptions, RowSpec, RowStatus, detect_file};
use laserprof_sim::jig::JigHead;
use nalgebra::{Vector2, Vector3};

use super::scan_gen::{BAND, ROW, laser_png};

/// The laser rows of the generated images.
pub fn laser_rows() -> RowSpec {
    RowSpec::Range {
        first: ROW - BAND,
        last: ROW + BAND,
    }
}

/// The library's camera for a simulated one (the same Brown-Conrady coefficients).
fn library_camera(head: &JigHead) -> anyhow::Result<PinholeCamera> {
    let k = &head.camera.intrinsics;
    Ok(PinholeCamera::new(
        k.width,
        k.height,
        LensModel::Opencv5,
        k.focal_and_principal(),
        &k.distortion.opencv(),
    )?)
}

/// Writes the pinhole model of `head` (the jig images at 4.50 to 7.25 in, every laser row) to
/// `dir/{name}_pinhole.json` and returns its path.
///
/// # Errors
/// Any rendering, fitting or file error.
pub fn write_pinhole_model(head: &JigHead, dir: &Path) -> anyhow::Result<PathBuf> {
    let camera = library_camera(head)?;
    // Points of the true laser plane (head z = 0) over the part of it the heads see.
    let plane_points: Vec<Vector3<f64>> = (0..40)
        .map(|i| {
            let (x, y) = (
                4.0 + 0.1 * f64::from(i),
                -0.5 + 0.025 * f64::from(i * 7 % 40),
            );
            head.camera.pose.to_camera(&Vector3::new(x, y, 0.0))
        })
        .collect();
    let plane = fit_plane(&plane_points)?;
    let options = PeakOptions {
        rows: laser_rows(),
        ..PeakOptions::default()
    };
    let mut images = Vec::new();
    for i in 0..12u32 {
        let distance = 4.5 + 0.25 * f64::from(i);
        let path = dir.join(format!("jig_pinhole_{}_{i:02}.png", head.name));
        std::fs::write(&path, laser_png(head, Some(distance))?)?;
        let pixels: Vec<Vector2<f64>> = detect_file(&path, &options)
            .iter()
            .filter(|r| r.status == RowStatus::Ok)
            .filter_map(|r| Some(Vector2::new(r.peaks.first()?.location, r.row? as f64)))
            .collect();
        anyhow::ensure!(!pixels.is_empty(), "no laser peak in {}", path.display());
        images.push(JigImageSamples {
            image: path.display().to_string(),
            distance,
            pixels,
        });
    }
    let samples: Vec<(Vector2<f64>, f64)> = images
        .iter()
        .flat_map(|img| img.pixels.iter().map(|p| (*p, img.distance)))
        .collect();
    let frame = fit_head_frame(&camera, &plane, &samples)?;
    let pinhole = PinholeHead {
        camera_std: vec![0.0; camera.params.len()],
        camera,
        plane,
        frame: Some(frame),
        pixel_sigma: 0.05,
    };
    let model = pinhole_jig_model(
        &pinhole,
        &images,
        ROW as f64,
        &head.name,
        Unit::In,
        serde_json::Value::Null,
        "2026-01-01T00:00:00Z",
        "pinhole_head",
    )?;
    let path = dir.join(format!("{}_pinhole.json", head.name));
    std::fs::write(&path, model.to_json_string()?)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}
