//! Multi-position calibration of a tri-axis accelerometer.
//!
//! Every model maps a (normalised) reading `v` to the specific force `a` in g in the sensor's
//! orthogonalised frame, `a = M (v - b)`:
//!
//! - [`CalibrationModel::Triangular9`], the imu_tk model `a = T K (v - b)`: `T` unit upper
//!   triangular (`T[0][1] = t_xy`, `T[0][2] = t_xz`, `T[1][2] = t_yz`, the misalignment),
//!   `K = diag(k)` the scale (g per reading unit), `b` the bias (reading units). Parameter
//!   order `b_x b_y b_z k_x k_y k_z t_xy t_xz t_yz`. The frame is the sensor's own: x along the
//!   sensor's x axis, y in the sensor's xy plane.
//! - [`CalibrationModel::Affine12`], `a = M (v - b)` with `M` a full 3x3 matrix: parameter order
//!   `b_x b_y b_z m_xx m_xy m_xz m_yx ... m_zz`. Fitted on `|a| - 1` it has only 9
//!   identifiable parameters: `M` and `R M` fit equally well for every rotation `R`, so the
//!   rank of its Jacobian is 9, its fit equals the 9-parameter one, and AIC (with k = 12)
//!   always prefers the 9-parameter model. It is fitted and reported so that this is visible;
//!   its standard errors are those of the minimum-norm gauge (the rotation closest to the
//!   starting point).
//! - [`CalibrationModel::SixPosition`], the same `a = M (v - b)` from six poses of known
//!   orientation (+1 g and -1 g on each axis), in closed form.
//!
//! The multi-position models are fitted by Levenberg–Marquardt (analytic Jacobian, SVD steps)
//! on `r_k = |a_k| - 1` over N static poses of unknown orientation, started from a sphere fit.

use laserprof_stats::nls::{Evaluation, JacobianSvd, NlsOptions, levenberg_marquardt};
use nalgebra::{DMatrix, DVector, Matrix3, SymmetricEigen, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{AccelError, Result};
use crate::readings::StaticPose;

/// The calibration models.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum CalibrationModel {
    /// imu_tk's 9 parameters: bias, scale and three misalignment angles.
    #[serde(rename = "imu-tk-9")]
    Triangular9,
    /// The full affine model, 12 parameters (9 identifiable from |a| alone).
    #[serde(rename = "affine-12")]
    Affine12,
    /// The six-position closed form (known orientations, 12 parameters).
    #[serde(rename = "six-position")]
    SixPosition,
}

impl CalibrationModel {
    /// The number of parameters.
    pub fn parameter_count(self) -> usize {
        match self {
            Self::Triangular9 => 9,
            Self::Affine12 | Self::SixPosition => 12,
        }
    }

    /// The parameter names, in order.
    pub fn parameter_names(self) -> Vec<String> {
        let mut names: Vec<String> = ["bias_x", "bias_y", "bias_z"].map(String::from).to_vec();
        match self {
            Self::Triangular9 => {
                names.extend(
                    [
                        "scale_x",
                        "scale_y",
                        "scale_z",
                        "misalign_xy",
                        "misalign_xz",
                        "misalign_yz",
                    ]
                    .map(String::from),
                );
            }
            Self::Affine12 | Self::SixPosition => {
                for r in ["x", "y", "z"] {
                    for c in ["x", "y", "z"] {
                        names.push(format!("m_{r}{c}"));
                    }
                }
            }
        }
        names
    }

    /// The unit of each parameter (`reading` is the unit of the normalised reading).
    fn parameter_units(self) -> Vec<&'static str> {
        let mut units = vec!["reading"; 3];
        match self {
            Self::Triangular9 => units.extend(["g/reading"; 3].iter().chain(&["1"; 3])),
            Self::Affine12 | Self::SixPosition => units.extend(["g/reading"; 9]),
        }
        units
    }

    /// The name used in files and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Triangular9 => "imu-tk-9",
            Self::Affine12 => "affine-12",
            Self::SixPosition => "six-position",
        }
    }
}

