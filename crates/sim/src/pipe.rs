//! The chapter-4 simulator: rings and whole scans of a known pipe.
//!
//! Frames as in the dissertation's chapter 4 (x forward along the axis, y up, z right):
//! - the **pipe** frame: x along the pipe axis, y and z in its cross-section, z horizontal
//!   (perpendicular to the axis and to gravity), the pipe rising at `grade_rad`;
//! - the **robot** frame: origin at the rear point of measurement P, x through the front point
//!   Q, y toward the robot's top, z toward its right. A head's sample at angle `theta`
//!   (counter-clockwise from +z toward +y seen from behind) is the distance from P or Q to the
//!   wall along `cos theta z + sin theta y`.
//!
//! Two generators:
//! - [`OffsetEllipse`], the dissertation's closed form (Eq. 4.12 with k, h from Eq. 4.24-4.25 and
//!   4.34-4.35): rings of a robot in a perfectly round pipe from the four centroid offsets;
//! - [`simulate_stop`] / [`simulate_scan`]: rays cast from the heads to the wall of a pipe of
//!   known shape (ovality, a longitudinal weld, holes where the laser vanishes) for a robot pose
//!   or a whole path with meander and bumps, with accelerometer readings and encoder counts.
//!   For a round pipe the two agree to rounding (tested).
//!
//! Erratum: the dissertation's front-ring example repeats the rear k and h; the front ring has
//! `k_f = -1.457738`, `h_f = -4.373214`.

use std::f64::consts::{PI, TAU};

use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::SimError;

/// Mathcad's `atan2(x, y)`: the angle of the point `(x, y)` (Rust's `y.atan2(x)`). The
/// dissertation's Eq. 4.24-4.35 are written with it.
pub fn mathcad_atan2(x: f64, y: f64) -> f64 {
    y.atan2(x)
}

/// Eq. 4.12: the distance from the origin at angle `theta` (from the major axis) to the ellipse
/// of semi-axes `a` (along z) and `b` (along y) centred at `(h, k)`, the `+D` root.
pub fn offset_ellipse_radius(a: f64, b: f64, h: f64, k: f64, theta: f64) -> f64 {
    let (s, c) = theta.sin_cos();
    let (a2, b2, c2) = (a * a, b * b, c * c);
    let d = (a2
        * b2
        * (2.0 * s * k * c * h - h * h + c2 * h * h + a2 - a2 * c2 - k * k * c2 + b2 * c2))
        .sqrt();
    (a2 * s * k + b2 * c * h + d) / (-a2 * c2 + a2 + b2 * c2)
}

/// One simulated sample of a head.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SimSample {
    /// Angle in the robot frame, radians, CCW from +z toward +y seen from behind.
    pub angle_rad: f64,
    /// Measured radius from the head; `None` where the laser vanished (a hole).
    pub radius: Option<f64>,
    /// The true radius (noise-free, and also where a hole hid it).
    pub true_radius: f64,
    /// The true wall point hit, in the pipe frame `[x, y, z]`.
    pub wall_point: [f64; 3],
}

/// The dissertation's offset-ellipse model of a robot in a round pipe (4.2.2-4.2.5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OffsetEllipse {
    /// Pipe radius B (the ellipse's minor semi-axis).
    pub minor_semi_axis: f64,
    /// Major semi-axis A (Eq. 4.13).
    pub major_semi_axis: f64,
    /// Yaw theta_h (Eq. 4.14), radians.
    pub theta_h: f64,
    /// Pitch theta_v (Eq. 4.15), radians.
    pub theta_v: f64,
    /// Direction of the major axis from +z' (Eq. 4.7), radians.
    pub phi: f64,
    /// Rear ellipse centre offset along the minor axis, k_r (Eq. 4.24).
    pub k_rear: f64,
    /// Rear ellipse centre offset along the major axis, h_r (Eq. 4.25).
    pub h_rear: f64,
    /// Front k_f (Eq. 4.34).
    pub k_front: f64,
    /// Front h_f (Eq. 4.35).
    pub h_front: f64,
}

