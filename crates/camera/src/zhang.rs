//! Zhang's closed-form start of an intrinsic calibration: one homography per view (normalised
//! DLT), zero skew and no distortion, then one pose per view from its homography.

use nalgebra::{DMatrix, Matrix3, Rotation3, Vector2, Vector3};

use crate::CameraError;
use crate::board::BoardGeometry;
use crate::board::View;
use crate::pinhole::{LensModel, PinholeCamera};
use crate::pose::Pose;
use crate::svd::smallest_right_singular_vector;

/// Homography from board `(X, Y)` to pixels by the normalised DLT (SVD).
pub(crate) fn homography(
    obj: &[Vector3<f64>],
    img: &[Vector2<f64>],
) -> Result<Matrix3<f64>, CameraError> {
    let norm = |pts: &[Vector2<f64>]| -> Matrix3<f64> {
        let n = pts.len() as f64;
        let c = pts.iter().sum::<Vector2<f64>>() / n;
        let d = pts.iter().map(|p| (p - c).norm()).sum::<f64>() / n;
        let s = if d > 0.0 {
            std::f64::consts::SQRT_2 / d
        } else {
            1.0
        };
        Matrix3::new(s, 0.0, -s * c.x, 0.0, s, -s * c.y, 0.0, 0.0, 1.0)
    };
    let o2: Vec<Vector2<f64>> = obj.iter().map(|p| p.xy()).collect();
    let (to, ti) = (norm(&o2), norm(img));
    let mut a = DMatrix::<f64>::zeros(2 * obj.len(), 9);
    for (k, (o, p)) in o2.iter().zip(img).enumerate() {
        let on = to * o.push(1.0);
        let pn = ti * p.push(1.0);
        let (x, y, u, v) = (on.x, on.y, pn.x, pn.y);
        let r0 = [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u];
        let r1 = [0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, -v];
        for c in 0..9 {
            a[(2 * k, c)] = r0[c];
            a[(2 * k + 1, c)] = r1[c];
        }
    }
    let h = smallest_right_singular_vector(a)?;
    let hn = Matrix3::from_row_slice(h.as_slice());
    let ti_inv = ti
        .try_inverse()
        .ok_or_else(|| CameraError::Calibration("degenerate corner coordinates".into()))?;
    let hm = ti_inv * hn * to;
    if hm[(2, 2)].abs() < 1e-300 || !hm.iter().all(|v| v.is_finite()) {
        return Err(CameraError::Calibration("homography is degenerate".into()));
    }
    Ok(hm / hm[(2, 2)])
}

/// A pose from a homography `H ~ K [r1 r2 t]` (closest rotation by SVD), board in front.
pub(crate) fn pose_from_homography(
    k: &Matrix3<f64>,
    h: &Matrix3<f64>,
) -> Result<Pose, CameraError> {
    let kinv = k
        .try_inverse()
        .ok_or_else(|| CameraError::Calibration("camera matrix is singular".into()))?;
    let m = kinv * h;
    let mut lambda = 1.0 / m.column(0).norm();
    if m[(2, 2)] * lambda < 0.0 {
        lambda = -lambda;
    }
    let r1 = m.column(0) * lambda;
    let r2 = m.column(1) * lambda;
    let r3 = r1.cross(&r2);
    let r = Matrix3::from_columns(&[r1, r2, r3]);
    let svd = r.svd(true, true);
    let (u, vt) = svd
        .u
        .zip(svd.v_t)
        .ok_or_else(|| CameraError::Calibration("SVD failed".into()))?;
    let mut rot = u * vt;
    if rot.determinant() < 0.0 {
        rot = -rot;
    }
    Ok(Pose {
        rotation: Rotation3::from_matrix_unchecked(rot),
        translation: m.column(2) * lambda,
    })
}

/// How strongly a homography is projective across the board: the largest relative change of
/// its denominator over the board's corners (0 for a fronto-parallel view).
fn perspective_strength(h: &Matrix3<f64>, obj: &[Vector3<f64>]) -> f64 {
    let w: Vec<f64> = obj
        .iter()
        .map(|p| h[(2, 0)] * p.x + h[(2, 1)] * p.y + h[(2, 2)])
        .collect();
    let mean = w.iter().sum::<f64>() / w.len() as f64;
    w.iter()
        .map(|x| ((x - mean) / mean).abs())
        .fold(0.0, f64::max)
}

