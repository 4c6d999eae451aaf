//! Mounting alignment: the rotation from the sensor's frame to the robot's.
//!
//! Convention: `G_robot = R s`, column vectors, where `s` is the sensor's specific force (the
//! calibrated reading, or the normalised reading without a calibration) and `G_robot` is the
//! specific force in the robot frame (x forward, y left, z up; +1 g on z when level and
//! upright). `R = Rz(yaw) Ry(pitch) Rx(roll)` gives the mount angles.
//!
//! - From a level reading alone only the mount pitch and roll are observable (gravity says
//!   nothing about a rotation about itself); the mount yaw is set to 0 by convention, i.e.
//!   `R = Ry(pitch) Rx(roll)`.
//! - From two or more reference attitudes (level plus a known tilt, or several) the full
//!   rotation is Wahba's problem, solved by SVD.
//! - The dissertation's direction-cosine matrix (Eq. 6.7) is kept in the dissertation's own layout
//!   and convention, `V' = v M` (row vector times matrix, Eq. 6.8), where `V'` is the
//!   dissertation's gravity-direction vector (a level robot gives `(0, 0, -1)`, Eq. 6.4); so the
//!   specific force is `G_robot = -V' = -M^T v`.

use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

use crate::calibrate::Calibration;
use crate::error::{AccelError, Result};
use crate::readings::StaticPose;

/// How an alignment was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AlignmentMethod {
    /// One level reading: mount pitch and roll; yaw unobservable, set to 0.
    Level,
    /// Two or more reference attitudes: Wahba's problem by SVD.
    Wahba,
    /// A given direction-cosine matrix in the dissertation's layout (row vector times matrix).
    SeedMatrix,
}

/// The orthonormality defect of a direction-cosine matrix.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OrthonormalityDefect {
    /// Euclidean norm of each column (1 for a rotation).
    pub column_norms: [f64; 3],
    /// Euclidean norm of each row (1 for a rotation).
    pub row_norms: [f64; 3],
    /// Largest |cosine| between two columns (0 for a rotation).
    pub max_column_cosine: f64,
    /// Frobenius norm of `M^T M - I`.
    pub frobenius: f64,
    /// Determinant (1 for a rotation).
    pub determinant: f64,
}

/// A direction-cosine matrix in the dissertation's layout: `V' = v M` (Eq. 6.8).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeedMatrix {
    m: Matrix3<f64>,
}

impl SeedMatrix {
    /// The dissertation's Eq. 6.7.
    pub fn seed_eq_6_7() -> Self {
        Self {
            m: Matrix3::new(
                0.9922, -0.1233, -0.0182, 0.1232, 0.9924, -5.5546e-3, 0.0191, 3.0409e-3, 1.0225,
            ),
        }
    }

    /// Parses `'a,b,c;d,e,f;g,h,i'` (rows separated by `;`, entries by `,`; the layout of the
    /// the dissertation's Eq. 6.7).
    ///
    /// # Errors
    /// [`AccelError::Matrix`] for a wrong shape, a non-number, a non-finite entry, or a
    /// singular matrix.
    pub fn parse(text: &str) -> Result<Self> {
        let rows: Vec<&str> = text.trim().split(';').collect();
        if rows.len() != 3 {
            return Err(AccelError::Matrix(format!(
                "'{text}': expected 3 rows separated by ';', found {}",
                rows.len()
            )));
        }
        let mut m = Matrix3::zeros();
        for (r, row) in rows.iter().enumerate() {
            let entries: Vec<&str> = row.split(',').map(str::trim).collect();
            if entries.len() != 3 {
                return Err(AccelError::Matrix(format!(
                    "row {}: '{row}': expected 3 entries separated by ',', found {}",
                    r + 1,
                    entries.len()
                )));
            }
            for (c, e) in entries.iter().enumerate() {
                let x: f64 = e.parse().map_err(|_| {
                    AccelError::Matrix(format!(
                        "row {}, column {}: '{e}' is not a number",
                        r + 1,
                        c + 1
                    ))
                })?;
                m[(r, c)] = x;
            }
        }
        Self::from_matrix(m)
    }

