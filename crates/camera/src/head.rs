//! The head frame and triangulation: a calibrated camera, its laser plane, and the head's point
//! of measurement, so that any pixel of the laser line maps to a 3-D point and a radius.
//!
//! The head frame follows `laserprof-sim`'s jig: the stepper's rotation axis lies in the laser
//! plane; the radial direction `e_r` is the unit vector in the plane orthogonal to the axis
//! (the jig's sliding axis), and a laser point `X` (camera frame) is at radius
//! `r = e_r . X - c` from the axis. The jig's block faces are planes `r = d`, so every row of
//! the laser line on a block at known distance `d` gives `e_r . X - c = d`: `e_r` (one angle in
//! the plane) and `c` are fitted to all rows of all jig images by Gauss–Newton (a 2-parameter
//! problem solved by SVD each step), started from the linear least-squares solution without the
//! unit-length constraint.

use nalgebra::{DMatrix, DVector, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::model::PinholeCamera;
use super::plane::LaserPlane;
use crate::JigError;

/// Where the head measures from, in the camera frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeadFrame {
    /// Unit radial direction in the laser plane (orthogonal to the stepper axis).
    pub radial: Vector3<f64>,
    /// Offset: radius = `radial . X - offset`.
    pub offset: f64,
    /// Covariance of `(angle of radial in the plane, offset)`.
    pub covariance: [[f64; 2]; 2],
    /// RMS of `radius - known distance` over the jig samples used.
    pub rms: f64,
    /// Number of jig samples used.
    pub n_samples: usize,
}

/// A full-pinhole head: camera, laser plane and head frame, all lengths in one unit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PinholeHead {
    /// The camera.
    pub camera: PinholeCamera,
    /// Standard deviations of the camera parameters (the calibration's), same layout.
    pub camera_std: Vec<f64>,
    /// The laser plane in the camera frame.
    pub plane: LaserPlane,
    /// The head frame, when tied to a jig.
    pub frame: Option<HeadFrame>,
    /// Standard uncertainty of a laser pixel (px) used when propagating to a radius.
    pub pixel_sigma: f64,
}

/// A radius and its standard uncertainty.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RadiusEstimate {
    /// The 3-D point, camera frame.
    pub point: [f64; 3],
    /// Radius from the stepper axis.
    pub radius: f64,
    /// Standard uncertainty of the radius (plane, head frame and pixel noise, first order).
    pub u: f64,
}

fn plane_basis(plane: &LaserPlane) -> (Vector3<f64>, Vector3<f64>) {
    (plane.e1, plane.e2)
}

impl PinholeHead {
    /// Radius of the laser point seen at `pixel`, with its propagated standard uncertainty.
    ///
    /// # Errors
    /// [`JigError::Calibration`] when the head has no frame, or the pixel's ray does not meet
    /// the laser plane in front of the camera.
    pub fn radius_at(&self, pixel: &Vector2<f64>) -> Result<RadiusEstimate, JigError> {
        let frame = self.frame.as_ref().ok_or_else(|| {
            JigError::Calibration(
                "the head is not tied to a jig: no radial direction and offset".into(),
            )
        })?;
        let (x, cov) =
            self.plane
                .intersect_with_covariance(&self.camera, pixel, self.pixel_sigma)?;
        let radius = frame.radial.dot(&x) - frame.offset;
        // Frame parameters: angle (radial turns about the plane normal) and offset.
        let tangent = self.plane.normal.cross(&frame.radial);
        let g = Vector2::new(tangent.dot(&x), -1.0);
        let cf = nalgebra::Matrix2::from_fn(|i, j| frame.covariance[i][j]);
        let var = (frame.radial.transpose() * cov * frame.radial)[0] + (g.transpose() * cf * g)[0];
        Ok(RadiusEstimate {
            point: [x.x, x.y, x.z],
            radius,
            u: var.max(0.0).sqrt(),
        })
    }
}