/// Zhang's closed-form start: zero skew, no distortion; one pose per view.
///
/// # Errors
/// [`CameraError::Calibration`] for fewer than 3 views, views that are all nearly
/// fronto-parallel, or a system with no positive-definite solution.
pub fn zhang_initial(
    views: &[View],
    board: &BoardGeometry,
    width: u32,
    height: u32,
    lens: LensModel,
) -> Result<(PinholeCamera, Vec<Pose>), CameraError> {
    if views.len() < 3 {
        return Err(CameraError::Calibration(format!(
            "intrinsic calibration needs at least 3 views with the whole board, got {}",
            views.len()
        )));
    }
    let obj = board.object_points();
    let hs = views
        .iter()
        .map(|v| {
            if v.corners.len() != obj.len() {
                return Err(CameraError::Calibration(format!(
                    "view '{}' has {} corners, the {} board has {}",
                    v.name,
                    v.corners.len(),
                    board.size,
                    obj.len()
                )));
            }
            homography(&obj, &v.corners)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let strength = hs
        .iter()
        .map(|h| perspective_strength(h, &obj))
        .fold(0.0, f64::max);
    if strength < 0.01 {
        return Err(CameraError::Calibration(format!(
            "degenerate views: all {} boards are nearly fronto-parallel (largest perspective \
             change across a board {:.2} %); tilt the board 20-45 degrees in several views",
            views.len(),
            strength * 100.0
        )));
    }
    // Work in pixel coordinates centred and scaled by the image size for conditioning.
    let s = f64::from(width + height) / 2.0;
    let (c0, c1) = (
        (f64::from(width) - 1.0) / 2.0,
        (f64::from(height) - 1.0) / 2.0,
    );
    let nmat = Matrix3::new(1.0 / s, 0.0, -c0 / s, 0.0, 1.0 / s, -c1 / s, 0.0, 0.0, 1.0);
    let mut a = DMatrix::<f64>::zeros(2 * hs.len() + 1, 6);
    for (k, h) in hs.iter().enumerate() {
        let hn = nmat * h;
        let hcol = |i: usize| hn.column(i).into_owned();
        let vij = |i: usize, j: usize| {
            let (hi, hj) = (hcol(i), hcol(j));
            [
                hi[0] * hj[0],
                hi[0] * hj[1] + hi[1] * hj[0],
                hi[1] * hj[1],
                hi[2] * hj[0] + hi[0] * hj[2],
                hi[2] * hj[1] + hi[1] * hj[2],
                hi[2] * hj[2],
            ]
        };
        let (v12, v11, v22) = (vij(0, 1), vij(0, 0), vij(1, 1));
        let hn_norm = hn.norm();
        for c in 0..6 {
            a[(2 * k, c)] = v12[c] / (hn_norm * hn_norm);
            a[(2 * k + 1, c)] = (v11[c] - v22[c]) / (hn_norm * hn_norm);
        }
    }
    // Zero skew: B12 = 0.
    a[(2 * hs.len(), 1)] = 1.0;
    let b = smallest_right_singular_vector(a)?;
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let den = b11 * b22 - b12 * b12;
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    let alpha2 = lambda / b11;
    let beta2 = lambda * b11 / den;
    if !(alpha2 > 0.0 && beta2 > 0.0 && alpha2.is_finite() && beta2.is_finite()) {
        return Err(CameraError::Calibration(
            "degenerate views: Zhang's closed form has no positive-definite solution \
             (too little variety of board orientation)"
                .into(),
        ));
    }
    let (alpha, beta) = (alpha2.sqrt(), beta2.sqrt());
    let u0 = -b13 * alpha2 / lambda;
    let kn = Matrix3::new(alpha, 0.0, u0, 0.0, beta, v0, 0.0, 0.0, 1.0);
    let ninv = nmat
        .try_inverse()
        .ok_or_else(|| CameraError::Calibration("image size".into()))?;
    let k = ninv * kn;
    let camera = PinholeCamera::new(
        width,
        height,
        lens,
        [k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)]],
        &vec![0.0; lens.n_distortion()],
    )?;
    let poses = hs
        .iter()
        .map(|h| pose_from_homography(&k, h))
        .collect::<Result<Vec<_>, _>>()?;
    Ok((camera, poses))
}