    /// Wraps a matrix given in the dissertation's layout.
    ///
    /// # Errors
    /// [`AccelError::Matrix`] for a non-finite entry or a singular matrix (|det| below 1e-6 of
    /// the product of the column norms).
    pub fn from_matrix(m: Matrix3<f64>) -> Result<Self> {
        if m.iter().any(|x| !x.is_finite()) {
            return Err(AccelError::Matrix("an entry is not finite".into()));
        }
        let scale: f64 = m.column_iter().map(|c| c.norm()).product();
        let det = m.determinant();
        if scale.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) || det.abs() < 1e-6 * scale
        {
            return Err(AccelError::Matrix(format!(
                "the matrix is singular (determinant {det:.3e}): it cannot map readings to a direction"
            )));
        }
        Ok(Self { m })
    }

    /// The matrix as written (the dissertation's layout).
    pub fn matrix(&self) -> Matrix3<f64> {
        self.m
    }

    /// The dissertation's Eq. 6.8: the row vector `v` times the matrix, `V' = v M`.
    pub fn apply(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.m.transpose() * v
    }

    /// How far the matrix is from a rotation.
    pub fn defect(&self) -> OrthonormalityDefect {
        let m = self.m;
        let cols: Vec<Vector3<f64>> = m.column_iter().map(|c| c.into_owned()).collect();
        let mut max_cos: f64 = 0.0;
        for i in 0..3 {
            for j in (i + 1)..3 {
                max_cos =
                    max_cos.max((cols[i].dot(&cols[j]) / (cols[i].norm() * cols[j].norm())).abs());
            }
        }
        OrthonormalityDefect {
            column_norms: [cols[0].norm(), cols[1].norm(), cols[2].norm()],
            row_norms: [0, 1, 2].map(|r| m.row(r).norm()),
            max_column_cosine: max_cos,
            frobenius: (m.transpose() * m - Matrix3::identity()).norm(),
            determinant: m.determinant(),
        }
    }

    /// The rotation nearest the matrix in the Frobenius norm (SVD, `U diag(1, 1, det) V^T`),
    /// in the same dissertation's layout. Offered, never imposed.
    pub fn nearest_rotation(&self) -> Matrix3<f64> {
        nearest_rotation(&self.m)
    }

    /// The alignment record for this matrix (`G_robot = -M^T s`).
    pub fn alignment(&self) -> Alignment {
        let a = -self.m.transpose();
        Alignment {
            method: AlignmentMethod::SeedMatrix,
            matrix: rows_of(&a),
            mount_roll_deg: None,
            mount_pitch_deg: None,
            mount_yaw_deg: None,
            residuals_deg: Vec::new(),
            convention: "seed layout: V' = v M (row vector times matrix, Eq. 6.8), V' the gravity direction (level: (0,0,-1)); laserprof's specific force G_robot = -V' = matrix s".into(),
            seed_matrix: Some(rows_of(&self.m)),
            defect: Some(self.defect()),
            nearest_rotation: Some(rows_of(&self.nearest_rotation())),
        }
    }
}

/// The rotation nearest `m` in the Frobenius norm (SVD with the determinant fixed to +1).
pub fn nearest_rotation(m: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = m.svd(true, true);
    match (svd.u, svd.v_t) {
        (Some(u), Some(vt)) => {
            let d = (u * vt).determinant().signum();
            u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * vt
        }
        _ => Matrix3::identity(),
    }
}

/// A mounting alignment: `G_robot = matrix s`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Alignment {
    /// How it was obtained.
    pub method: AlignmentMethod,
    /// The linear map (rows) from sensor specific force to robot specific force. A rotation
    /// for [`AlignmentMethod::Level`] and [`AlignmentMethod::Wahba`]; `-M^T` for the dissertation's
    /// matrix.
    pub matrix: [[f64; 3]; 3],
    /// Mount roll (rotation about x), deg; `None` for a dissertation's matrix.
    pub mount_roll_deg: Option<f64>,
    /// Mount pitch (rotation about y), deg; `None` for a dissertation's matrix.
    pub mount_pitch_deg: Option<f64>,
    /// Mount yaw (rotation about z), deg; `None` when unobservable (level reading alone) or
    /// for a dissertation's matrix.
    pub mount_yaw_deg: Option<f64>,
    /// Angle between each reference's rotated reading and its known direction, deg.
    pub residuals_deg: Vec<f64>,
    /// The convention in words.
    pub convention: String,
    /// The seed-layout matrix as given, for [`AlignmentMethod::SeedMatrix`].
    pub seed_matrix: Option<[[f64; 3]; 3]>,
    /// Its orthonormality defect.
    pub defect: Option<OrthonormalityDefect>,
    /// The nearest rotation in the dissertation's layout (offered, not applied).
    pub nearest_rotation: Option<[[f64; 3]; 3]>,
}

impl Alignment {
    /// The map as a matrix.
    pub fn matrix3(&self) -> Matrix3<f64> {
        Matrix3::from_fn(|r, c| self.matrix[r][c])
    }

