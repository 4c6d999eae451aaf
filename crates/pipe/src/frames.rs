//! The homogeneous transforms of dissertation chapter 4 (Eq. 4.39, 4.40, 4.43) and their inverses.
//!
//! Frames, as in the dissertation's 4.2.1 (all right-handed, x forward, y up, z right):
//! - **robot** (x-y-z): origin at the rear point of measurement P, x through Q, y' toward the
//!   robot's top, z' toward its right. Rings as measured live here (the rear at x = 0, the front
//!   at x = |PQ|). The dissertation's simulator also uses a variant turned by `phi` about x so that
//!   z is along the rings' major axis; [`t1`] accepts that `phi` (zero for measured data).
//! - **centroid** (x'-y'-z'): the robot's axes moved to the rear ring's centroid C1 ([`t1`]).
//! - **pipe** (x''-y''-z''): origin C1, x'' along the pipe axis through C2, z'' horizontal
//!   (perpendicular to the pipe axis and to gravity) ([`FrameChain`]'s `t2`).
//! - **gravity** (x'''-y'''-z'''): origin C1, y''' up along gravity, z''' = z'' ([`t3`]).
//!
//! Two chains are built. [`FrameChain::seed`] is Eq. 4.40 and 4.43 as printed: un-roll by the
//! roll sensor's theta_R about the robot axis, then turn by theta_h and theta_v of Eq. 4.3-4.4,
//! then pitch by `psi = inclinometer - theta_v`. It is exact only when at most one of those
//! angles is non-zero: the yaw and pitch are measured in the rolled robot frame, a pitch applied
//! after a yaw leaves the axis off by `theta_v (1 - cos theta_h)`, and the inclinometer reads the
//! robot's pitch, not the pipe's, once the robot yaws. [`FrameChain::exact`] builds the same
//! three kinds of rotation so that, exactly, x'' is the measured pipe axis, z'' is horizontal
//! and y''' is up: yaw by theta_h, pitch by `atan(tan theta_v cos theta_h)`, then roll about the
//! pipe axis and pitch by the angles the gravity vector has in that frame.
//!
//! Erratum: Eq. 4.39 prints `T1 = Rx(phi) · Translate(ȳ, z̄)`, which translates in the
//! major-axis frame by offsets measured in the robot frame and does not carry C1 to the origin
//! (on the dissertation's example C1 lands at y' = -0.027, z' = -1.10 in). The rotation must come
//! first: `T1 = Translate(ȳ, z̄) · Rx(phi)`, which [`t1`] builds.