/// One fitted parameter with its standard error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Parameter {
    /// The parameter's name (see [`CalibrationModel::parameter_names`]).
    pub name: String,
    /// Its value.
    pub value: f64,
    /// Its standard error (from the Jacobian at the solution, RSS/(n - rank)).
    pub se: f64,
    /// Its unit: `reading` (the normalised reading's unit), `g/reading`, or `1`.
    pub unit: String,
}

/// A fitted calibration: the model, its parameters with standard errors and covariance, and
/// how well it fits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// The model.
    pub model: CalibrationModel,
    /// The parameters in the model's order.
    pub parameters: Vec<Parameter>,
    /// Their covariance (rows), in the same order.
    pub covariance: Vec<Vec<f64>>,
    /// The bias `b` (reading units).
    pub bias: [f64; 3],
    /// The matrix `M` (rows) of `a = M (v - b)`; `T K` for the 9-parameter model.
    pub matrix: [[f64; 3]; 3],
    /// The residuals, g: `|a_k| - 1` per pose, or for six-position the components of
    /// `a_k - g_k` (x, y, z per pose).
    pub residuals_g: Vec<f64>,
    /// Root mean square of the residuals, g.
    pub residual_rms_g: f64,
    /// Standard error of regression `sqrt(RSS / (n - rank))`, g; `None` with no degrees of
    /// freedom.
    pub ser_g: Option<f64>,
    /// Akaike's information criterion, `n ln(RSS/n) + 2k` with k the nominal parameter count.
    pub aic: f64,
    /// Number of residuals.
    pub n_residuals: usize,
    /// Numerical rank of the Jacobian at the solution.
    pub rank: usize,
    /// Condition number of the column-scaled Jacobian at the solution; `None` when a singular
    /// value is exactly zero (the affine model's gauge directions can be).
    pub condition: Option<f64>,
    /// LM iterations (0 for the closed form).
    pub iterations: usize,
    /// The static poses used, in order.
    pub poses: Vec<StaticPose>,
    /// Pooled per-axis standard deviation of a single reading over the poses (reading units),
    /// used as the reading noise when propagating tilt uncertainty.
    pub reading_noise_sd: [f64; 3],
    /// Caveats (rank deficiency, the gauge of the affine model).
    pub notes: Vec<String>,
}

/// Smallest eigenvalue of the mean outer product of the pose directions that a calibration
/// accepts. Directions uniform on the sphere give 1/3; poses within about 15 deg of a plane or
/// one axis give less than 0.05, and leave bias and scale along the missing direction
/// confounded.
pub const MIN_DIRECTION_SPREAD: f64 = 0.05;

