//! Accelerometer readings at known orientations, through a known sensor.
//!
//! The sensor is the inverse of laserprof-accel's 9-parameter (imu_tk) model: a specific force
//! `s` (g, in the sensor's orthogonal frame) reads `v = b + (T K)^-1 s + noise`, with `T` unit
//! upper triangular (`t_xy, t_xz, t_yz`), `K = diag(1 / sensitivity)` and `b` the zero-g output,
//! then quantised by an ADC (14-bit over +/-10 V like the dissertation's USB-6009). The sensor sits
//! on the robot with a mounting rotation: `G_robot = R s`. The robot frame is x forward, y left,
//! z up; `G_robot = (-sin pitch, cos pitch sin roll, cos pitch cos roll)` for the attitude
//! `Rz(yaw) Ry(pitch) Rx(roll)` (+1 g on z when level).
//!
//! Everything is seeded with ChaCha8, so a seed gives the same readings everywhere.

use nalgebra::{Matrix3, Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::SimError;

/// An ADC: `bits` over `lo_v..hi_v`, codes `0..2^bits - 1` (offset binary).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Adc {
    /// Lowest input, V.
    pub lo_v: f64,
    /// Highest input, V.
    pub hi_v: f64,
    /// Resolution, bits.
    pub bits: u32,
}

impl Adc {
    /// The dissertation's NI USB-6009 in differential mode: 14 bits over +/-10 V (1.22 mV steps).
    pub fn usb6009() -> Self {
        Self {
            lo_v: -10.0,
            hi_v: 10.0,
            bits: 14,
        }
    }

    /// One step, V.
    pub fn lsb(&self) -> f64 {
        (self.hi_v - self.lo_v) / f64::from(1u32 << self.bits)
    }

    /// The code of a voltage (rounded, clipped to the range).
    pub fn code(&self, v: f64) -> u32 {
        let max = f64::from((1u32 << self.bits) - 1);
        ((v - self.lo_v) / self.lsb()).round().clamp(0.0, max) as u32
    }

    /// The voltage a code stands for.
    pub fn volts(&self, code: u32) -> f64 {
        self.lo_v + f64::from(code) * self.lsb()
    }
}

/// A simulated tri-axis accelerometer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AccelSensor {
    /// Zero-g output per axis, V.
    pub bias_v: [f64; 3],
    /// Sensitivity per axis, V/g.
    pub sensitivity_v_per_g: [f64; 3],
    /// imu_tk misalignment `t_xy, t_xz, t_yz` (entries of the unit upper-triangular `T`).
    pub misalignment: [f64; 3],
    /// White noise per axis, g (standard deviation of one sample).
    pub noise_g: f64,
    /// The ADC, or `None` for unquantised readings.
    pub adc: Option<Adc>,
    /// Mounting rotation (rows), `G_robot = R s`.
    pub mounting: [[f64; 3]; 3],
}

impl AccelSensor {
    /// An ideal LIS3L02AS4 at 3.3 V (zero-g 1.65 V, 0.66 V/g), no misalignment, mounted
    /// square, with `noise_g` and the USB-6009's 14-bit quantisation.
    pub fn ideal(noise_g: f64) -> Self {
        Self {
            bias_v: [1.65; 3],
            sensitivity_v_per_g: [0.66; 3],
            misalignment: [0.0; 3],
            noise_g,
            adc: Some(Adc::usb6009()),
            mounting: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        }
    }

    /// A sensor with random errors of datasheet size drawn from `rng`: zero-g offsets
    /// within +/-0.1 V (+/-0.15 g), sensitivities within +/-5 %, misalignment within
    /// +/-0.02 (about 1 deg); mounted square.
    pub fn random(noise_g: f64, rng: &mut ChaCha8Rng) -> Self {
        let mut s = Self::ideal(noise_g);
        for i in 0..3 {
            s.bias_v[i] += rng.random_range(-0.1..0.1);
            s.sensitivity_v_per_g[i] *= 1.0 + rng.random_range(-0.05..0.05);
            s.misalignment[i] = rng.random_range(-0.02..0.02);
        }
        s
    }

    /// The true calibration matrix `M = T K` of `s = M (v - b)`.
    pub fn calibration_matrix(&self) -> Matrix3<f64> {
        let [a, b, c] = self.misalignment;
        let t = Matrix3::new(1.0, a, b, 0.0, 1.0, c, 0.0, 0.0, 1.0);
        let k = Matrix3::from_diagonal(&Vector3::from(self.sensitivity_v_per_g.map(|x| 1.0 / x)));
        t * k
    }

    /// The mounting rotation as a matrix.
    pub fn mounting_matrix(&self) -> Matrix3<f64> {
        Matrix3::from_fn(|r, c| self.mounting[r][c])
    }