use nalgebra::{Matrix3, Matrix4, Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::pose::{Attitude, PoseEstimate, pipe_pitch_seed};
use crate::ring::{Head, RadialSample, SectionPoint};

/// The dissertation's rotation about x by `a` (Eq. 2.24, the first factor of Eq. 4.39 and the last
/// of Eq. 4.40): `y' = y cos a + z sin a`, `z' = -y sin a + z cos a`.
pub fn rot_x_seed(a: f64) -> Matrix4<f64> {
    let (s, c) = a.sin_cos();
    Matrix4::new(
        1.0, 0.0, 0.0, 0.0, //
        0.0, c, s, 0.0, //
        0.0, -s, c, 0.0, //
        0.0, 0.0, 0.0, 1.0,
    )
}

/// The dissertation's yaw rotation about y by `a` (the middle factor of Eq. 4.40): it carries the
/// robot's x axis to `(cos a, 0, sin a)`.
pub fn rot_y_seed(a: f64) -> Matrix4<f64> {
    let (s, c) = a.sin_cos();
    Matrix4::new(
        c, 0.0, -s, 0.0, //
        0.0, 1.0, 0.0, 0.0, //
        s, 0.0, c, 0.0, //
        0.0, 0.0, 0.0, 1.0,
    )
}

/// The dissertation's pitch rotation about z by `a` (the first factor of Eq. 4.40, and Eq. 4.43):
/// it carries x to `(cos a, sin a, 0)`.
pub fn rot_z_seed(a: f64) -> Matrix4<f64> {
    let (s, c) = a.sin_cos();
    Matrix4::new(
        c, -s, 0.0, 0.0, //
        s, c, 0.0, 0.0, //
        0.0, 0.0, 1.0, 0.0, //
        0.0, 0.0, 0.0, 1.0,
    )
}

/// A translation by `(x, y, z)` (Eq. 2.20).
pub fn translation(x: f64, y: f64, z: f64) -> Matrix4<f64> {
    Matrix4::new_translation(&Vector3::new(x, y, z))
}

/// T1 (Eq. 4.39, corrected order): from the robot frame (turned by `phi` about x when the points
/// are in the dissertation's major-axis frame; `phi = 0` for measured rings) to the centroid frame,
/// given the rear head's offset `(z̄, ȳ)` from the rear centroid.
pub fn t1(rear_offset: crate::pose::CentroidOffset, phi: f64) -> Matrix4<f64> {
    translation(0.0, rear_offset.y, rear_offset.z) * rot_x_seed(phi)
}

/// T2 as the dissertation prints it (Eq. 4.40): un-roll by `theta_r`, then yaw `theta_h`, then
/// pitch `theta_v`: `Rz(theta_v) · Ry(theta_h) · Rx(theta_r)`.
pub fn t2_seed(theta_r: f64, theta_h: f64, theta_v: f64) -> Matrix4<f64> {
    rot_z_seed(theta_v) * rot_y_seed(theta_h) * rot_x_seed(theta_r)
}

/// T3 (Eq. 4.43): the pipe's pitch `psi` relative to gravity, about z''.
pub fn t3(psi: f64) -> Matrix4<f64> {
    rot_z_seed(psi)
}

/// The inverse of a rigid homogeneous transform `[R t; 0 1]`: `[Rᵀ -Rᵀt; 0 1]`. Exact (no
/// general inversion); `m` must be rigid, as every transform of this module is.
pub fn rigid_inverse(m: &Matrix4<f64>) -> Matrix4<f64> {
    let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    let t: Vector3<f64> = m.fixed_view::<3, 1>(0, 3).into_owned();
    let rt = r.transpose();
    let mut inv = rt.to_homogeneous();
    inv.fixed_view_mut::<3, 1>(0, 3).copy_from(&(-(rt * t)));
    inv
}

/// A head's sample as a point in the robot frame (origin P): `(x_head, r sin θ, r cos θ)`.
pub fn head_point(head: Head, sample: &RadialSample, pq: f64) -> Point3<f64> {
    let p = sample.point();
    Point3::new(head.axial_position(pq), p.y, p.z)
}

/// The projection of a point onto the plane perpendicular to the frame's x axis (for points in
/// the pipe frame: onto the pipe's cross-section).
pub fn section_of(p: &Point3<f64>) -> SectionPoint {
    SectionPoint { z: p.z, y: p.y }
}

/// Which set of equations a [`FrameChain`] was built from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ChainKind {
    /// Eq. 4.40 and 4.43 as printed, with `psi = inclinometer - theta_v`.
    Seed,
    /// The exact chain (see the module documentation).
    Exact,
}

/// T1, T2, T3 for one stop, their products and inverses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameChain {
    /// Robot frame -> centroid frame.
    pub t1: Matrix4<f64>,
    /// Centroid frame -> pipe frame.
    pub t2: Matrix4<f64>,
    /// Pipe frame -> gravity frame.
    pub t3: Matrix4<f64>,
    /// The roll the chain undoes, radians (theta_R for the dissertation's chain; the roll about the
    /// pipe axis for the exact chain).
    pub roll: f64,
    /// The pitch the chain uses for the robot relative to the pipe, radians (theta_v for the
    /// the dissertation's chain, `atan(tan theta_v cos theta_h)` for the exact one).
    pub pitch_rotation: f64,
    /// The pipe's pitch relative to gravity psi, radians, rising positive.
    pub pipe_pitch: f64,
    /// The equations used.
    pub kind: ChainKind,
}