/// Fits the head frame to jig samples `(pixel, known distance)` from any rows.
///
/// # Errors
/// [`JigError::Calibration`] for fewer than 3 samples, samples at a single distance, or a ray
/// that misses the plane.
pub fn fit_head_frame(
    camera: &PinholeCamera,
    plane: &LaserPlane,
    samples: &[(Vector2<f64>, f64)],
) -> Result<HeadFrame, JigError> {
    if samples.len() < 3 {
        return Err(JigError::Calibration(format!(
            "the head frame needs at least 3 jig samples, got {}",
            samples.len()
        )));
    }
    let dmin = samples.iter().map(|s| s.1).fold(f64::MAX, f64::min);
    let dmax = samples.iter().map(|s| s.1).fold(f64::MIN, f64::max);
    if dmax - dmin <= 0.0 {
        return Err(JigError::Calibration(
            "all jig samples are at one distance".into(),
        ));
    }
    let pts: Vec<Vector3<f64>> = samples
        .iter()
        .map(|(p, _)| plane.intersect(camera, p))
        .collect::<Result<_, _>>()?;
    let (b1, b2) = plane_basis(plane);
    let n = pts.len();
    // Linear start: alpha (b1.X) + beta (b2.X) - c = d.
    let a = DMatrix::from_fn(n, 3, |i, j| match j {
        0 => b1.dot(&pts[i]),
        1 => b2.dot(&pts[i]),
        _ => -1.0,
    });
    let rhs = DVector::from_iterator(n, samples.iter().map(|s| s.1));
    let lin = a
        .clone()
        .svd(true, true)
        .solve(&rhs, 1e-14)
        .map_err(|e| JigError::Calibration(format!("head frame: {e}")))?;
    let scale = lin[0].hypot(lin[1]);
    if !(scale.is_finite() && scale > 1e-12) {
        return Err(JigError::Calibration(
            "head frame: the jig samples do not determine a radial direction".into(),
        ));
    }
    let mut phi = lin[1].atan2(lin[0]);
    let mut c = lin[2] / scale;
    let mut jac = DMatrix::zeros(n, 2);
    let mut res = DVector::zeros(n);
    for _ in 0..50 {
        let e = b1 * phi.cos() + b2 * phi.sin();
        let de = -b1 * phi.sin() + b2 * phi.cos();
        for i in 0..n {
            res[i] = e.dot(&pts[i]) - c - samples[i].1;
            jac[(i, 0)] = de.dot(&pts[i]);
            jac[(i, 1)] = -1.0;
        }
        let step = jac
            .clone()
            .svd(true, true)
            .solve(&(-&res), 1e-14)
            .map_err(|e| JigError::Calibration(format!("head frame: {e}")))?;
        phi += step[0];
        c += step[1];
        if step.amax() < 1e-15 {
            break;
        }
    }
    let radial = b1 * phi.cos() + b2 * phi.sin();
    for i in 0..n {
        res[i] = radial.dot(&pts[i]) - c - samples[i].1;
    }
    let ss = res.norm_squared();
    let var = if n > 2 { ss / (n - 2) as f64 } else { 0.0 };
    let svd = jac.svd(false, true);
    let vt = svd
        .v_t
        .ok_or_else(|| JigError::Calibration("SVD failed".into()))?;
    let s = &svd.singular_values;
    let mut covariance = [[0.0; 2]; 2];
    for (i, row) in covariance.iter_mut().enumerate() {
        for (j, cell) in row.iter_mut().enumerate() {
            *cell = var
                * (0..2)
                    .map(|m| vt[(m, i)] * vt[(m, j)] / (s[m] * s[m]))
                    .sum::<f64>();
        }
    }
    Ok(HeadFrame {
        radial,
        offset: c,
        covariance,
        rms: (ss / n as f64).sqrt(),
        n_samples: n,
    })
}

/// The `"format"` of a pinhole head file.
pub const HEAD_FORMAT: &str = "laserprof/pinhole-head";

/// What one input image gave.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImageRecord {
    /// The image.
    pub image: String,
    /// Points it contributed.
    #[serde(default)]
    pub points: usize,
    /// Why it contributed none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// A pinhole head file (`laser-plane --out head.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeadFile {
    /// [`HEAD_FORMAT`].
    pub format: String,
    /// 1.
    pub version: u32,
    /// Length unit of the plane, the frame and radii (`in` or `mm`).
    pub unit: String,
    /// The head.
    pub head: PinholeHead,
    /// The laser-on-board images.
    pub plane_images: Vec<ImageRecord>,
    /// The jig images that tied the head frame.
    #[serde(default)]
    pub jig_images: Vec<ImageRecord>,
}

impl HeadFile {
    /// Reads a head file.
    ///
    /// # Errors
    /// [`JigError::Io`] or [`JigError::CameraFile`].
    pub fn open(path: &std::path::Path) -> Result<Self, JigError> {
        let text = std::fs::read_to_string(path).map_err(|source| JigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let f: Self = serde_json::from_str(&text).map_err(|e| JigError::CameraFile {
            path: path.to_path_buf(),
            line: e.line(),
            message: format!("not a laserprof pinhole head file: {e}"),
        })?;
        if f.format != HEAD_FORMAT {
            return Err(JigError::CameraFile {
                path: path.to_path_buf(),
                line: 0,
                message: format!("format '{}', expected {HEAD_FORMAT}", f.format),
            });
        }
        Ok(f)
    }
}

/// Laser pixels (red minus green, every row) of one jig image with its known distance.
///
/// # Errors
/// The image cannot be read or decoded, or has no laser pixel.
pub fn jig_samples_from_image(
    path: &std::path::Path,
    distance: f64,
    threshold: f64,
) -> Result<Vec<(Vector2<f64>, f64)>, JigError> {
    use super::corners::{Channel, GrayImage};
    let img = super::corners::decode_image_file(path)?;
    let red = GrayImage::from_dynamic(&img, Channel::Red);
    let green = GrayImage::from_dynamic(&img, Channel::Green);
    let px = super::plane::laser_pixels(&red, &green, threshold);
    if px.is_empty() {
        return Err(JigError::CameraFile {
            path: path.to_path_buf(),
            line: 0,
            message: format!("no laser pixel at or above {threshold} of full scale"),
        });
    }
    Ok(px.into_iter().map(|p| (p, distance)).collect())
}

/// A full-pinhole head read on one image row: the `pinhole` kind of a jig model file
/// (`{"kind": "pinhole", "parameters": {...}}`), so apply, certify, compare and the report work
/// on it as on the 1-D kinds.
///
/// Its parameter vector is the plane's `(a, b, d)` (see [`super::plane`]) and the head frame's
/// `(turn, offset)`: the tilts and the turn are perturbations, 0 at the estimate. The gradient
/// holds the plane fixed while the frame turns and the frame fixed while the plane tilts (the
/// first-order, block-diagonal propagation); the camera's own uncertainty is not included.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PinholeRaster {
    /// The head.
    pub head: PinholeHead,
    /// The image row `v` the model's pixels are columns of.
    pub row: f64,
}