/// Fits a multi-position model (9 or 12 parameters) to N static poses of unknown orientation.
///
/// # Errors
/// [`AccelError::InvalidParameter`] for the six-position model (use
/// [`calibrate_six_position`]); [`AccelError::TooFew`] with fewer than k + 1 poses;
/// [`AccelError::Degenerate`] when the poses do not span enough directions
/// ([`MIN_DIRECTION_SPREAD`]) or the fit is rank deficient beyond the model's known gauge;
/// [`AccelError::Fit`] when LM fails.
pub fn calibrate_multi_position(
    poses: &[StaticPose],
    model: CalibrationModel,
) -> Result<Calibration> {
    if model == CalibrationModel::SixPosition {
        return Err(AccelError::InvalidParameter(
            "the six-position model needs labelled poses: use calibrate_six_position".into(),
        ));
    }
    let k = model.parameter_count();
    let need = match model {
        CalibrationModel::Triangular9 => k + 1,
        _ => 10,
    };
    if poses.len() < need {
        return Err(AccelError::TooFew {
            what: format!("static poses for the {} model", model.as_str()),
            got: poses.len(),
            need,
        });
    }
    let readings: Vec<Vector3<f64>> = poses.iter().map(StaticPose::mean_vector).collect();
    let (centre, radius) = sphere_fit(&readings)?;
    let dirs: Vec<Vector3<f64>> = readings.iter().map(|v| (v - centre) / radius).collect();
    check_spread(
        &dirs,
        "before the fit (directions from the sphere fit's centre)",
    )?;

    let mut p0 = vec![centre.x, centre.y, centre.z];
    match model {
        CalibrationModel::Triangular9 => {
            p0.extend([1.0 / radius, 1.0 / radius, 1.0 / radius, 0.0, 0.0, 0.0])
        }
        _ => {
            let m = Matrix3::identity() / radius;
            p0.extend(m.transpose().iter().copied());
        }
    }
    // laserprof-stats' defaults (cost 1e-15, scaled step 1e-12, rank tolerance 1e-9) suit
    // residuals of order 1e-4 g; the budget is raised because Affine12 drifts along its gauge.
    let options = NlsOptions {
        max_iterations: 500,
        ..NlsOptions::default()
    };
    let fit = levenberg_marquardt(&p0, &options, |p| {
        let mut e = Evaluation::zeros(readings.len(), k);
        for (i, v) in readings.iter().enumerate() {
            let (a, da) = evaluate(model, p, v);
            let norm = a.norm();
            e.residuals[i] = norm - 1.0;
            let row = (a.transpose() / norm.max(f64::MIN_POSITIVE)) * &da;
            e.jacobian[i * k..(i + 1) * k].copy_from_slice(row.as_slice());
        }
        Ok::<_, AccelError>(e)
    })?;
    let (rank, condition) = (fit.rank(), fit.condition());
    let identifiable = 9;
    if rank < identifiable {
        return Err(AccelError::Degenerate(format!(
            "the poses determine only {} of the {identifiable} identifiable parameters (Jacobian condition {:.3e}); add poses in more directions",
            rank, condition
        )));
    }
    let mut notes = Vec::new();
    if model == CalibrationModel::Affine12 {
        notes.push(format!(
            "rank {rank} of 12: the rotation part of M is not observable from |a| alone (3 gauge freedoms); standard errors are for the minimum-norm gauge, and AIC with k = 12 penalises the 3 unobservable parameters"
        ));
    }
    let cal = build(
        model,
        poses,
        &fit.params,
        &fit.residuals,
        &fit.covariance(),
        rank,
        condition,
        fit.iterations,
        notes,
    );
    let calibrated: Vec<Vector3<f64>> = readings.iter().map(|v| cal.apply(v)).collect();
    check_spread(&calibrated, "after the fit (calibrated directions)")?;
    Ok(cal)
}

/// The six-position closed form: poses labelled `+x -x +y -y +z -z` (the sensor axis that
/// points up; that axis then reads +1 g), giving `M = S^-1` with `S[:, i] = (v(+i) - v(-i))/2`
/// and `b` the mean of the six readings. Standard errors come from the Jacobian of the 18
/// vector residuals `a_k - g_k` at the closed-form values (6 degrees of freedom).
///
/// # Errors
/// [`AccelError::InvalidParameter`] when a label is missing or repeated;
/// [`AccelError::Degenerate`] when `S` is singular.
pub fn calibrate_six_position(poses: &[StaticPose]) -> Result<Calibration> {
    const LABELS: [&str; 6] = ["+x", "-x", "+y", "-y", "+z", "-z"];
    let mut ordered = Vec::with_capacity(6);
    for label in LABELS {
        let found: Vec<&StaticPose> = poses.iter().filter(|p| p.label == label).collect();
        match found.as_slice() {
            [one] => ordered.push((*one).clone()),
            [] => {
                return Err(AccelError::InvalidParameter(format!(
                    "the six-position model needs poses labelled +x,-x,+y,-y,+z,-z (the axis pointing up); '{label}' is missing"
                )));
            }
            _ => {
                return Err(AccelError::InvalidParameter(format!(
                    "pose label '{label}' appears more than once"
                )));
            }
        }
    }
    let v: Vec<Vector3<f64>> = ordered.iter().map(StaticPose::mean_vector).collect();
    let s = Matrix3::from_columns(&[
        (v[0] - v[1]) / 2.0,
        (v[2] - v[3]) / 2.0,
        (v[4] - v[5]) / 2.0,
    ]);
    let bias = v.iter().sum::<Vector3<f64>>() / 6.0;
    let m = s
        .try_inverse()
        .filter(|m| m.iter().all(|x| x.is_finite()))
        .ok_or_else(|| {
            AccelError::Degenerate(
                "the six readings do not span three directions (S is singular)".into(),
            )
        })?;
    let mut p = vec![bias.x, bias.y, bias.z];
    p.extend(m.transpose().iter().copied());
    let truth: [Vector3<f64>; 6] = [
        Vector3::x(),
        -Vector3::x(),
        Vector3::y(),
        -Vector3::y(),
        Vector3::z(),
        -Vector3::z(),
    ];
    let model = CalibrationModel::SixPosition;
    let mut at = Evaluation::zeros(18, 12);
    for (i, (vi, gi)) in v.iter().zip(&truth).enumerate() {
        let (a, da) = evaluate(model, &p, vi);
        for c in 0..3 {
            let row = 3 * i + c;
            at.residuals[row] = a[c] - gi[c];
            for (col, d) in da.row(c).iter().enumerate() {
                at.jacobian[row * 12 + col] = *d;
            }
        }
    }
    let svd = JacobianSvd::new(&at.jacobian, 12, NlsOptions::default().rank_tolerance)?;
    let rss: f64 = at.residuals.iter().map(|x| x * x).sum();
    let cov = svd.covariance(rss);
    let notes = vec![
        "closed form; standard errors from the 18 vector residuals with 6 degrees of freedom"
            .into(),
    ];
    Ok(build(
        model,
        &ordered,
        &p,
        &at.residuals,
        &cov,
        svd.rank(),
        svd.condition(),
        0,
        notes,
    ))
}