impl OffsetEllipse {
    /// The model for a round pipe of radius `radius`, heads `pq` apart, rear head offset
    /// `(z̄, ȳ)` and front head offset `(w̄, v̄)` from their ring centroids.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] for a non-positive radius or `pq`, or a head outside the
    /// pipe.
    pub fn new(
        radius: f64,
        pq: f64,
        rear: (f64, f64),
        front: (f64, f64),
    ) -> Result<Self, SimError> {
        positive("pipe radius", radius)?;
        positive("|PQ|", pq)?;
        let ((zb, yb), (wb, vb)) = (rear, front);
        if zb.hypot(yb) >= radius || wb.hypot(vb) >= radius {
            return Err(SimError::InvalidParameter(format!(
                "head offsets {rear:?}, {front:?} put a head outside a pipe of radius {radius}"
            )));
        }
        let (s, t) = (wb - zb, vb - yb); // Eq. 4.6, 4.5
        let theta_h = (s / pq).atan();
        let theta_v = (t / pq).atan();
        let major = radius * (1.0 + theta_v.tan().powi(2) + theta_h.tan().powi(2)).sqrt();
        let phi = mathcad_atan2(s, t);
        // Eq. 4.24-4.25 and 4.34-4.35, with their guard for a head on the centroid.
        let offset = |z: f64, y: f64| {
            let alpha = if z != 0.0 || y != 0.0 {
                mathcad_atan2(z, y)
            } else {
                0.0
            } - phi;
            let len = z.hypot(y);
            (-len * alpha.sin(), -len * alpha.cos())
        };
        let (k_rear, h_rear) = offset(zb, yb);
        let (k_front, h_front) = offset(wb, vb);
        Ok(Self {
            minor_semi_axis: radius,
            major_semi_axis: major,
            theta_h,
            theta_v,
            phi,
            k_rear,
            h_rear,
            k_front,
            h_front,
        })
    }

    /// The rear (`front = false`) or front ring at `n` head angles evenly spaced in the robot
    /// frame from 0: radius by Eq. 4.12 at the angle from the major axis, `theta - phi`.
    pub fn ring(&self, front: bool, n: usize) -> Vec<(f64, f64)> {
        let (h, k) = if front {
            (self.h_front, self.k_front)
        } else {
            (self.h_rear, self.k_rear)
        };
        (0..n)
            .map(|i| {
                let theta = TAU * i as f64 / n as f64;
                let r = offset_ellipse_radius(
                    self.major_semi_axis,
                    self.minor_semi_axis,
                    h,
                    k,
                    theta - self.phi,
                );
                (theta, r)
            })
            .collect()
    }
}

/// A longitudinal weld: a raised-cosine ridge (or groove, for a negative height) along the pipe.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Weld {
    /// Angle of the weld's crest in the pipe's cross-section, radians CCW from +z toward +y
    /// (`pi/2` is the crown).
    pub angle_rad: f64,
    /// Half-width of the ridge, radians.
    pub half_width_rad: f64,
    /// Radial height at the crest (positive: the radius is larger there, as in the dissertation's
    /// pipe).
    pub height: f64,
}

/// A hole in the wall: the laser vanishes on it and the head returns nothing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Hole {
    /// Axial position of its centre (pipe frame).
    pub x: f64,
    /// Angle of its centre in the cross-section, radians.
    pub angle_rad: f64,
    /// Its radius, measured on the wall.
    pub radius: f64,
}

/// A straight pipe of constant cross-section: an ellipse with an optional weld, and holes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PipeShape {
    /// Nominal inside radius.
    pub radius: f64,
    /// Ovality in percent: the cross-section is an ellipse of semi-axes `R (1 + q/100)` and
    /// `R (1 - q/100)`, so `100 (a - b)/(a + b) = q`.
    pub ovality_pct: f64,
    /// Direction of the cross-section's major axis, radians CCW from +z.
    pub major_axis_rad: f64,
    /// A longitudinal weld, if any.
    pub weld: Option<Weld>,
    /// Holes where the laser vanishes.
    pub holes: Vec<Hole>,
    /// The pipe's pitch relative to gravity psi, radians, rising positive.
    pub grade_rad: f64,
}

impl PipeShape {
    /// A round pipe of radius `radius`, level, without features.
    pub fn round(radius: f64) -> Self {
        Self {
            radius,
            ovality_pct: 0.0,
            major_axis_rad: 0.0,
            weld: None,
            holes: Vec::new(),
            grade_rad: 0.0,
        }
    }