impl FrameChain {
    /// The dissertation's chain: Eq. 4.39 (corrected order), 4.40 and 4.43 as printed, with theta_R
    /// the attitude's roll and `psi = attitude.pitch - theta_v`.
    pub fn seed(pose: &PoseEstimate, attitude: &Attitude) -> Self {
        let psi = pipe_pitch_seed(attitude.pitch, pose.theta_v);
        Self {
            t1: t1(pose.rear_offset, 0.0),
            t2: t2_seed(attitude.roll, pose.theta_h, pose.theta_v),
            t3: t3(psi),
            roll: attitude.roll,
            pitch_rotation: pose.theta_v,
            pipe_pitch: psi,
            kind: ChainKind::Seed,
        }
    }

    /// The exact chain: x'' along the measured pipe axis, z'' horizontal, y''' up.
    pub fn exact(pose: &PoseEstimate, attitude: &Attitude) -> Self {
        let pitch_rotation = (pose.theta_v.tan() * pose.theta_h.cos()).atan();
        let align = rot_z_seed(pitch_rotation) * rot_y_seed(pose.theta_h);
        let up = align.transform_vector(&attitude.up_in_robot());
        let roll = up.z.atan2(up.y);
        let t2 = rot_x_seed(roll) * align;
        let up2 = rot_x_seed(roll).transform_vector(&up);
        let psi = up2.x.atan2(up2.y);
        Self {
            t1: t1(pose.rear_offset, 0.0),
            t2,
            t3: t3(psi),
            roll,
            pitch_rotation,
            pipe_pitch: psi,
            kind: ChainKind::Exact,
        }
    }

    /// Robot frame -> pipe frame, `T2 · T1`.
    pub fn robot_to_pipe(&self) -> Matrix4<f64> {
        self.t2 * self.t1
    }

    /// Robot frame -> gravity frame, `T3 · T2 · T1`.
    pub fn robot_to_gravity(&self) -> Matrix4<f64> {
        self.t3 * self.t2 * self.t1
    }

    /// Pipe frame -> robot frame, the inverse of [`FrameChain::robot_to_pipe`].
    pub fn pipe_to_robot(&self) -> Matrix4<f64> {
        rigid_inverse(&self.robot_to_pipe())
    }

    /// Gravity frame -> robot frame, the inverse of [`FrameChain::robot_to_gravity`].
    pub fn gravity_to_robot(&self) -> Matrix4<f64> {
        rigid_inverse(&self.robot_to_gravity())
    }

    /// A head's sample carried to the pipe frame.
    pub fn sample_to_pipe(&self, head: Head, sample: &RadialSample, pq: f64) -> Point3<f64> {
        self.robot_to_pipe()
            .transform_point(&head_point(head, sample, pq))
    }

