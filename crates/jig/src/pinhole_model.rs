//! The `pinhole` kind of a jig model file: a full pinhole head (laserprof-camera) read on one
//! image row, with its calibration points, leave-one-out errors and statistics, so apply,
//! certify, compare and the report work on it as on the 1-D kinds.

use laserprof_camera::head::fit_head_frame;
use laserprof_camera::{CameraError, PinholeHead, PinholeRaster};
use nalgebra::Vector2;

use crate::JigError;
use crate::model::{
    CalibrationPoint, JigModel, MODEL_FORMAT, MODEL_VERSION, ModelParams, ParameterEstimate,
    ResidualStats, ValidRange, pinhole_distance_and_gradient,
};
use crate::unit::Unit;

/// One jig image as the head frame saw it: its laser samples (any rows) and recorded distance.
#[derive(Debug, Clone, PartialEq)]
pub struct JigImageSamples {
    /// The image name.
    pub image: String,
    /// Recorded distance.
    pub distance: f64,
    /// Laser pixels `(u, v)`.
    pub pixels: Vec<Vector2<f64>>,
}

/// Builds a `pinhole` jig model file for `head` read on image row `row`: one calibration point
/// per jig image (the laser column on that row, the recorded distance, the residual
/// `distance - model(pixel)`, and the leave-one-out error from a head frame refitted without
/// the image's samples), the residual statistics with `n - 2` degrees of freedom (the frame's
/// two parameters are what the jig fits), and a parameter table.
///
/// # Errors
/// [`JigError::Camera`] ([`CameraError::Calibration`]) when an image has no laser pixel within
/// 1.5 rows of `row`, there are fewer than 3 images, or a frame refit fails;
/// [`JigError::Pixel`] when a row's pixel misses the laser plane.
#[allow(clippy::too_many_arguments)]
pub fn pinhole_jig_model(
    head: &PinholeHead,
    images: &[JigImageSamples],
    row: f64,
    head_name: &str,
    unit: Unit,
    peak_settings: serde_json::Value,
    created: &str,
    tool_version: &str,
) -> Result<JigModel, JigError> {
    if images.len() < 3 {
        return Err(JigError::from(CameraError::Calibration(format!(
            "a pinhole jig model needs at least 3 jig images, got {}",
            images.len()
        ))));
    }
    let raster = PinholeRaster {
        head: head.clone(),
        row,
    };
    let mut points = Vec::new();
    for (i, img) in images.iter().enumerate() {
        let on_row = img
            .pixels
            .iter()
            .min_by(|a, b| (a.y - row).abs().total_cmp(&(b.y - row).abs()))
            .filter(|p| (p.y - row).abs() <= 1.5)
            .ok_or_else(|| {
                JigError::from(CameraError::Calibration(format!(
                    "jig image '{}' has no laser pixel on row {row}",
                    img.image
                )))
            })?;
        let (model_d, _) = pinhole_distance_and_gradient(&raster, on_row.x)?;
        let rest: Vec<(Vector2<f64>, f64)> = images
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .flat_map(|(_, o)| o.pixels.iter().map(move |p| (*p, o.distance)))
            .collect();
        let loo_frame = fit_head_frame(&head.camera, &head.plane, &rest)?;
        let loo_head = PinholeRaster {
            head: PinholeHead {
                frame: Some(loo_frame),
                ..head.clone()
            },
            row,
        };
        let (loo_d, _) = pinhole_distance_and_gradient(&loo_head, on_row.x)?;
        points.push(CalibrationPoint {
            image: Some(img.image.clone()),
            pixel: on_row.x,
            distance: img.distance,
            residual: img.distance - model_d,
            loo_error: img.distance - loo_d,
        });
    }
    let n = points.len();
    let p = 2;
    let dof = n - p;
    let ss: f64 = points.iter().map(|q| q.residual * q.residual).sum();
    let mean = points.iter().map(|q| q.distance).sum::<f64>() / n as f64;
    let ss_tot: f64 = points.iter().map(|q| (q.distance - mean).powi(2)).sum();
    let nf = n as f64;
    let statistics = ResidualStats {
        n,
        n_params: p,
        dof,
        ss_residual: ss,
        residual_sd: (ss / dof as f64).sqrt(),
        seed_average_error: ss.sqrt() / nf,
        rms: (ss / nf).sqrt(),
        max_abs_residual: points.iter().map(|q| q.residual.abs()).fold(0.0, f64::max),
        r_squared: if ss_tot > 0.0 {
            1.0 - ss / ss_tot
        } else {
            f64::NAN
        },
        aic: nf * (ss / nf).ln() + 2.0 * p as f64,
        bic: nf * (ss / nf).ln() + p as f64 * nf.ln(),
        loo_rmse: (points
            .iter()
            .map(|q| q.loo_error * q.loo_error)
            .sum::<f64>()
            / nf)
            .sqrt(),
        max_abs_loo: points.iter().map(|q| q.loo_error.abs()).fold(0.0, f64::max),
    };
    let covariance = raster.covariance();
    let regression_table = raster
        .parameter_names()
        .into_iter()
        .zip(raster.parameters())
        .enumerate()
        .map(|(i, (name, estimate))| {
            let std_error = covariance[i][i].max(0.0).sqrt();
            let t_value = if std_error > 0.0 {
                estimate / std_error
            } else {
                0.0
            };
            let p_value =
                laserprof_stats::dist::t_two_sided_p(t_value, dof as f64).unwrap_or(f64::NAN);
            ParameterEstimate {
                name,
                estimate,
                std_error,
                t_value,
                p_value,
            }
        })
        .collect();
    let minmax = |f: &dyn Fn(&CalibrationPoint) -> f64| {
        points
            .iter()
            .map(f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
                (l.min(x), h.max(x))
            })
    };
    let (pixel_min, pixel_max) = minmax(&|q| q.pixel);
    let (distance_min, distance_max) = minmax(&|q| q.distance);
    Ok(JigModel {
        format: MODEL_FORMAT.to_string(),
        version: MODEL_VERSION,
        head: head_name.to_string(),
        unit,
        parameter_names: raster.parameter_names(),
        model: ModelParams::Pinhole(Box::new(raster)),
        covariance,
        valid_range: ValidRange {
            pixel_min,
            pixel_max,
            distance_min,
            distance_max,
        },
        calibration: points,
        statistics,
        regression_table,
        selection: None,
        row: Some(row),
        peak_settings,
        created: created.to_string(),
        tool_version: tool_version.to_string(),
    })
}