    /// Checks the parameters.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] for a non-finite value, a zero sensitivity, negative
    /// noise, an ADC with `hi <= lo` or bits outside 1..=24, or a mounting that is not a rotation.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |m: &str| Err(SimError::InvalidParameter(m.to_string()));
        let all = self
            .bias_v
            .iter()
            .chain(&self.sensitivity_v_per_g)
            .chain(&self.misalignment);
        if all
            .chain(self.mounting.iter().flatten())
            .any(|x| !x.is_finite())
            || !self.noise_g.is_finite()
        {
            return bad("accelerometer parameters must be finite");
        }
        if self.sensitivity_v_per_g.contains(&0.0) {
            return bad("a sensitivity is zero");
        }
        if self.noise_g < 0.0 {
            return bad("the noise must not be negative");
        }
        if let Some(adc) = self.adc
            && (adc.hi_v <= adc.lo_v || !(1..=24).contains(&adc.bits))
        {
            return bad("the ADC needs hi > lo and 1..=24 bits");
        }
        let r = self.mounting_matrix();
        if (r.transpose() * r - Matrix3::identity()).norm() > 1e-9 || r.determinant() < 0.0 {
            return bad("the mounting must be a rotation");
        }
        Ok(())
    }

    /// One noisy, quantised reading (V) of the robot-frame specific force `g_robot` (g).
    pub fn read(&self, g_robot: &Vector3<f64>, rng: &mut ChaCha8Rng) -> [f64; 3] {
        let s = self.mounting_matrix().transpose() * g_robot;
        let ideal = self
            .calibration_matrix()
            .try_inverse()
            .unwrap_or_else(Matrix3::identity)
            * s;
        let mut out = [0.0; 3];
        for i in 0..3 {
            let n: f64 = StandardNormal.sample(rng);
            let v =
                self.bias_v[i] + ideal[i] + n * self.noise_g * self.sensitivity_v_per_g[i].abs();
            out[i] = match self.adc {
                Some(adc) => adc.volts(adc.code(v)),
                None => v,
            };
        }
        out
    }
}

/// The robot-frame specific force (g) of a robot at `pitch` and `roll` (rad).
pub fn specific_force(pitch_rad: f64, roll_rad: f64) -> Vector3<f64> {
    Rotation3::from_euler_angles(roll_rad, pitch_rad, 0.0).inverse() * Vector3::z()
}

/// `n` directions uniform on the sphere (as unit specific forces).
pub fn random_directions(n: usize, rng: &mut ChaCha8Rng) -> Vec<Vector3<f64>> {
    (0..n)
        .map(|_| {
            let z: f64 = rng.random_range(-1.0..1.0);
            let phi: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let r = (1.0 - z * z).sqrt();
            Vector3::new(r * phi.cos(), r * phi.sin(), z)
        })
        .collect()
}

/// `n` attitudes `(pitch, roll)` uniform in +/-`max_tilt_rad` each.
pub fn random_attitudes(n: usize, max_tilt_rad: f64, rng: &mut ChaCha8Rng) -> Vec<(f64, f64)> {
    (0..n)
        .map(|_| {
            (
                rng.random_range(-max_tilt_rad..=max_tilt_rad),
                rng.random_range(-max_tilt_rad..=max_tilt_rad),
            )
        })
        .collect()
}

/// One simulated sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AccelSample {
    /// Index of the pose this sample belongs to (during a move: the pose being left).
    pub pose: usize,
    /// Time, s.
    pub t: f64,
    /// The three readings, V.
    pub v: [f64; 3],
    /// True while the robot moves between poses (continuous logs only).
    pub moving: bool,
}

/// `samples_per_pose` samples at each robot-frame specific force in `poses`, at `rate_hz`.
///
/// # Errors
/// [`SimError::InvalidParameter`] for an invalid sensor, no poses, fewer than 2 samples per
/// pose, or a non-positive rate.
pub fn static_set(
    sensor: &AccelSensor,
    poses: &[Vector3<f64>],
    samples_per_pose: usize,
    rate_hz: f64,
    seed: u64,
) -> Result<Vec<AccelSample>, SimError> {
    sensor.validate()?;
    check_counts(poses.len(), samples_per_pose, rate_hz)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(poses.len() * samples_per_pose);
    for (p, g) in poses.iter().enumerate() {
        for _ in 0..samples_per_pose {
            let t = out.len() as f64 / rate_hz;
            out.push(AccelSample {
                pose: p,
                t,
                v: sensor.read(g, &mut rng),
                moving: false,
            });
        }
    }
    Ok(out)
}