#[allow(clippy::too_many_arguments)]
fn build(
    model: CalibrationModel,
    poses: &[StaticPose],
    p: &[f64],
    residuals: &[f64],
    cov: &[f64],
    rank: usize,
    condition: f64,
    iterations: usize,
    notes: Vec<String>,
) -> Calibration {
    let names = model.parameter_names();
    let units = model.parameter_units();
    let parameters = (0..p.len())
        .map(|i| Parameter {
            name: names[i].clone(),
            value: p[i],
            se: cov[i * p.len() + i].max(0.0).sqrt(),
            unit: units[i].to_string(),
        })
        .collect();
    let n = residuals.len();
    let rss: f64 = residuals.iter().map(|x| x * x).sum();
    let k = model.parameter_count();
    let dof = n.saturating_sub(rank);
    let m = matrix_of(model, p);
    // Pooled variance over the poses (each pose's SD about its own mean).
    let noise = [0, 1, 2].map(|axis| {
        let pooled: f64 =
            poses.iter().map(|q| q.sd[axis].powi(2)).sum::<f64>() / poses.len().max(1) as f64;
        pooled.sqrt()
    });
    Calibration {
        model,
        parameters,
        covariance: (0..k).map(|i| cov[i * k..(i + 1) * k].to_vec()).collect(),
        bias: [p[0], p[1], p[2]],
        matrix: [0, 1, 2].map(|r| [m[(r, 0)], m[(r, 1)], m[(r, 2)]]),
        residuals_g: residuals.to_vec(),
        residual_rms_g: (rss / n as f64).sqrt(),
        ser_g: (dof > 0).then(|| (rss / dof as f64).sqrt()),
        aic: n as f64 * (rss / n as f64).max(f64::MIN_POSITIVE).ln() + 2.0 * k as f64,
        n_residuals: n,
        rank,
        condition: condition.is_finite().then_some(condition),
        iterations,
        poses: poses.to_vec(),
        reading_noise_sd: noise,
        notes,
    }
}

impl Calibration {
    /// The parameter values in the model's order.
    pub fn values(&self) -> Vec<f64> {
        self.parameters.iter().map(|p| p.value).collect()
    }

    /// The matrix `M` of `a = M (v - b)`.
    pub fn matrix3(&self) -> Matrix3<f64> {
        Matrix3::from_fn(|r, c| self.matrix[r][c])
    }

    /// The calibrated specific force (g, sensor frame) of a normalised reading.
    pub fn apply(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.matrix3() * (v - Vector3::from(self.bias))
    }

