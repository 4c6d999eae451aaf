//! The pinhole camera with Brown–Conrady or rational distortion, with analytic Jacobians.
//!
//! Parameters are kept in one vector in OpenCV's order, `[fx, fy, cx, cy, k1, k2, p1, p2, k3]`
//! for [`LensModel::Opencv5`] and `[..., k4, k5, k6]` for [`LensModel::Opencv8`], so that a
//! calibration's Jacobian, fixed-parameter mask and standard deviations share one layout.

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::CameraError;

/// The lens (distortion) model, named as mrcal names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum LensModel {
    /// Brown–Conrady: `k1, k2, p1, p2, k3` (OpenCV's five coefficients, ROS `plumb_bob`).
    #[default]
    Opencv5,
    /// Rational: `k1, k2, p1, p2, k3, k4, k5, k6` (ROS `rational_polynomial`).
    Opencv8,
}

impl LensModel {
    /// Number of distortion coefficients.
    pub fn n_distortion(self) -> usize {
        match self {
            Self::Opencv5 => 5,
            Self::Opencv8 => 8,
        }
    }

    /// Number of intrinsic parameters (4 + distortion).
    pub fn n_params(self) -> usize {
        4 + self.n_distortion()
    }

    /// The names of the parameters in vector order.
    pub fn param_names(self) -> &'static [&'static str] {
        const NAMES: [&str; 12] = [
            "fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6",
        ];
        &NAMES[..self.n_params()]
    }

    /// The mrcal name (`LENSMODEL_OPENCV5`, `LENSMODEL_OPENCV8`).
    pub fn mrcal_name(self) -> &'static str {
        match self {
            Self::Opencv5 => "LENSMODEL_OPENCV5",
            Self::Opencv8 => "LENSMODEL_OPENCV8",
        }
    }
}

/// A pinhole camera: focal lengths and principal point in pixels, distortion on normalised
/// coordinates, and the image size it was calibrated for.
///
/// Pixel (0, 0) is the centre of the top-left pixel (OpenCV's convention), so `cx`, `cy`
/// compare directly with OpenCV's and mrcal's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PinholeCamera {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// The distortion model.
    pub lens: LensModel,
    /// `[fx, fy, cx, cy, k1, k2, p1, p2, k3 (, k4, k5, k6)]`.
    pub params: Vec<f64>,
}

/// A projection with its derivatives.
#[derive(Debug, Clone)]
pub struct Projection {
    /// The pixel.
    pub pixel: Vector2<f64>,
    /// d pixel / d intrinsic parameters, 2 x `n_params` (row-major: `[row][param]`).
    pub d_params: [Vec<f64>; 2],
    /// d pixel / d camera-frame point (2 x 3).
    pub d_point: nalgebra::Matrix2x3<f64>,
}

impl PinholeCamera {
    /// A camera from focal lengths, principal point and distortion coefficients in OpenCV order.
    ///
    /// # Errors
    /// [`CameraError::InvalidArgument`] when the number of coefficients does not match the lens model,
    /// a value is not finite, or a focal length is not positive.
    pub fn new(
        width: u32,
        height: u32,
        lens: LensModel,
        [fx, fy, cx, cy]: [f64; 4],
        distortion: &[f64],
    ) -> Result<Self, CameraError> {
        let mut params = vec![fx, fy, cx, cy];
        params.extend_from_slice(distortion);
        let camera = Self {
            width,
            height,
            lens,
            params,
        };
        camera.validate()?;
        Ok(camera)
    }

