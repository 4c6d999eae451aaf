//! The robot's yaw and pitch relative to the pipe from a rear and a front ring (dissertation Eq.
//! 4.3-4.7), and its attitude relative to gravity (roll sensor and inclinometer, dissertation
//! 4.2.7-4.2.8).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::centroid::{Centroid, CentroidMethod, ring_centroid};
use crate::error::{Error, require_finite, require_positive};
use crate::ring::{RadialSample, ValidRing};

/// The offset of a head's point of measurement from its ring's centroid, in the robot's axes
/// (dissertation Fig. 4.8-4.9): `(z̄, ȳ)` for the rear head P, `(w̄, v̄)` for the front head Q.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CentroidOffset {
    /// Horizontal offset (to the robot's right) of the point of measurement from the centroid.
    pub z: f64,
    /// Vertical offset (up) of the point of measurement from the centroid.
    pub y: f64,
}

impl CentroidOffset {
    /// The head's offset from a centroid computed relative to the head: the negated centroid.
    pub fn of_head(centroid: &Centroid) -> Self {
        Self {
            z: -centroid.z,
            y: -centroid.y,
        }
    }
}

/// The robot's pose relative to the pipe from its two rings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseEstimate {
    /// Yaw (meander) theta_h, radians: positive when the front of the robot is to the right of
    /// the pipe axis relative to the rear (Eq. 4.3).
    pub theta_h: f64,
    /// Pitch theta_v relative to the pipe, radians: positive nose up (Eq. 4.4).
    pub theta_v: f64,
    /// Direction of the tilt in the robot's cross-section, radians CCW from +z' (Eq. 4.7 with
    /// atan2; zero when the robot is aligned): the direction of the rings' major axes.
    pub phi: f64,
    /// Rear head offset (z̄, ȳ) from the rear centroid C1.
    pub rear_offset: CentroidOffset,
    /// Front head offset (w̄, v̄) from the front centroid C2.
    pub front_offset: CentroidOffset,
    /// Distance |PQ| between the points of measurement.
    pub pq: f64,
}

impl PoseEstimate {
    /// The robot's pose from the two offsets and |PQ| (Eq. 4.3, 4.4, 4.7).
    ///
    /// # Errors
    /// [`Error::InvalidValue`] when `pq` is not a finite positive length or an offset is not
    /// finite.
    pub fn from_offsets(
        rear_offset: CentroidOffset,
        front_offset: CentroidOffset,
        pq: f64,
    ) -> Result<Self, Error> {
        require_positive("|PQ| (distance between the points of measurement)", pq)?;
        for (what, v) in [
            ("rear offset z", rear_offset.z),
            ("rear offset y", rear_offset.y),
            ("front offset z", front_offset.z),
            ("front offset y", front_offset.y),
        ] {
            require_finite(what, v)?;
        }
        let s = front_offset.z - rear_offset.z; // Eq. 4.6
        let t = front_offset.y - rear_offset.y; // Eq. 4.5
        Ok(Self {
            theta_h: s.atan2(pq),
            theta_v: t.atan2(pq),
            // Eq. 4.7 with Mathcad's atan2(s, t), the angle of the point (s, t), i.e. t.atan2(s).
            phi: if s == 0.0 && t == 0.0 {
                0.0
            } else {
                t.atan2(s)
            },
            rear_offset,
            front_offset,
            pq,
        })
    }

    /// The robot's pose from a rear and a front ring as measured (angles in the robot frame,
    /// radii from P and Q).
    ///
    /// # Errors
    /// The errors of [`ValidRing::new`] and [`ring_centroid`] for either ring (named "rear ring"
    /// or "front ring"), and of [`PoseEstimate::from_offsets`].
    pub fn from_rings(
        rear: &[RadialSample],
        front: &[RadialSample],
        pq: f64,
        method: CentroidMethod,
    ) -> Result<Self, Error> {
        require_positive("|PQ| (distance between the points of measurement)", pq)?;
        let rear_c = ring_centroid("rear ring", &ValidRing::new("rear ring", rear)?, method)?;
        let front_c = ring_centroid("front ring", &ValidRing::new("front ring", front)?, method)?;
        Self::from_offsets(
            CentroidOffset::of_head(&rear_c),
            CentroidOffset::of_head(&front_c),
            pq,
        )
    }