    /// The calibrated specific force and its 3 x k Jacobian by the parameters.
    pub fn apply_with_jacobian(&self, v: &Vector3<f64>) -> (Vector3<f64>, DMatrix<f64>) {
        evaluate(self.model, &self.values(), v)
    }

    /// The parameter covariance as a matrix.
    pub fn covariance_matrix(&self) -> DMatrix<f64> {
        let k = self.covariance.len();
        DMatrix::from_fn(k, k, |i, j| {
            self.covariance[i].get(j).copied().unwrap_or(0.0)
        })
    }

    /// Checks a calibration read from a file: the parameter count matches the model, every
    /// number is finite, the covariance is k x k and `M` is invertible.
    ///
    /// # Errors
    /// [`AccelError::InvalidParameter`] naming what is wrong.
    pub fn validate(&self) -> Result<()> {
        let k = self.model.parameter_count();
        let bad = |m: String| Err(AccelError::InvalidParameter(m));
        if self.parameters.len() != k {
            return bad(format!(
                "the {} model has {k} parameters, the file gives {}",
                self.model.as_str(),
                self.parameters.len()
            ));
        }
        if self.covariance.len() != k || self.covariance.iter().any(|r| r.len() != k) {
            return bad(format!("the covariance must be {k} x {k}"));
        }
        if self.parameters.iter().any(|p| !p.value.is_finite())
            || self.covariance.iter().flatten().any(|x| !x.is_finite())
        {
            return bad("a parameter or covariance entry is not finite".into());
        }
        let m = matrix_of(self.model, &self.values());
        if (m - self.matrix3()).norm() > 1e-9 * m.norm()
            || Vector3::from(self.bias)
                != Vector3::new(
                    self.parameters[0].value,
                    self.parameters[1].value,
                    self.parameters[2].value,
                )
        {
            return bad("the matrix and bias do not match the parameters".into());
        }
        if m.determinant().abs() < 1e-12 {
            return bad("the calibration matrix is singular".into());
        }
        Ok(())
    }
}

/// The matrix `M` of `a = M (v - b)` for a parameter vector.
fn matrix_of(model: CalibrationModel, p: &[f64]) -> Matrix3<f64> {
    match model {
        CalibrationModel::Triangular9 => {
            let t = Matrix3::new(1.0, p[6], p[7], 0.0, 1.0, p[8], 0.0, 0.0, 1.0);
            t * Matrix3::from_diagonal(&Vector3::new(p[3], p[4], p[5]))
        }
        CalibrationModel::Affine12 | CalibrationModel::SixPosition => {
            Matrix3::from_fn(|r, c| p[3 + 3 * r + c])
        }
    }
}

/// `a = M (v - b)` and its Jacobian by the parameters (3 x k), analytically.
fn evaluate(model: CalibrationModel, p: &[f64], v: &Vector3<f64>) -> (Vector3<f64>, DMatrix<f64>) {
    let d = v - Vector3::new(p[0], p[1], p[2]);
    let m = matrix_of(model, p);
    let a = m * d;
    let k = model.parameter_count();
    let mut j = DMatrix::zeros(3, k);
    for c in 0..3 {
        // da/db_c = -M[:, c]
        for r in 0..3 {
            j[(r, c)] = -m[(r, c)];
        }
    }
    match model {
        CalibrationModel::Triangular9 => {
            let t = Matrix3::new(1.0, p[6], p[7], 0.0, 1.0, p[8], 0.0, 0.0, 1.0);
            let e = Vector3::new(p[3] * d.x, p[4] * d.y, p[5] * d.z);
            for c in 0..3 {
                for r in 0..3 {
                    j[(r, 3 + c)] = t[(r, c)] * d[c];
                }
            }
            j[(0, 6)] = e.y;
            j[(0, 7)] = e.z;
            j[(1, 8)] = e.z;
        }
        CalibrationModel::Affine12 | CalibrationModel::SixPosition => {
            for r in 0..3 {
                for c in 0..3 {
                    j[(r, 3 + 3 * r + c)] = d[c];
                }
            }
        }
    }
    (a, j)
}

