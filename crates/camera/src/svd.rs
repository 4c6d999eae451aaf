//! The least-squares null vector of a homogeneous system, shared by Zhang's homographies and
//! the laser-plane fit, and the inverse Gram matrix of a Jacobian for covariances.

use nalgebra::{DMatrix, DVector};

use crate::CameraError;

/// The unit right singular vector of `a` for its smallest singular value: the least-squares
/// null vector of a homogeneous system, or the normal of a plane through centred points.
pub(crate) fn smallest_right_singular_vector(a: DMatrix<f64>) -> Result<DVector<f64>, CameraError> {
    // Pad to at least as many rows as columns so the SVD gives the full right basis.
    let a = if a.nrows() < a.ncols() {
        let mut p = DMatrix::zeros(a.ncols(), a.ncols());
        p.rows_mut(0, a.nrows()).copy_from(&a);
        p
    } else {
        a
    };
    let svd = a.svd(false, true);
    let vt = svd
        .v_t
        .ok_or_else(|| CameraError::Calibration("SVD failed".into()))?;
    let (imin, _) = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .ok_or_else(|| CameraError::Calibration("empty system".into()))?;
    Ok(vt.row(imin).transpose())
}

/// `(J^T J)^-1` from the SVD of `j` (never the normal equations): the unscaled covariance of
/// a least-squares fit with Jacobian `j`.
///
/// # Errors
/// [`CameraError::Calibration`] when `j` is rank-deficient.
pub(crate) fn inverse_gram(j: DMatrix<f64>) -> Result<DMatrix<f64>, CameraError> {
    let n = j.ncols();
    let svd = j.svd(false, true);
    let vt = svd
        .v_t
        .ok_or_else(|| CameraError::Calibration("SVD failed".into()))?;
    let s = &svd.singular_values;
    if s.len() < n || s.min() <= 1e-12 * s.max() {
        return Err(CameraError::Calibration(
            "the Jacobian is rank-deficient: the parameters are not determined".into(),
        ));
    }
    Ok(DMatrix::from_fn(n, n, |a, b| {
        (0..n)
            .map(|m| vt[(m, a)] * vt[(m, b)] / (s[m] * s[m]))
            .sum()
    }))
}