    /// The robot-frame specific force of a sensor specific force.
    pub fn to_robot(&self, s: &Vector3<f64>) -> Vector3<f64> {
        self.matrix3() * s
    }

    /// Checks an alignment read from a file: finite and non-singular; a rotation unless it is
    /// a dissertation's matrix.
    ///
    /// # Errors
    /// [`AccelError::Matrix`] naming what is wrong.
    pub fn validate(&self) -> Result<()> {
        let m = self.matrix3();
        if m.iter().any(|x| !x.is_finite()) {
            return Err(AccelError::Matrix(
                "an alignment entry is not finite".into(),
            ));
        }
        match self.method {
            AlignmentMethod::SeedMatrix => SeedMatrix::from_matrix(-m.transpose()).map(|_| ()),
            _ => {
                let defect = (m.transpose() * m - Matrix3::identity()).norm();
                if defect > 1e-6 || m.determinant() < 0.0 {
                    return Err(AccelError::Matrix(format!(
                        "a {:?} alignment must be a rotation (|R^T R - I| = {defect:.2e})",
                        self.method
                    )));
                }
                Ok(())
            }
        }
    }

    fn from_rotation(method: AlignmentMethod, r: &Matrix3<f64>, residuals_deg: Vec<f64>) -> Self {
        let (roll, pitch, yaw) = Rotation3::from_matrix_unchecked(*r).euler_angles();
        let observable_yaw = method == AlignmentMethod::Wahba;
        Self {
            method,
            matrix: rows_of(r),
            mount_roll_deg: Some(roll.to_degrees()),
            mount_pitch_deg: Some(pitch.to_degrees()),
            mount_yaw_deg: observable_yaw.then(|| yaw.to_degrees()),
            residuals_deg,
            convention: if observable_yaw {
                "G_robot = R s; R = Rz(yaw) Ry(pitch) Rx(roll); robot x forward, y left, z up"
                    .into()
            } else {
                "G_robot = R s; R = Ry(pitch) Rx(roll): the rotation about gravity (mount yaw) is unobservable from a level reading and set to 0; robot x forward, y left, z up".into()
            },
            seed_matrix: None,
            defect: None,
            nearest_rotation: None,
        }
    }
}

fn rows_of(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|r| [m[(r, 0)], m[(r, 1)], m[(r, 2)]])
}

/// The mount alignment from a level reading: `R = Ry(pitch) Rx(roll)` with the pitch and roll
/// of the reading (the atan2 forms), so that `R s_level` points along +z.
///
/// # Errors
/// [`AccelError::Degenerate`] for a zero or non-finite reading, or one within 0.5 deg of
/// horizontal-x (mount roll undefined).
pub fn align_level(s_level: &Vector3<f64>) -> Result<Alignment> {
    let n = s_level.norm();
    if !(n.is_finite() && n > 0.0) {
        return Err(AccelError::Degenerate(
            "the level reading is zero or not finite".into(),
        ));
    }
    let u = s_level / n;
    let h = u.y.hypot(u.z);
    if h < 0.5f64.to_radians().sin() {
        return Err(AccelError::Degenerate(
            "the level reading lies along the sensor's x axis: the mount roll is undefined".into(),
        ));
    }
    let pitch = (-u.x).atan2(h);
    let roll = u.y.atan2(u.z);
    let r = Rotation3::from_euler_angles(roll, pitch, 0.0).into_inner();
    let residual = (r * u).angle(&Vector3::z()).to_degrees();
    Ok(Alignment::from_rotation(
        AlignmentMethod::Level,
        &r,
        vec![residual],
    ))
}

/// The axis a reference tilt is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TiltAxis {
    /// A roll about the robot's x axis.
    X,
    /// A pitch about the robot's y axis.
    Y,
}

/// The robot-frame specific force (unit) of a robot tilted by `angle_rad` about `axis` from
/// level: a pitch `theta` gives `(-sin theta, 0, cos theta)`, a roll `phi` gives
/// `(0, sin phi, cos phi)` (the attitude `Rz Ry(theta) Rx(phi)`, see [`crate::tilt`]).
pub fn reference_direction(angle_rad: f64, axis: TiltAxis) -> Vector3<f64> {
    match axis {
        TiltAxis::Y => Vector3::new(-angle_rad.sin(), 0.0, angle_rad.cos()),
        TiltAxis::X => Vector3::new(0.0, angle_rad.sin(), angle_rad.cos()),
    }
}