    /// The wall's distance from the pipe axis at cross-section angle `angle` (radians CCW from
    /// +z toward +y).
    pub fn wall_radius(&self, angle: f64) -> f64 {
        let e = self.ovality_pct / 100.0;
        let (a, b) = (self.radius * (1.0 + e), self.radius * (1.0 - e));
        let (s, c) = (angle - self.major_axis_rad).sin_cos();
        let mut r = a * b / (b * c).hypot(a * s);
        if let Some(w) = &self.weld {
            let d = wrap_pi(angle - w.angle_rad);
            if d.abs() < w.half_width_rad {
                r += w.height * 0.5 * (1.0 + (PI * d / w.half_width_rad).cos());
            }
        }
        r
    }

    /// The largest wall radius (a bound for ray casting).
    fn max_wall_radius(&self) -> f64 {
        self.radius * (1.0 + self.ovality_pct.abs() / 100.0)
            + self.weld.map_or(0.0, |w| w.height.max(0.0))
    }

    /// True when the wall point (axial `x`, angle `angle`) lies on a hole.
    fn on_hole(&self, x: f64, angle: f64) -> bool {
        self.holes.iter().any(|h| {
            let arc = self.radius * wrap_pi(angle - h.angle_rad);
            (x - h.x).hypot(arc) < h.radius
        })
    }

    fn validate(&self) -> Result<(), SimError> {
        positive("pipe radius", self.radius)?;
        if !(self.ovality_pct.is_finite() && (0.0..50.0).contains(&self.ovality_pct)) {
            return Err(SimError::InvalidParameter(format!(
                "pipe ovality {} %: expected 0 <= q < 50",
                self.ovality_pct
            )));
        }
        if let Some(w) = &self.weld
            && !(w.half_width_rad > 0.0 && w.height.abs() < self.radius / 4.0)
        {
            return Err(SimError::InvalidParameter(format!(
                "weld {w:?}: expected a positive half-width and a height under a quarter radius"
            )));
        }
        Ok(())
    }
}

/// The pose of the robot in the pipe frame: where P is and where the robot's axes point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotPose {
    /// The rear point of measurement P in the pipe frame.
    pub rear_point: Vector3<f64>,
    /// The robot's axes in the pipe frame: columns x (toward Q), y (top), z (right).
    pub axes: Matrix3<f64>,
}

impl RobotPose {
    /// A robot at P = `rear_point` whose axis has the projection angles `yaw` (toward +z) and
    /// `pitch` (toward +y) relative to the pipe axis (dissertation Eq. 3.4-3.5: the axis is along
    /// `(1, tan pitch, tan yaw)`), rolled by `roll` about its own axis counter-clockwise seen
    /// from behind from the attitude in which its z axis is horizontal, in a pipe rising at
    /// `grade`.
    pub fn from_angles(
        rear_point: Vector3<f64>,
        yaw: f64,
        pitch: f64,
        roll: f64,
        grade: f64,
    ) -> Self {
        let x = Vector3::new(1.0, pitch.tan(), yaw.tan()).normalize();
        let up = up_in_pipe(grade);
        let z0 = x.cross(&up).normalize();
        let y0 = z0.cross(&x);
        let (s, c) = roll.sin_cos();
        let y = c * y0 - s * z0;
        let z = s * y0 + c * z0;
        Self {
            rear_point,
            axes: Matrix3::from_columns(&[x, y, z]),
        }
    }

    /// The robot of the dissertation's chapter-4 example: rear centroid C1 at the origin, head
    /// offsets `(z̄, ȳ)` and `(w̄, v̄)` from the centroids in the robot's axes, heads `pq` apart;
    /// the robot's roll about the pipe axis is the one that keeps its z axis as level as the
    /// offsets allow (the dissertation's Eq. 4.40 with theta_R = 0).
    pub fn from_seed_offsets(pq: f64, rear: (f64, f64), front: (f64, f64)) -> Self {
        let ((zb, yb), (wb, vb)) = (rear, front);
        let (s, t) = (wb - zb, vb - yb);
        let theta_h = (s / pq).atan();
        let theta_v = (t / pq).atan();
        // The inverse of the alignment Rz(theta_v*) Ry(theta_h) of laserprof-pipe's exact chain.
        let pitch_rotation = (theta_v.tan() * theta_h.cos()).atan();
        // It turns robot coordinates into pipe coordinates: its columns are the robot's axes.
        let axes = rot_z_seed(pitch_rotation) * rot_y_seed(theta_h);
        let rear_point = axes * Vector3::new(0.0, yb, zb);
        Self { rear_point, axes }
    }