    /// A head's sample carried to the gravity frame.
    pub fn sample_to_gravity(&self, head: Head, sample: &RadialSample, pq: f64) -> Point3<f64> {
        self.robot_to_gravity()
            .transform_point(&head_point(head, sample, pq))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::CentroidOffset;
    use crate::test_support::seed_pose;
    use proptest::prelude::*;

    #[test]
    fn t2_matches_the_seeds_expanded_product() {
        let (r, h, v) = (0.3f64, -0.2f64, 0.1f64);
        let (sr, cr) = r.sin_cos();
        let (sh, ch) = h.sin_cos();
        let (sv, cv) = v.sin_cos();
        // Eq. 4.40, right-hand side, as printed.
        let printed = Matrix4::new(
            cv * ch,
            -sv * cr + cv * sh * sr,
            -sv * sr - cv * sh * cr,
            0.0,
            sv * ch,
            cv * cr + sv * sh * sr,
            cv * sr - sv * sh * cr,
            0.0,
            sh,
            -ch * sr,
            ch * cr,
            0.0,
            0.0,
            0.0,
            0.0,
            1.0,
        );
        assert!((t2_seed(r, h, v) - printed).abs().max() < 1e-15);
    }

    #[test]
    fn t1_carries_the_rear_centroid_to_the_origin_and_the_printed_order_does_not() {
        let pose = seed_pose();
        // C1 in the dissertation's major-axis frame: (z, y) = (h_r, k_r) = (-1.457738, -1.457738).
        let c1 = Point3::new(0.0, -1.457_737_973_711_325, -1.457_737_973_711_325);
        let ours = t1(pose.rear_offset, pose.phi).transform_point(&c1);
        assert!(ours.coords.norm() < 1e-12, "{ours}");
        let printed = rot_x_seed(pose.phi) * translation(0.0, 2.0, 0.5);
        let theirs = printed.transform_point(&c1);
        assert!(
            (theirs.y + 0.027).abs() < 1e-3 && (theirs.z + 1.100).abs() < 1e-3,
            "{theirs}"
        );
    }

    #[test]
    fn exact_chain_puts_the_front_centroid_on_the_pipe_axis() {
        let pose = seed_pose();
        let att = Attitude {
            pitch: 7.5f64.to_radians() + pose.theta_v,
            roll: 10f64.to_radians(),
        };
        let c2_robot = Point3::new(pose.pq, -pose.front_offset.y, -pose.front_offset.z);
        let exact = FrameChain::exact(&pose, &att);
        let c2 = exact.robot_to_pipe().transform_point(&c2_robot);
        assert!(c2.y.abs() < 1e-12 && c2.z.abs() < 1e-12, "{c2}");
        assert!((c2.x - pose.centroid_distance()).abs() < 1e-12);
        // The dissertation's chain is off by the second-order terms the module documents.
        let seed = FrameChain::seed(&pose, &att);
        let c2s = seed.robot_to_pipe().transform_point(&c2_robot);
        assert!(c2s.y.hypot(c2s.z) > 1e-3, "{c2s}");
        // Up is +y''' in the exact gravity frame.
        let up = exact
            .robot_to_gravity()
            .transform_vector(&att.up_in_robot());
        assert!((up - Vector3::y()).norm() < 1e-12, "{up}");
        // z'' is horizontal.
        let z_pipe_in_robot = exact.pipe_to_robot().transform_vector(&Vector3::z());
        assert!(z_pipe_in_robot.dot(&att.up_in_robot()).abs() < 1e-12);
    }

    #[test]
    fn chains_agree_when_only_roll_and_grade_are_present() {
        let aligned = PoseEstimate::from_offsets(
            CentroidOffset { z: 0.3, y: 1.0 },
            CentroidOffset { z: 0.3, y: 1.0 },
            30.0,
        )
        .unwrap();
        let att = Attitude {
            pitch: 0.13,
            roll: -0.4,
        };
        let (a, b) = (
            FrameChain::exact(&aligned, &att),
            FrameChain::seed(&aligned, &att),
        );
        assert!((a.robot_to_gravity() - b.robot_to_gravity()).abs().max() < 1e-14);
        assert!((a.pipe_pitch - 0.13).abs() < 1e-14 && (a.roll + 0.4).abs() < 1e-14);
    }

    proptest! {
        #[test]
        fn a_transform_times_its_inverse_is_the_identity(
            zb in -3.0f64..3.0, yb in -3.0f64..3.0, wb in -3.0f64..3.0, vb in -3.0f64..3.0,
            pq in 5.0f64..60.0, pitch in -0.5f64..0.5, roll in -3.1f64..3.1,
            x in -50.0f64..50.0, y in -10.0f64..10.0, z in -10.0f64..10.0,
        ) {
            let pose = PoseEstimate::from_offsets(
                CentroidOffset { z: zb, y: yb }, CentroidOffset { z: wb, y: vb }, pq).unwrap();
            let att = Attitude { pitch, roll };
            for chain in [FrameChain::exact(&pose, &att), FrameChain::seed(&pose, &att)] {
                for m in [chain.t1, chain.t2, chain.t3, chain.robot_to_pipe(), chain.robot_to_gravity()] {
                    let id = m * rigid_inverse(&m);
                    prop_assert!((id - Matrix4::identity()).abs().max() < 1e-13);
                    let general = m.try_inverse().unwrap();
                    prop_assert!((general - rigid_inverse(&m)).abs().max() < 1e-11);
                }
                let p = Point3::new(x, y, z);
                let back = chain.gravity_to_robot().transform_point(&chain.robot_to_gravity().transform_point(&p));
                prop_assert!((back - p).norm() < 1e-11);
            }
        }
    }
}