    /// The pipe's axis (from C1 toward C2) as a unit vector in the robot's axes.
    pub fn pipe_axis_in_robot(&self) -> Vector3<f64> {
        let s = self.front_offset.z - self.rear_offset.z;
        let t = self.front_offset.y - self.rear_offset.y;
        // C2 - C1 = (Q - P) - (Q - C2) + (P - C1)
        Vector3::new(self.pq, -t, -s).normalize()
    }

    /// |C1C2|, the length of pipe axis between the two measurement planes.
    pub fn centroid_distance(&self) -> f64 {
        let s = self.front_offset.z - self.rear_offset.z;
        let t = self.front_offset.y - self.rear_offset.y;
        (self.pq * self.pq + s * s + t * t).sqrt()
    }
}

/// The robot's attitude relative to gravity, as an inclinometer and a roll sensor read it.
///
/// The robot frame is obtained from a level frame (x forward and horizontal, y up) by pitching
/// nose-up by `pitch` about z, then rolling by `roll` about the new x axis, counter-clockwise as
/// seen from behind (the sense of the ring angles, and the sense the dissertation's Eq. 4.40 undoes
/// with its first matrix). So "up" in the robot frame is
/// `(sin pitch, cos pitch cos roll, cos pitch sin roll)`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Attitude {
    /// Robot pitch relative to the horizontal, radians, nose up positive (the inclinometer).
    pub pitch: f64,
    /// Robot roll theta_R relative to gravity, radians, counter-clockwise seen from behind.
    pub roll: f64,
}

impl Attitude {
    /// The unit "up" vector (opposite to gravity) in the robot frame.
    pub fn up_in_robot(&self) -> Vector3<f64> {
        let (sp, cp) = self.pitch.sin_cos();
        let (sr, cr) = self.roll.sin_cos();
        Vector3::new(sp, cp * cr, cp * sr)
    }

    /// The attitude whose "up" vector in the robot frame is `up` (any length): a static
    /// accelerometer's reading of specific force, in the robot's axes.
    ///
    /// # Errors
    /// [`Error::InvalidValue`] for a zero or non-finite vector.
    pub fn from_up(up: Vector3<f64>) -> Result<Self, Error> {
        let n = up.norm();
        if !(n.is_finite() && n > 0.0) {
            return Err(Error::invalid(
                "gravity vector",
                format!("{up:?}: expected a finite, non-zero vector"),
            ));
        }
        Ok(Self {
            pitch: up.x.atan2(up.y.hypot(up.z)),
            roll: up.z.atan2(up.y),
        })
    }
}

/// The pipe's pitch relative to gravity as the dissertation takes it (4.2.8): the inclinometer's
/// pitch less the robot's pitch relative to the pipe, `psi = inclinometer - theta_v`. Exact when
/// the robot neither meanders nor rolls; [`crate::frames::FrameChain::exact`] gives the exact
/// value.
pub fn pipe_pitch_seed(inclinometer_pitch: f64, theta_v: f64) -> f64 {
    inclinometer_pitch - theta_v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::seed_pose;

    #[test]
    fn seed_chapter_4_angles() {
        let p = seed_pose();
        assert!((p.theta_h.to_degrees() - 4.417932).abs() < 5e-7);
        assert!((p.theta_v.to_degrees() - 2.654125).abs() < 5e-7);
        assert!((p.phi.to_degrees() - 30.963757).abs() < 5e-7);
        let axis = p.pipe_axis_in_robot();
        // The pipe axis leans back toward the rear offsets: left and down relative to the robot.
        assert!(axis.y < 0.0 && axis.z < 0.0 && (axis.norm() - 1.0).abs() < 1e-15);
        assert!((axis.z / axis.x).atan().to_degrees() + 4.417932 < 5e-7);
    }

    #[test]
    fn zero_pq_is_a_clear_error() {
        let o = CentroidOffset { z: 0.0, y: 0.0 };
        for pq in [0.0, -1.0, f64::NAN] {
            let err = PoseEstimate::from_offsets(o, o, pq).unwrap_err();
            assert!(err.to_string().contains("|PQ|"), "{err}");
        }
    }

    #[test]
    fn attitude_round_trips_through_the_up_vector() {
        for (p, r) in [(0.1, 0.2), (-0.3, 2.5), (0.0, -3.0), (1.2, 0.0)] {
            let a = Attitude { pitch: p, roll: r };
            let b = Attitude::from_up(a.up_in_robot() * 9.81).unwrap();
            assert!((a.pitch - b.pitch).abs() < 1e-14 && (a.roll - b.roll).abs() < 1e-14);
        }
        assert!(Attitude::from_up(Vector3::zeros()).is_err());
    }
}