    /// Checks the parameter count, finiteness and positive focal lengths.
    ///
    /// # Errors
    /// [`CameraError::InvalidArgument`] naming what is wrong.
    pub fn validate(&self) -> Result<(), CameraError> {
        if self.params.len() != self.lens.n_params() {
            return Err(CameraError::InvalidArgument(format!(
                "lens model {:?} needs {} distortion coefficients, got {}",
                self.lens,
                self.lens.n_distortion(),
                self.params.len().saturating_sub(4)
            )));
        }
        if let Some((i, v)) = self.params.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(CameraError::InvalidArgument(format!(
                "camera parameter {} is {v}",
                self.lens.param_names()[i]
            )));
        }
        if self.params[0] <= 0.0 || self.params[1] <= 0.0 {
            return Err(CameraError::InvalidArgument(format!(
                "focal lengths must be positive, got fx = {}, fy = {}",
                self.params[0], self.params[1]
            )));
        }
        if self.width == 0 || self.height == 0 {
            return Err(CameraError::InvalidArgument(
                "image size must be positive".into(),
            ));
        }
        Ok(())
    }

    /// Focal length along u, pixels.
    pub fn fx(&self) -> f64 {
        self.params[0]
    }
    /// Focal length along v, pixels.
    pub fn fy(&self) -> f64 {
        self.params[1]
    }
    /// Principal point u, pixels.
    pub fn cx(&self) -> f64 {
        self.params[2]
    }
    /// Principal point v, pixels.
    pub fn cy(&self) -> f64 {
        self.params[3]
    }
    /// The distortion coefficients in OpenCV order.
    pub fn distortion(&self) -> &[f64] {
        &self.params[4..]
    }

    /// The camera matrix K.
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.fx(),
            0.0,
            self.cx(),
            0.0,
            self.fy(),
            self.cy(),
            0.0,
            0.0,
            1.0,
        )
    }

    fn coeff(&self, i: usize) -> f64 {
        self.params.get(4 + i).copied().unwrap_or(0.0)
    }

    /// Distorts normalised coordinates; also returns d(xd, yd)/d(x, y).
    pub fn distort(&self, x: f64, y: f64) -> (Vector2<f64>, Matrix2<f64>) {
        let (k1, k2, p1, p2, k3) = (
            self.coeff(0),
            self.coeff(1),
            self.coeff(2),
            self.coeff(3),
            self.coeff(4),
        );
        let (k4, k5, k6) = (self.coeff(5), self.coeff(6), self.coeff(7));
        let r2 = x * x + y * y;
        let num = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let den = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6));
        let radial = num / den;
        let dnum = k1 + r2 * (2.0 * k2 + 3.0 * r2 * k3);
        let dden = k4 + r2 * (2.0 * k5 + 3.0 * r2 * k6);
        let dradial = (dnum * den - num * dden) / (den * den);
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        let j = Matrix2::new(
            radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x,
            2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y,
            2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y,
            radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x,
        );
        (Vector2::new(xd, yd), j)
    }

    /// Projects a camera-frame point to a pixel, or `None` behind the camera.
    pub fn project(&self, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        if p.z <= 0.0 {
            return None;
        }
        let (d, _) = self.distort(p.x / p.z, p.y / p.z);
        Some(Vector2::new(
            self.fx() * d.x + self.cx(),
            self.fy() * d.y + self.cy(),
        ))
    }

    /// Projects a camera-frame point with the analytic derivatives with respect to the intrinsic
    /// parameters and the point; `None` behind the camera.
    pub fn project_with_jacobian(&self, p: &Vector3<f64>) -> Option<Projection> {
        if p.z <= 0.0 {
            return None;
        }
        let (x, y) = (p.x / p.z, p.y / p.z);
        let (d, jd) = self.distort(x, y);
        let (fx, fy) = (self.fx(), self.fy());
        let n = self.lens.n_params();
        let mut du = vec![0.0; n];
        let mut dv = vec![0.0; n];
        du[0] = d.x;
        dv[1] = d.y;
        du[2] = 1.0;
        dv[3] = 1.0;
        let r2 = x * x + y * y;
        let (r4, r6) = (r2 * r2, r2 * r2 * r2);
        let num = 1.0 + self.coeff(0) * r2 + self.coeff(1) * r4 + self.coeff(4) * r6;
        let den = 1.0 + self.coeff(5) * r2 + self.coeff(6) * r4 + self.coeff(7) * r6;
        // d radial / d k: numerator terms / den, denominator terms -num/den^2.
        let radial_terms = [(0, r2 / den), (1, r4 / den), (4, r6 / den)];
        for (k, g) in radial_terms {
            du[4 + k] = fx * x * g;
            dv[4 + k] = fy * y * g;
        }
        du[6] = fx * 2.0 * x * y;
        dv[6] = fy * (r2 + 2.0 * y * y);
        du[7] = fx * (r2 + 2.0 * x * x);
        dv[7] = fy * 2.0 * x * y;
        if self.lens == LensModel::Opencv8 {
            let q = -num / (den * den);
            for (k, rp) in [(5, r2), (6, r4), (7, r6)] {
                du[4 + k] = fx * x * q * rp;
                dv[4 + k] = fy * y * q * rp;
            }
        }
        let d_norm = nalgebra::Matrix2x3::new(
            1.0 / p.z,
            0.0,
            -p.x / (p.z * p.z),
            0.0,
            1.0 / p.z,
            -p.y / (p.z * p.z),
        );
        let d_point = Matrix2::new(fx, 0.0, 0.0, fy) * jd * d_norm;
        Some(Projection {
            pixel: Vector2::new(fx * d.x + self.cx(), fy * d.y + self.cy()),
            d_params: [du, dv],
            d_point,
        })
    }

    /// Removes the distortion: the normalised undistorted coordinates `(x, y)` of a pixel, by
    /// Newton's method on the 2x2 system to 1e-15 (normalised units; about 1e-12 px) or 50
    /// iterations.
    ///
    /// # Errors
    /// [`CameraError::Calibration`] when the iteration does not converge (the distortion folds over
    /// at this pixel, far outside the calibrated field).
    pub fn undistort(&self, pixel: &Vector2<f64>) -> Result<Vector2<f64>, CameraError> {
        let target = Vector2::new(
            (pixel.x - self.cx()) / self.fx(),
            (pixel.y - self.cy()) / self.fy(),
        );
        let mut p = target;
        for _ in 0..50 {
            let (d, j) = self.distort(p.x, p.y);
            let e = d - target;
            if e.amax() < 1e-15 {
                return Ok(p);
            }
            let Some(inv) = j.try_inverse() else { break };
            p -= inv * e;
            if !p.iter().all(|v| v.is_finite()) {
                break;
            }
        }
        // Accept a last iterate that is within 1e-12 (rounding can stall above 1e-15).
        let (d, _) = self.distort(p.x, p.y);
        if (d - target).amax() < 1e-12 {
            return Ok(p);
        }
        Err(CameraError::Calibration(format!(
            "lens distortion cannot be inverted at pixel ({:.3}, {:.3})",
            pixel.x, pixel.y
        )))
    }

    /// The unit ray, in the camera frame, through a pixel.
    ///
    /// # Errors
    /// As [`PinholeCamera::undistort`].
    pub fn ray(&self, pixel: &Vector2<f64>) -> Result<Vector3<f64>, CameraError> {
        let p = self.undistort(pixel)?;
        Ok(Vector3::new(p.x, p.y, 1.0).normalize())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam(lens: LensModel) -> PinholeCamera {
        let d: &[f64] = match lens {
            LensModel::Opencv5 => &[-0.21, 0.08, 0.0012, -0.0007, -0.01],
            LensModel::Opencv8 => &[-0.21, 0.08, 0.0012, -0.0007, -0.01, 0.05, 0.01, 0.002],
        };
        PinholeCamera::new(1024, 768, lens, [1100.0, 1095.0, 517.0, 381.0], d).unwrap()
    }

    #[test]
    fn analytic_jacobians_match_central_differences() {
        for lens in [LensModel::Opencv5, LensModel::Opencv8] {
            let c = cam(lens);
            let p = Vector3::new(0.31, -0.22, 1.3);
            let proj = c.project_with_jacobian(&p).unwrap();
            let h = 1e-6;
            for k in 0..lens.n_params() {
                let (mut a, mut b) = (c.clone(), c.clone());
                a.params[k] += h;
                b.params[k] -= h;
                let g = (a.project(&p).unwrap() - b.project(&p).unwrap()) / (2.0 * h);
                assert!((g.x - proj.d_params[0][k]).abs() < 1e-5, "{lens:?} du/d{k}");
                assert!((g.y - proj.d_params[1][k]).abs() < 1e-5, "{lens:?} dv/d{k}");
            }
            for i in 0..3 {
                let mut dp = Vector3::zeros();
                dp[i] = h;
                let g = (c.project(&(p + dp)).unwrap() - c.project(&(p - dp)).unwrap()) / (2.0 * h);
                assert!((g - proj.d_point.column(i)).amax() < 1e-5);
            }
        }
    }

    #[test]
    fn undistort_inverts_projection() {
        let c = cam(LensModel::Opencv8);
        for &(x, y) in &[(0.0, 0.0), (0.4, -0.3), (-0.45, 0.33)] {
            let px = c.project(&Vector3::new(x, y, 1.0)).unwrap();
            let back = c.undistort(&px).unwrap();
            assert!((back - Vector2::new(x, y)).amax() < 1e-12);
        }
        assert!(c.project(&Vector3::new(0.0, 0.0, -1.0)).is_none());
    }

    #[test]
    fn wrong_coefficient_count_is_an_error() {
        let e = PinholeCamera::new(
            640,
            480,
            LensModel::Opencv8,
            [500.0, 500.0, 320.0, 240.0],
            &[0.0; 5],
        );
        assert!(e.is_err());
    }
}