/// Least-squares sphere through the readings: `|v|^2 = 2 c.v + (r^2 - |c|^2)`, solved by SVD.
fn sphere_fit(readings: &[Vector3<f64>]) -> Result<(Vector3<f64>, f64)> {
    let n = readings.len();
    let x = DMatrix::from_fn(n, 4, |i, c| if c < 3 { 2.0 * readings[i][c] } else { 1.0 });
    let y = DVector::from_iterator(n, readings.iter().map(Vector3::norm_squared));
    let svd = x.svd(true, true);
    let s = &svd.singular_values;
    if s.min() <= 1e-10 * s.max() {
        return Err(AccelError::Degenerate(
            "the pose readings lie on a plane or a line (the poses span too few directions): they cannot determine the sensor's bias and scale".into(),
        ));
    }
    let sol = svd
        .solve(&y, 0.0)
        .map_err(|e| AccelError::Degenerate(format!("sphere fit failed: {e}")))?;
    let c = Vector3::new(sol[0], sol[1], sol[2]);
    let r2 = sol[3] + c.norm_squared();
    if !(r2.is_finite() && r2 > 0.0) {
        return Err(AccelError::Degenerate(
            "the pose readings do not lie near a sphere".into(),
        ));
    }
    Ok((c, r2.sqrt()))
}

/// The smallest eigenvalue of the mean outer product of the unit directions.
pub fn direction_spread(vectors: &[Vector3<f64>]) -> f64 {
    let mut s = Matrix3::zeros();
    let mut n = 0usize;
    for v in vectors {
        let norm = v.norm();
        if norm > 0.0 && norm.is_finite() {
            let u = v / norm;
            s += u * u.transpose();
            n += 1;
        }
    }
    if n == 0 {
        return 0.0;
    }
    SymmetricEigen::new(s / n as f64).eigenvalues.min()
}

fn check_spread(vectors: &[Vector3<f64>], when: &str) -> Result<()> {
    let spread = direction_spread(vectors);
    if spread.is_nan() || spread < MIN_DIRECTION_SPREAD {
        return Err(AccelError::Degenerate(format!(
            "the poses do not span enough directions {when}: smallest eigenvalue of the direction scatter is {spread:.4}, need >= {MIN_DIRECTION_SPREAD} (1/3 when spread evenly); add poses with each axis up and down"
        )));
    }
    Ok(())
}