    /// The front point of measurement Q.
    pub fn front_point(&self, pq: f64) -> Vector3<f64> {
        self.rear_point + pq * self.axes.column(0)
    }

    /// The robot's yaw and pitch relative to the pipe as its own frame sees them (dissertation Eq.
    /// 4.3-4.4 with exact centroids): `(theta_h, theta_v)`, radians.
    pub fn yaw_pitch_in_robot(&self) -> (f64, f64) {
        let e = self.axes.transpose() * Vector3::x();
        ((-e.z).atan2(e.x), (-e.y).atan2(e.x))
    }

    /// The offset of a head at `point` from where its measurement plane crosses the pipe axis,
    /// in the robot's axes `(z, y)`.
    pub fn head_offset(&self, point: Vector3<f64>) -> (f64, f64) {
        let x = self.axes.column(0).into_owned();
        // The plane through `point` normal to x meets the axis at c = (cx, 0, 0).
        let cx = point.dot(&x) / x.x;
        let d = point - Vector3::new(cx, 0.0, 0.0);
        (d.dot(&self.axes.column(2)), d.dot(&self.axes.column(1)))
    }
}

/// "Up" in the pipe frame of a pipe rising at `grade`.
fn up_in_pipe(grade: f64) -> Vector3<f64> {
    Vector3::new(grade.sin(), grade.cos(), 0.0)
}

/// The dissertation's yaw rotation (Eq. 4.40's middle factor) as a 3x3 matrix.
fn rot_y_seed(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c)
}

/// The dissertation's pitch rotation (Eq. 4.40's first factor) as a 3x3 matrix.
fn rot_z_seed(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

fn wrap_pi(a: f64) -> f64 {
    (a + PI).rem_euclid(TAU) - PI
}

fn positive(what: &str, v: f64) -> Result<f64, SimError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(SimError::InvalidParameter(format!(
            "{what} = {v}: expected a finite value greater than zero"
        )))
    }
}

/// The distance along the ray `origin + t dir` to the wall of `pipe`, by bisection on the sign
/// of `|yz| - R(angle)` (the ray starts inside), to 1e-13 of the distance.
fn cast_ray(pipe: &PipeShape, origin: Vector3<f64>, dir: Vector3<f64>) -> Result<f64, SimError> {
    let outside = |t: f64| {
        let p = origin + t * dir;
        p.y.hypot(p.z) - pipe.wall_radius(p.y.atan2(p.z))
    };
    if outside(0.0) >= 0.0 {
        return Err(SimError::Geometry(format!(
            "a head at ({:.4}, {:.4}, {:.4}) is on or outside the wall",
            origin.x, origin.y, origin.z
        )));
    }
    let across = dir.y.hypot(dir.z);
    if across < 1e-9 {
        return Err(SimError::Geometry(
            "a head's ray runs along the pipe axis: the robot is turned across the pipe".into(),
        ));
    }
    let (mut lo, mut hi) = (
        0.0,
        (pipe.max_wall_radius() + origin.y.hypot(origin.z)) / across * 1.01,
    );
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if outside(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-13 * hi {
            break;
        }
    }
    Ok(0.5 * (lo + hi))
}

/// Accelerometer truth for one stop: the robot's attitude relative to gravity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AccelReading {
    /// "Up" (the static specific force, in g) in the robot's axes, with noise when asked.
    pub up_robot: [f64; 3],
    /// Inclinometer pitch of the robot, radians, nose up positive:
    /// `atan2(up_x, hypot(up_y, up_z))`.
    pub pitch_rad: f64,
    /// Roll of the robot, radians, CCW seen from behind: `atan2(up_z, up_y)`.
    pub roll_rad: f64,
}

impl AccelReading {
    fn from_up(up: Vector3<f64>) -> Self {
        Self {
            up_robot: [up.x, up.y, up.z],
            pitch_rad: up.x.atan2(up.y.hypot(up.z)),
            roll_rad: up.z.atan2(up.y),
        }
    }
}

/// Noise added to simulated measurements (all zero: exact data).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SimNoise {
    /// Standard deviation of each radius.
    pub radius_sigma: f64,
    /// Standard deviation of each component of the accelerometer's up vector, in g.
    pub accel_sigma_g: f64,
    /// Seed of the ChaCha8 stream.
    pub seed: u64,
}

