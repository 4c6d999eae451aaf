//! Sub-pixel refinement of one chessboard corner.

use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

use crate::channel_image::ChannelImage;

/// How a corner is refined to sub-pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Refinement {
    /// Gradient orthogonality (as OpenCV's `cornerSubPix`): the corner is the point to which
    /// every image gradient in a Gaussian-weighted window is orthogonal, iterated.
    Gradient,
    /// Saddle point of a quadratic surface fitted (QR least squares) to the lightly smoothed
    /// image in a Gaussian-weighted window, iterated. The default: on 8 sim boards (noise
    /// 2/255, blur 0.8 px) it measured 0.016 px RMS against 0.027 px for
    /// [`Refinement::Gradient`] (each at its best window; `corner_refinement_study`).
    #[default]
    Saddle,
}

/// Refines one corner from a start within about a pixel of it; `None` if it leaves the window.
pub fn refine_corner(
    img: &ChannelImage,
    start: Vector2<f64>,
    half: f64,
    method: Refinement,
) -> Option<Vector2<f64>> {
    let mut q = start;
    let sigma = half / 2.0;
    let r = half.ceil() as isize;
    for _ in 0..50 {
        let (cu, cv) = (q.x.round() as isize, q.y.round() as isize);
        let next = match method {
            Refinement::Gradient => {
                let mut a = Matrix2::zeros();
                let mut b = Vector2::zeros();
                for dv in -r..=r {
                    for du in -r..=r {
                        let (u, v) = (cu + du, cv + dv);
                        let p = Vector2::new(u as f64, v as f64);
                        let d2 = (p - q).norm_squared();
                        if d2 > half * half {
                            continue;
                        }
                        let wgt = (-d2 / (2.0 * sigma * sigma)).exp();
                        let gx = f64::from(img.at(u + 1, v) - img.at(u - 1, v)) / 2.0;
                        let gy = f64::from(img.at(u, v + 1) - img.at(u, v - 1)) / 2.0;
                        let g = Vector2::new(gx, gy);
                        let ggt = g * g.transpose() * wgt;
                        a += ggt;
                        b += ggt * p;
                    }
                }
                a.try_inverse().map(|inv| inv * b)?
            }
            Refinement::Saddle => {
                let mut rows: Vec<[f64; 6]> = Vec::new();
                let mut rhs = Vec::new();
                for dv in -r..=r {
                    for du in -r..=r {
                        let (u, v) = (cu + du, cv + dv);
                        let (x, y) = (u as f64 - q.x, v as f64 - q.y);
                        let d2 = x * x + y * y;
                        if d2 > half * half {
                            continue;
                        }
                        let s = (-d2 / (2.0 * sigma * sigma)).exp().sqrt();
                        rows.push([x * x * s, x * y * s, y * y * s, x * s, y * s, s]);
                        rhs.push(f64::from(img.at(u, v)) * s);
                    }
                }
                let m = nalgebra::DMatrix::from_fn(rows.len(), 6, |i, j| rows[i][j]);
                let c = m
                    .svd(true, true)
                    .solve(&nalgebra::DVector::from_vec(rhs), 1e-12)
                    .ok()?;
                let hess = Matrix2::new(2.0 * c[0], c[1], c[1], 2.0 * c[2]);
                if hess.determinant() >= 0.0 {
                    return None;
                }
                q + hess.try_inverse()? * -Vector2::new(c[3], c[4])
            }
        };
        if !next.iter().all(|x| x.is_finite()) || (next - start).norm() > half {
            return None;
        }
        let moved = (next - q).norm();
        q = next;
        if moved < 1e-4 {
            break;
        }
    }
    Some(q)
}