impl PinholeRaster {
    /// Parameter names in vector order.
    pub fn parameter_names(&self) -> Vec<String> {
        [
            "plane_tilt_a",
            "plane_tilt_b",
            "plane_distance",
            "radial_turn",
            "radial_offset",
        ]
        .map(String::from)
        .to_vec()
    }

    /// Number of parameters (5).
    pub fn n_params(&self) -> usize {
        5
    }

    /// The parameter vector.
    pub fn parameters(&self) -> Vec<f64> {
        let offset = self.head.frame.as_ref().map_or(0.0, |f| f.offset);
        vec![0.0, 0.0, self.head.plane.distance, 0.0, offset]
    }

    /// The parameter covariance (block-diagonal: plane, then frame).
    pub fn covariance(&self) -> Vec<Vec<f64>> {
        let mut c = vec![vec![0.0; 5]; 5];
        for (row, plane_row) in c.iter_mut().zip(&self.head.plane.covariance) {
            row[..3].copy_from_slice(plane_row);
        }
        if let Some(f) = &self.head.frame {
            for (row, frame_row) in c[3..].iter_mut().zip(&f.covariance) {
                row[3..].copy_from_slice(frame_row);
            }
        }
        c
    }

    /// The radius at column `u` of the model's row and its gradient in the parameters.
    ///
    /// # Errors
    /// [`JigError::Pixel`] when the head has no frame or the pixel's ray misses the plane.
    pub fn distance_and_gradient(&self, u: f64) -> Result<(f64, Vec<f64>), JigError> {
        let pixel_error = |e: JigError| JigError::Pixel {
            pixel: u,
            message: e.to_string(),
        };
        let frame = self.head.frame.as_ref().ok_or_else(|| JigError::Pixel {
            pixel: u,
            message: "the pinhole head is not tied to a jig (no head frame)".into(),
        })?;
        let x = self
            .head
            .plane
            .intersect(&self.head.camera, &Vector2::new(u, self.row))
            .map_err(pixel_error)?;
        let jp = self.head.plane.point_jacobian(&x);
        let g_plane = jp.transpose() * frame.radial;
        let tangent = self.head.plane.normal.cross(&frame.radial);
        Ok((
            frame.radial.dot(&x) - frame.offset,
            vec![g_plane[0], g_plane[1], g_plane[2], tangent.dot(&x), -1.0],
        ))
    }
}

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
/// [`JigError::Calibration`] when an image has no laser pixel within 1.5 rows of `row`, fewer
/// than 3 images remain, or a frame refit fails.
#[allow(clippy::too_many_arguments)]
pub fn pinhole_jig_model(
    head: &PinholeHead,
    images: &[JigImageSamples],
    row: f64,
    head_name: &str,
    unit: crate::Unit,
    peak_settings: serde_json::Value,
    created: &str,
    tool_version: &str,
) -> Result<crate::JigModel, JigError> {
    if images.len() < 3 {
        return Err(JigError::Calibration(format!(
            "a pinhole jig model needs at least 3 jig images, got {}",
            images.len()
        )));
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
                JigError::Calibration(format!(
                    "jig image '{}' has no laser pixel on row {row}",
                    img.image
                ))
            })?;
        let (model_d, _) = raster.distance_and_gradient(on_row.x)?;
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
        let (loo_d, _) = loo_head.distance_and_gradient(on_row.x)?;
        points.push(crate::CalibrationPoint {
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
    let statistics = crate::ResidualStats {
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
            crate::CoefficientRow {
                name,
                estimate,
                std_error,
                t_value,
                p_value,
            }
        })
        .collect();
    let minmax = |f: &dyn Fn(&crate::CalibrationPoint) -> f64| {
        points
            .iter()
            .map(f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
                (l.min(x), h.max(x))
            })
    };
    let (pixel_min, pixel_max) = minmax(&|q| q.pixel);
    let (distance_min, distance_max) = minmax(&|q| q.distance);
    Ok(crate::JigModel {
        format: crate::MODEL_FORMAT.to_string(),
        version: crate::MODEL_VERSION,
        head: head_name.to_string(),
        unit,
        parameter_names: raster.parameter_names(),
        model: crate::ModelParams::Pinhole(Box::new(raster)),
        covariance,
        valid_range: crate::ValidRange {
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