/// The truth of one stop beside what the robot measured there.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimStop {
    /// Stop number (from 1, as in the dissertation's raw files).
    pub stop: usize,
    /// The robot's pose.
    pub pose: RobotPose,
    /// Rear ring, angles increasing from 0.
    pub rear: Vec<SimSample>,
    /// Front ring.
    pub front: Vec<SimSample>,
    /// Accelerometer reading.
    pub accel: AccelReading,
    /// Axial encoder count since the start of the scan (it reads P's travel along the pipe).
    pub encoder_count: i64,
    /// True axial position of P along the pipe.
    pub rear_axial: f64,
    /// True yaw theta_h relative to the pipe in the robot's frame, radians.
    pub theta_h: f64,
    /// True pitch theta_v relative to the pipe in the robot's frame, radians.
    pub theta_v: f64,
    /// True rear head offset from its ring centroid, robot axes `(z̄, ȳ)`.
    pub rear_offset: (f64, f64),
    /// True front head offset `(w̄, v̄)`.
    pub front_offset: (f64, f64),
}

/// Casts one head's ring.
fn ring(
    pipe: &PipeShape,
    pose: &RobotPose,
    head: Vector3<f64>,
    n: usize,
    radius_sigma: f64,
    rng: &mut Option<ChaCha8Rng>,
) -> Result<Vec<SimSample>, SimError> {
    let (y_axis, z_axis) = (pose.axes.column(1), pose.axes.column(2));
    (0..n)
        .map(|i| {
            let theta = TAU * i as f64 / n as f64;
            let dir = theta.cos() * z_axis + theta.sin() * y_axis;
            let t = cast_ray(pipe, head, dir)?;
            let wall = head + t * dir;
            let hidden = pipe.on_hole(wall.x, wall.y.atan2(wall.z));
            let measured = t + match rng.as_mut() {
                Some(r) if radius_sigma > 0.0 => radius_sigma * normal(r),
                _ => 0.0,
            };
            Ok(SimSample {
                angle_rad: theta,
                radius: (!hidden).then_some(measured),
                true_radius: t,
                wall_point: [wall.x, wall.y, wall.z],
            })
        })
        .collect()
}

/// The rings, accelerometer reading and truth of one stop.
///
/// # Errors
/// [`SimError::InvalidParameter`] for a bad pipe, `pq` or count; [`SimError::Geometry`] when a
/// head is outside the wall.
pub fn simulate_stop(
    pipe: &PipeShape,
    pose: &RobotPose,
    pq: f64,
    angular_stops: usize,
    noise: &SimNoise,
) -> Result<SimStop, SimError> {
    let mut rng = noise_stream(noise, 0);
    stop_with(pipe, pose, pq, angular_stops, 1, 0, noise, &mut rng)
}

/// The noise stream of a simulation: none for exact data.
fn noise_stream(noise: &SimNoise, salt: u64) -> Option<ChaCha8Rng> {
    (noise.radius_sigma != 0.0 || noise.accel_sigma_g != 0.0)
        .then(|| ChaCha8Rng::seed_from_u64(noise.seed ^ salt))
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

#[allow(clippy::too_many_arguments)]
fn stop_with(
    pipe: &PipeShape,
    pose: &RobotPose,
    pq: f64,
    angular_stops: usize,
    stop: usize,
    encoder_count: i64,
    noise: &SimNoise,
    rng: &mut Option<ChaCha8Rng>,
) -> Result<SimStop, SimError> {
    pipe.validate()?;
    positive("|PQ|", pq)?;
    if angular_stops < 3 {
        return Err(SimError::InvalidParameter(format!(
            "{angular_stops} angular stops: a ring needs at least 3"
        )));
    }
    for s in [noise.radius_sigma, noise.accel_sigma_g] {
        if !(s.is_finite() && s >= 0.0) {
            return Err(SimError::InvalidParameter(format!(
                "noise sigma {s}: expected a finite value >= 0"
            )));
        }
    }
    let q = pose.front_point(pq);
    let rear = ring(
        pipe,
        pose,
        pose.rear_point,
        angular_stops,
        noise.radius_sigma,
        rng,
    )?;
    let front = ring(pipe, pose, q, angular_stops, noise.radius_sigma, rng)?;
    let up = pose.axes.transpose() * up_in_pipe(pipe.grade_rad);
    let up = match rng.as_mut() {
        Some(r) if noise.accel_sigma_g > 0.0 => {
            up + noise.accel_sigma_g * Vector3::new(normal(r), normal(r), normal(r))
        }
        _ => up,
    };
    let (theta_h, theta_v) = pose.yaw_pitch_in_robot();
    Ok(SimStop {
        stop,
        pose: *pose,
        rear,
        front,
        accel: AccelReading::from_up(up),
        encoder_count,
        rear_axial: pose.rear_point.x,
        theta_h,
        theta_v,
        rear_offset: pose.head_offset(pose.rear_point),
        front_offset: pose.head_offset(q),
    })
}

/// A bump on the invert: a raised-cosine hump the robot's wheels climb.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bump {
    /// Axial position of its crest.
    pub x: f64,
    /// Height at the crest.
    pub height: f64,
    /// Length along the pipe (crest in the middle).
    pub length: f64,
}