/// One reference attitude for Wahba's problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// The sensor's specific force at this attitude (any length; only its direction is used).
    pub measured: Vector3<f64>,
    /// The known robot-frame specific force direction at this attitude.
    pub robot: Vector3<f64>,
    /// Weight (for example 1/sigma^2 of the direction); equal weights are fine.
    pub weight: f64,
}

impl Reference {
    /// The reference of a static window whose robot-frame direction is known: its specific
    /// force ([`StaticPose::specific_force`]), weighted by the inverse variance of its direction, `1 / se^2` with `se = |standard error
    /// of the mean| / |specific force|`; weight 1 when that is zero or not finite (a window
    /// without spread).
    pub fn from_window(pose: &StaticPose, cal: Option<&Calibration>, robot: Vector3<f64>) -> Self {
        let measured = pose.specific_force(cal);
        let se = pose.standard_error().norm() / measured.norm().max(f64::MIN_POSITIVE);
        let weight = if se > 0.0 && se.is_finite() {
            1.0 / (se * se)
        } else {
            1.0
        };
        Self {
            measured,
            robot,
            weight,
        }
    }
}

/// The full mount rotation from two or more reference attitudes: Wahba's problem,
/// `min sum w |b_i - R r_i|^2` over rotations, solved by the SVD of `B = sum w b_i r_i^T`.
///
/// # Errors
/// [`AccelError::TooFew`] with fewer than two references; [`AccelError::Degenerate`] when the
/// measured (or the known) directions are all within 0.5 deg of parallel, or a reading is zero.
pub fn align_references(references: &[Reference]) -> Result<Alignment> {
    if references.len() < 2 {
        return Err(AccelError::TooFew {
            what: "reference attitudes for a full alignment".into(),
            got: references.len(),
            need: 2,
        });
    }
    let mut pairs = Vec::with_capacity(references.len());
    for (i, r) in references.iter().enumerate() {
        let (nm, nr) = (r.measured.norm(), r.robot.norm());
        if !(nm.is_finite()
            && nm > 0.0
            && nr.is_finite()
            && nr > 0.0
            && r.weight.is_finite()
            && r.weight > 0.0)
        {
            return Err(AccelError::Degenerate(format!(
                "reference {}: zero or non-finite reading, direction or weight",
                i + 1
            )));
        }
        pairs.push((r.measured / nm, r.robot / nr, r.weight));
    }
    let min_sin = 0.5f64.to_radians().sin();
    let measured: Vec<Vector3<f64>> = pairs.iter().map(|p| p.0).collect();
    let known: Vec<Vector3<f64>> = pairs.iter().map(|p| p.1).collect();
    if largest_cross(&measured) < min_sin || largest_cross(&known) < min_sin {
        return Err(AccelError::Degenerate(
            "the reference attitudes are parallel (within 0.5 deg): they cannot fix the rotation about gravity; tilt the robot for the second reference".into(),
        ));
    }
    let b: Matrix3<f64> = pairs.iter().map(|(r, g, w)| *w * g * r.transpose()).sum();
    let r = nearest_rotation(&b);
    let residuals = pairs
        .iter()
        .map(|(m, g, _)| (r * m).angle(g).to_degrees())
        .collect();
    Ok(Alignment::from_rotation(
        AlignmentMethod::Wahba,
        &r,
        residuals,
    ))
}