/// A continuous log: `static_s` seconds at each pose, and `move_s` seconds of motion between
/// consecutive poses (the direction swept along the great circle, plus 0.1 g of drive
/// vibration per axis).
///
/// # Errors
/// As [`static_set`], and for a non-positive or non-finite `move_s`.
pub fn continuous_log(
    sensor: &AccelSensor,
    poses: &[Vector3<f64>],
    static_s: f64,
    move_s: f64,
    rate_hz: f64,
    seed: u64,
) -> Result<Vec<AccelSample>, SimError> {
    sensor.validate()?;
    let per_pose = (static_s * rate_hz).round();
    let per_move = (move_s * rate_hz).round();
    if !(per_move.is_finite() && per_move >= 1.0) {
        return Err(SimError::InvalidParameter(
            "a move must last at least one sample".into(),
        ));
    }
    check_counts(
        poses.len(),
        if per_pose.is_finite() {
            per_pose as usize
        } else {
            0
        },
        rate_hz,
    )?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for (p, g) in poses.iter().enumerate() {
        for _ in 0..per_pose as usize {
            let t = out.len() as f64 / rate_hz;
            out.push(AccelSample {
                pose: p,
                t,
                v: sensor.read(g, &mut rng),
                moving: false,
            });
        }
        if let Some(next) = poses.get(p + 1) {
            for k in 0..per_move as usize {
                let f = (k as f64 + 0.5) / per_move;
                let mut dir = g.normalize() * (1.0 - f) + next.normalize() * f;
                if dir.norm() < 1e-6 {
                    // Antipodal poses: sweep through a perpendicular direction.
                    dir = g.cross(&Vector3::new(g.z, g.x, g.y)).normalize();
                }
                let vibration = Vector3::from_fn(|_, _| {
                    let n: f64 = StandardNormal.sample(&mut rng);
                    0.1 * n
                });
                let a = dir.normalize() + vibration;
                let t = out.len() as f64 / rate_hz;
                out.push(AccelSample {
                    pose: p,
                    t,
                    v: sensor.read(&a, &mut rng),
                    moving: true,
                });
            }
        }
    }
    Ok(out)
}

fn check_counts(poses: usize, per_pose: usize, rate_hz: f64) -> Result<(), SimError> {
    if poses == 0 {
        return Err(SimError::InvalidParameter("no poses to simulate".into()));
    }
    if per_pose < 2 {
        return Err(SimError::InvalidParameter(
            "at least 2 samples per pose".into(),
        ));
    }
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        return Err(SimError::InvalidParameter(
            "the sample rate must be positive".into(),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn readings_invert_the_calibration_model() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut sensor = AccelSensor::random(0.0, &mut rng);
        sensor.adc = None;
        let g = specific_force(0.3, -0.2);
        let v = Vector3::from(sensor.read(&g, &mut rng));
        let s = sensor.calibration_matrix() * (v - Vector3::from(sensor.bias_v));
        assert!((s - g).norm() < 1e-12);
    }

    #[test]
    fn quantisation_is_14_bit_over_20_volts() {
        let adc = Adc::usb6009();
        assert!((adc.lsb() - 20.0 / 16384.0).abs() < 1e-15);
        assert_eq!(adc.code(-20.0), 0);
        assert_eq!(adc.code(20.0), 16383);
        let v = adc.volts(adc.code(1.6543));
        assert!((v - 1.6543).abs() <= adc.lsb() / 2.0);
    }

    #[test]
    fn noise_has_the_stated_size_and_the_seed_repeats() {
        let mut sensor = AccelSensor::ideal(1e-3);
        sensor.adc = None;
        let a = static_set(&sensor, &[Vector3::z()], 4000, 100.0, 9).unwrap();
        let b = static_set(&sensor, &[Vector3::z()], 4000, 100.0, 9).unwrap();
        assert_eq!(a, b);
        let zs: Vec<f64> = a.iter().map(|s| s.v[2]).collect();
        let mean = zs.iter().sum::<f64>() / zs.len() as f64;
        let sd =
            (zs.iter().map(|z| (z - mean).powi(2)).sum::<f64>() / (zs.len() - 1) as f64).sqrt();
        assert!((mean - (1.65 + 0.66)).abs() < 1e-4);
        assert!((sd / 0.66e-3 - 1.0).abs() < 0.05, "{sd}");
    }

    #[test]
    fn continuous_log_alternates_static_and_moving() {
        let sensor = AccelSensor::ideal(1e-3);
        let poses = [Vector3::z(), -Vector3::z(), Vector3::x()];
        let log = continuous_log(&sensor, &poses, 2.0, 1.0, 100.0, 1).unwrap();
        assert_eq!(log.len(), 3 * 200 + 2 * 100);
        assert_eq!(log.iter().filter(|s| s.moving).count(), 200);
        assert!(log[199].t < log[200].t && !log[199].moving && log[200].moving);
        assert!(static_set(&sensor, &[], 10, 100.0, 1).is_err());
        assert!(continuous_log(&sensor, &poses, 2.0, 0.0, 100.0, 1).is_err());
    }
}