impl Bump {
    fn lift(&self, x: f64) -> f64 {
        let d = (x - self.x) / (0.5 * self.length);
        if d.abs() < 1.0 {
            self.height * 0.5 * (1.0 + (PI * d).cos())
        } else {
            0.0
        }
    }
}

/// A whole scan: a pipe, a robot and the path it drives.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScanSpec {
    /// The pipe.
    pub pipe: PipeShape,
    /// Distance |PQ| between the heads (the dissertation's wheelbase l too).
    pub pq: f64,
    /// Number of stops.
    pub stops: usize,
    /// Axial distance between stops (of the robot's midpoint).
    pub stop_spacing: f64,
    /// Axial position of the robot's midpoint at the first stop.
    pub start_x: f64,
    /// Samples per ring (the dissertation's 200).
    pub angular_stops: usize,
    /// Height of the robot's axis above the pipe axis on a level invert.
    pub axis_height: f64,
    /// Horizontal offset of the robot's midpoint from the pipe axis.
    pub lateral_offset: f64,
    /// Peak meander (yaw) angle, radians: `yaw = amplitude sin(2 pi stop / period)`.
    pub meander_amplitude_rad: f64,
    /// Period of the meander, in stops.
    pub meander_period_stops: f64,
    /// Peak roll angle, radians, varying as `amplitude cos(2 pi stop / period)`.
    pub roll_amplitude_rad: f64,
    /// Bumps on the invert: the rear and front wheels (at P's and Q's axial positions) rise by
    /// the bumps' heights there.
    pub bumps: Vec<Bump>,
    /// Axial encoder pulses per unit length (the dissertation's 179.049311 pulses/in).
    pub encoder_pulses_per_length: f64,
    /// Measurement noise.
    pub noise: SimNoise,
}

/// A scan: one [`SimStop`] per stop, in order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScanSimulation {
    /// The specification it came from.
    pub spec: ScanSpec,
    /// The stops.
    pub stops: Vec<SimStop>,
}

/// The pose at stop `k` (0-based) of a scan.
fn scan_pose(spec: &ScanSpec, k: usize) -> RobotPose {
    let kf = k as f64;
    let mid_x = spec.start_x + kf * spec.stop_spacing;
    let period = spec.meander_period_stops.max(f64::MIN_POSITIVE);
    let yaw = spec.meander_amplitude_rad * (TAU * kf / period).sin();
    let roll = spec.roll_amplitude_rad * (TAU * kf / period).cos();
    let half = 0.5 * spec.pq;
    let lift = |x: f64| spec.bumps.iter().map(|b| b.lift(x)).sum::<f64>();
    let (rear_lift, front_lift) = (lift(mid_x - half), lift(mid_x + half));
    let pitch_sin = ((front_lift - rear_lift) / spec.pq).clamp(-1.0, 1.0);
    // The projection angle whose axis climbs by front - rear over the wheelbase.
    let pitch = (pitch_sin / (1.0 - pitch_sin * pitch_sin).sqrt()).atan();
    let probe = RobotPose::from_angles(Vector3::zeros(), yaw, pitch, roll, spec.pipe.grade_rad);
    let mid = Vector3::new(
        mid_x,
        spec.axis_height + 0.5 * (rear_lift + front_lift),
        spec.lateral_offset,
    );
    RobotPose {
        rear_point: mid - half * probe.axes.column(0),
        axes: probe.axes,
    }
}