// Here rather than in `readings`, so that readings need not know the calibration.
impl StaticPose {
    /// The sensor specific force of the window: `cal` applied to its (normalised) mean, or the
    /// mean itself without a calibration.
    pub fn specific_force(&self, cal: Option<&Calibration>) -> Vector3<f64> {
        let v = self.mean_vector();
        cal.map_or(v, |c| c.apply(&v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(label: &str, v: Vector3<f64>) -> StaticPose {
        StaticPose {
            label: label.into(),
            t_start: 0.0,
            t_end: 1.0,
            n: 100,
            mean: v.into(),
            sd: [1e-3; 3],
        }
    }

    /// Directions spread over the sphere (a spiral), no noise.
    fn directions(n: usize) -> Vec<Vector3<f64>> {
        (0..n)
            .map(|i| {
                let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
                let phi = i as f64 * 2.399_963;
                let r = (1.0 - z * z).sqrt();
                Vector3::new(r * phi.cos(), r * phi.sin(), z)
            })
            .collect()
    }

    fn truth_9() -> (Matrix3<f64>, Vector3<f64>) {
        let t = Matrix3::new(1.0, 0.012, -0.008, 0.0, 1.0, 0.015, 0.0, 0.0, 1.0);
        let k = Matrix3::from_diagonal(&Vector3::new(1.52, 1.47, 1.50));
        (t * k, Vector3::new(1.65, 1.62, 1.68))
    }

    #[test]
    fn exact_data_recovers_the_9_parameter_model() {
        let (m, b) = truth_9();
        let minv = m.try_inverse().unwrap();
        let poses: Vec<StaticPose> = directions(20)
            .iter()
            .enumerate()
            .map(|(i, a)| pose(&format!("p{i}"), b + minv * a))
            .collect();
        let cal = calibrate_multi_position(&poses, CalibrationModel::Triangular9).unwrap();
        assert!((cal.matrix3() - m).norm() < 1e-9, "{:?}", cal.matrix);
        assert!((Vector3::from(cal.bias) - b).norm() < 1e-9);
        assert!(cal.residual_rms_g < 1e-10);
        assert_eq!(cal.rank, 9);
        cal.validate().unwrap();
        // The affine model fits equally well, with rank 9 of 12.
        let aff = calibrate_multi_position(&poses, CalibrationModel::Affine12).unwrap();
        assert_eq!(aff.rank, 9);
        assert!(aff.residual_rms_g < 1e-9);
        assert!(!aff.notes.is_empty());
        for v in poses.iter().map(StaticPose::mean_vector) {
            assert!((aff.apply(&v).norm() - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn analytic_jacobian_matches_finite_differences() {
        for model in [CalibrationModel::Triangular9, CalibrationModel::Affine12] {
            let mut p = vec![0.1, -0.2, 0.05, 1.1, 0.9, 1.05];
            if model == CalibrationModel::Triangular9 {
                p.extend([0.01, -0.02, 0.03]);
            } else {
                p.extend([0.01, -0.02, 0.03, 0.04, 0.05, 0.06]);
            }
            let v = Vector3::new(0.3, -0.5, 0.8);
            let (_, j) = evaluate(model, &p, &v);
            for c in 0..p.len() {
                let h = 1e-6;
                let mut q = p.clone();
                q[c] += h;
                let (ap, _) = evaluate(model, &q, &v);
                q[c] -= 2.0 * h;
                let (am, _) = evaluate(model, &q, &v);
                let fd = (ap - am) / (2.0 * h);
                for r in 0..3 {
                    assert!(
                        (fd[r] - j[(r, c)]).abs() < 1e-8,
                        "{model:?} param {c} row {r}"
                    );
                }
            }
        }
    }

    #[test]
    fn poses_near_one_direction_are_refused() {
        let (m, b) = truth_9();
        let minv = m.try_inverse().unwrap();
        // 15 poses within about 10 deg of +z.
        let poses: Vec<StaticPose> = (0..15)
            .map(|i| {
                let ang = i as f64 * 0.42;
                let tilt = 0.05 + 0.012 * i as f64;
                let a = Vector3::new(tilt * ang.cos(), tilt * ang.sin(), 1.0).normalize();
                pose(&format!("p{i}"), b + minv * a)
            })
            .collect();
        let e = calibrate_multi_position(&poses, CalibrationModel::Triangular9).unwrap_err();
        assert!(matches!(e, AccelError::Degenerate(_)), "{e}");
        assert!(e.to_string().contains("directions"), "{e}");
    }

    #[test]
    fn too_few_poses_are_refused() {
        let poses: Vec<StaticPose> = directions(8).iter().map(|a| pose("p", *a)).collect();
        let e = calibrate_multi_position(&poses, CalibrationModel::Triangular9).unwrap_err();
        assert!(
            matches!(
                e,
                AccelError::TooFew {
                    got: 8,
                    need: 10,
                    ..
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn six_position_closed_form_inverts_an_affine_sensor() {
        let m = Matrix3::new(1.5, 0.02, -0.01, 0.015, 1.48, 0.03, -0.02, 0.01, 1.52);
        let b = Vector3::new(1.6, 1.7, 1.65);
        let minv = m.try_inverse().unwrap();
        let labels = ["+z", "-x", "+x", "-y", "+y", "-z"];
        let up = [
            Vector3::z(),
            -Vector3::x(),
            Vector3::x(),
            -Vector3::y(),
            Vector3::y(),
            -Vector3::z(),
        ];
        let poses: Vec<StaticPose> = labels
            .iter()
            .zip(&up)
            .map(|(l, g)| pose(l, b + minv * g))
            .collect();
        let cal = calibrate_six_position(&poses).unwrap();
        assert!((cal.matrix3() - m).norm() < 1e-12);
        assert!((Vector3::from(cal.bias) - b).norm() < 1e-12);
        assert_eq!(cal.poses[0].label, "+x");
        let e = calibrate_six_position(&poses[..5]).unwrap_err();
        assert!(e.to_string().contains("'-z' is missing"), "{e}");
    }
}