/// The largest |u_i x u_j| over pairs of unit vectors: the sine of the widest angle.
fn largest_cross(units: &[Vector3<f64>]) -> f64 {
    let mut best: f64 = 0.0;
    for i in 0..units.len() {
        for j in (i + 1)..units.len() {
            best = best.max(units[i].cross(&units[j]).norm());
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn window(mean: [f64; 3], sd: [f64; 3], n: usize) -> StaticPose {
        StaticPose {
            label: "w".into(),
            t_start: 0.0,
            t_end: 1.0,
            n,
            mean,
            sd,
        }
    }

    #[test]
    fn a_window_reference_is_weighted_by_its_direction_variance() {
        // |se| = |(0.03, 0.04, 0)| / sqrt(100) = 0.005 on |s| = 0.5: se = 0.01, weight 1e4.
        let w = window([0.0, 0.0, 0.5], [0.03, 0.04, 0.0], 100);
        let r = Reference::from_window(&w, None, Vector3::z());
        assert_eq!(r.measured, Vector3::new(0.0, 0.0, 0.5));
        assert_eq!(r.robot, Vector3::z());
        assert!((r.weight - 1e4).abs() < 1e-6, "{}", r.weight);
        // No spread: weight 1.
        let flat = window([0.0, 0.0, 1.0], [0.0; 3], 10);
        assert_eq!(
            Reference::from_window(&flat, None, Vector3::z()).weight,
            1.0
        );
    }

    #[test]
    fn seed_matrix_defect_is_the_third_column_norm_1_0227() {
        let seed = SeedMatrix::seed_eq_6_7();
        let d = seed.defect();
        assert!(
            (d.column_norms[2] - 1.0227).abs() < 5e-5,
            "{:?}",
            d.column_norms
        );
        assert!((d.column_norms[0] - 1.0).abs() < 1e-3);
        assert!(d.frobenius > 0.04);
        let r = seed.nearest_rotation();
        assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-12);
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        // The nearest rotation is close to the given matrix but not equal to it.
        assert!((r - seed.matrix()).norm() > 0.01 && (r - seed.matrix()).norm() < 0.05);
    }

    #[test]
    fn seed_matrix_parses_in_the_seed_layout() {
        let m = SeedMatrix::parse(
            "0.9922,-0.1233,-0.0182; 0.1232,0.9924,-5.5546e-3; 0.0191,3.0409e-3,1.0225",
        )
        .unwrap();
        assert_eq!(m, SeedMatrix::seed_eq_6_7());
        // Row vector times matrix: the first component is v . (first column).
        let v = Vector3::new(1.0, 0.0, 0.0);
        assert_eq!(m.apply(&v), Vector3::new(0.9922, -0.1233, -0.0182));
        for bad in [
            "1,0,0;0,1,0",
            "1,0,0;0,1;0,0,1",
            "1,0,x;0,1,0;0,0,1",
            "1,0,0;0,1,0;0,0,inf",
        ] {
            assert!(
                matches!(SeedMatrix::parse(bad), Err(AccelError::Matrix(_))),
                "{bad}"
            );
        }
        let e = SeedMatrix::parse("1,2,3;2,4,6;0,0,1").unwrap_err();
        assert!(e.to_string().contains("singular"), "{e}");
    }

    #[test]
    fn level_alignment_recovers_pitch_and_roll_and_leaves_yaw_unset() {
        let truth = Rotation3::from_euler_angles(0.03, -0.02, 0.4);
        let s = truth.inverse() * Vector3::z();
        let a = align_level(&s).unwrap();
        assert!((a.mount_roll_deg.unwrap() - 0.03f64.to_degrees()).abs() < 1e-10);
        assert!((a.mount_pitch_deg.unwrap() + 0.02f64.to_degrees()).abs() < 1e-10);
        assert_eq!(a.mount_yaw_deg, None);
        assert!((a.to_robot(&s) - Vector3::z()).norm() < 1e-12);
        a.validate().unwrap();
    }

    #[test]
    fn wahba_recovers_a_full_rotation_and_refuses_parallel_references() {
        let truth = Rotation3::from_euler_angles(0.03, -0.02, 0.4);
        let g1 = Vector3::z();
        let g2 = reference_direction(0.5, TiltAxis::Y);
        let refs = [
            Reference {
                measured: truth.inverse() * g1 * 0.98,
                robot: g1,
                weight: 1.0,
            },
            Reference {
                measured: truth.inverse() * g2 * 1.02,
                robot: g2,
                weight: 1.0,
            },
        ];
        let a = align_references(&refs).unwrap();
        assert!((a.matrix3() - truth.into_inner()).norm() < 1e-12);
        assert!((a.mount_yaw_deg.unwrap() - 0.4f64.to_degrees()).abs() < 1e-9);
        assert!(a.residuals_deg.iter().all(|r| *r < 1e-9));
        let parallel = [
            refs[0],
            Reference {
                measured: refs[0].measured * 1.1,
                ..refs[0]
            },
        ];
        assert!(matches!(
            align_references(&parallel),
            Err(AccelError::Degenerate(_))
        ));
        assert!(matches!(
            align_references(&refs[..1]),
            Err(AccelError::TooFew { .. })
        ));
    }

    #[test]
    fn seed_alignment_maps_the_level_reading_to_plus_one_g_up() {
        let seed = SeedMatrix::seed_eq_6_7();
        // The level reading the dissertation's matrix was solved for: v M = (0, 0, -1).
        let v = seed.matrix().transpose().try_inverse().unwrap() * Vector3::new(0.0, 0.0, -1.0);
        let a = seed.alignment();
        assert!((a.to_robot(&v) - Vector3::z()).norm() < 1e-12);
        a.validate().unwrap();
    }
}