/// Simulates a whole scan.
///
/// # Errors
/// [`SimError::InvalidParameter`] for a bad specification; [`SimError::Geometry`] when the
/// path puts a head outside the pipe.
pub fn simulate_scan(spec: &ScanSpec) -> Result<ScanSimulation, SimError> {
    positive("stop spacing", spec.stop_spacing)?;
    positive("encoder pulses per length", spec.encoder_pulses_per_length)?;
    if spec.stops == 0 {
        return Err(SimError::InvalidParameter(
            "a scan needs at least one stop".into(),
        ));
    }
    let mut rng = noise_stream(&spec.noise, 0x5ca9);
    let start = scan_pose(spec, 0).rear_point.x;
    let stops = (0..spec.stops)
        .map(|k| {
            let pose = scan_pose(spec, k);
            let count =
                ((pose.rear_point.x - start) * spec.encoder_pulses_per_length).round() as i64;
            stop_with(
                &spec.pipe,
                &pose,
                spec.pq,
                spec.angular_stops,
                k + 1,
                count,
                &spec.noise,
                &mut rng,
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(ScanSimulation {
        spec: spec.clone(),
        stops,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const SEED_PQ: f64 = 32.358;

    #[test]
    fn seed_chapter_4_example_parameters() {
        let m = OffsetEllipse::new(6.0, SEED_PQ, (0.5, 2.0), (3.0, 3.5)).unwrap();
        let close = |a: f64, b: f64| (a - b).abs() < 5e-7;
        assert!(close(m.theta_h.to_degrees(), 4.417932));
        assert!(close(m.theta_v.to_degrees(), 2.654125));
        assert!(close(m.major_semi_axis, 6.024305));
        assert!(close(m.phi.to_degrees(), 30.963757));
        assert!(close(m.k_rear, -1.457738) && close(m.h_rear, -1.457738));
        // Erratum: the dissertation prints the rear values for the front ring.
        assert!(close(m.k_front, -1.457738) && close(m.h_front, -4.373214));
        // Mathcad's argument order.
        assert!((mathcad_atan2(0.0, 1.0) - PI / 2.0).abs() < 1e-15);
    }

    #[test]
    fn table_2_1_atan2_column_as_it_should_read() {
        // Mathcad's atan2(x, y) of (cos theta, sin theta) is theta in (-pi, pi].
        let rows = [0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0].map(|k| k * PI);
        let right = [0.0, 0.25, 0.5, 0.75, 1.0, -0.75, -0.5, -0.25, 0.0].map(|k| k * PI);
        for (theta, want) in rows.iter().zip(right) {
            let got = mathcad_atan2(theta.cos(), theta.sin());
            // pi and -pi are the same angle; the rounding of sin(pi) picks one.
            assert!(
                (got - want).abs() < 1e-12 || (got.abs() - PI).abs() < 1e-12,
                "{theta}"
            );
        }
        // Erratum: the printed column holds, from the pi/4 row, 0, pi/4, "3 pi/2": the values of
        // the rows above (the header took the first cell; 3 pi/2 is a misprint of pi/2).
        let printed = [0.0, 0.25].map(|k| k * PI);
        for (k, p) in printed.iter().enumerate() {
            assert!((mathcad_atan2(rows[k].cos(), rows[k].sin()) - p).abs() < 1e-12);
        }
    }

    #[test]
    fn eq_4_12_points_lie_on_the_offset_ellipse() {
        let (a, b, h, k) = (6.2, 6.0, -1.3, 0.7);
        for i in 0..50 {
            let t = TAU * f64::from(i) / 50.0;
            let r = offset_ellipse_radius(a, b, h, k, t);
            let (z, y) = (r * t.cos(), r * t.sin());
            assert!(r > 0.0 && (((z - h) / a).powi(2) + ((y - k) / b).powi(2) - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn ray_casting_agrees_with_the_seeds_closed_form() {
        let m = OffsetEllipse::new(6.0, SEED_PQ, (0.5, 2.0), (3.0, 3.5)).unwrap();
        let pose = RobotPose::from_seed_offsets(SEED_PQ, (0.5, 2.0), (3.0, 3.5));
        let stop = simulate_stop(
            &PipeShape::round(6.0),
            &pose,
            SEED_PQ,
            30,
            &SimNoise::default(),
        )
        .unwrap();
        for (front, cast) in [(false, &stop.rear), (true, &stop.front)] {
            for ((theta, r), s) in m.ring(front, 30).iter().zip(cast.iter()) {
                assert!((theta - s.angle_rad).abs() < 1e-15);
                assert!(
                    (r - s.radius.unwrap()).abs() < 1e-11,
                    "{front} {theta}: {r} vs {s:?}"
                );
            }
        }
        assert!(
            (stop.theta_h - m.theta_h).abs() < 1e-14 && (stop.theta_v - m.theta_v).abs() < 1e-14
        );
        let close =
            |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12;
        assert!(close(stop.rear_offset, (0.5, 2.0)) && close(stop.front_offset, (3.0, 3.5)));
    }

    #[test]
    fn holes_hide_samples_and_noise_is_seeded() {
        let mut pipe = PipeShape::round(6.0);
        pipe.holes.push(Hole {
            x: 0.0,
            angle_rad: -PI / 2.0,
            radius: 0.5,
        });
        let pose = RobotPose::from_angles(Vector3::new(0.0, 1.0, 0.0), 0.0, 0.0, 0.0, 0.0);
        let noise = SimNoise {
            radius_sigma: 0.01,
            accel_sigma_g: 0.0,
            seed: 7,
        };
        let a = simulate_stop(&pipe, &pose, SEED_PQ, 200, &noise).unwrap();
        let hidden = a.rear.iter().filter(|s| s.radius.is_none()).count();
        assert!(hidden > 0 && hidden < 10, "{hidden}");
        assert!(a.front.iter().all(|s| s.radius.is_some()));
        let b = simulate_stop(&pipe, &pose, SEED_PQ, 200, &noise).unwrap();
        assert_eq!(a, b);
        let dev: f64 = a
            .front
            .iter()
            .map(|s| (s.radius.unwrap() - s.true_radius).powi(2))
            .sum::<f64>()
            / 200.0;
        assert!((dev.sqrt() - 0.01).abs() < 0.002, "{}", dev.sqrt());
    }

    #[test]
    fn accelerometer_reads_grade_and_roll() {
        let mut pipe = PipeShape::round(6.0);
        pipe.grade_rad = 0.05;
        let pose =
            RobotPose::from_angles(Vector3::new(0.0, 1.0, 0.0), 0.0, 0.02, 0.3, pipe.grade_rad);
        let s = simulate_stop(&pipe, &pose, SEED_PQ, 8, &SimNoise::default()).unwrap();
        assert!((s.accel.roll_rad - 0.3).abs() < 1e-12);
        assert!(
            (s.accel.pitch_rad - 0.07).abs() < 1e-4,
            "{}",
            s.accel.pitch_rad
        );
    }

    #[test]
    fn scan_has_meander_bumps_and_encoder_counts() {
        let spec = ScanSpec {
            pipe: PipeShape::round(6.0),
            pq: SEED_PQ,
            stops: 20,
            stop_spacing: 2.0,
            start_x: 0.0,
            angular_stops: 36,
            axis_height: 1.0,
            lateral_offset: 0.0,
            meander_amplitude_rad: 0.2,
            meander_period_stops: 20.0,
            roll_amplitude_rad: 0.1,
            bumps: vec![Bump {
                x: 30.0,
                height: 1.0,
                length: 6.0,
            }],
            encoder_pulses_per_length: 179.049311,
            noise: SimNoise::default(),
        };
        let scan = simulate_scan(&spec).unwrap();
        assert_eq!(scan.stops.len(), 20);
        let max_yaw = scan
            .stops
            .iter()
            .map(|s| s.theta_h.abs())
            .fold(0.0, f64::max);
        assert!((max_yaw - 0.2).abs() < 0.02, "{max_yaw}");
        let max_pitch = scan
            .stops
            .iter()
            .map(|s| s.theta_v.abs())
            .fold(0.0, f64::max);
        assert!(max_pitch > 0.5 * (1.0f64 / SEED_PQ).asin(), "{max_pitch}");
        assert!(scan.stops.windows(2).all(|w| w[0].stop + 1 == w[1].stop));
        let last = scan.stops.last().unwrap();
        let travelled = last.rear_axial - scan.stops[0].rear_axial;
        assert!((last.encoder_count as f64 / 179.049311 - travelled).abs() < 0.01);
        let mut bad = spec.clone();
        bad.axis_height = 7.0;
        assert!(matches!(simulate_scan(&bad), Err(SimError::Geometry(_))));
    }
}
