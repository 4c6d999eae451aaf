//! Ring-laser images: a forward-looking camera and a 360° laser ring inside a pipe of known
//! shape, rendered with its exact truth.
//!
//! # Conventions
//!
//! - **Pixels**: `(0, 0)` is the centre of the top-left pixel, `u` right, `v` down; column `i`
//!   covers `u` in `[i - 0.5, i + 0.5]`.
//! - **Image rays**: a ray from a centre `(u0, v0)` at `angle_deg` is counter-clockwise as seen,
//!   0 = `+u`, 90 = up (`-v`): the point at distance `r` is `(u0 + r cos a, v0 - r sin a)`.
//! - **Camera frame**: OpenCV's, x right, y down, z forward (along the pipe). Lengths are in the
//!   scene's own unit (whatever the semi-axes, offsets and laser are given in).
//! - **Pipe frame**: x right, y down, z along the pipe axis, origin on the axis at axial
//!   position 0 (where the pipe, its joints and dents are measured from). A cross-section angle
//!   is counter-clockwise as seen from the camera (0 = +x, 90 = up, -y), as the image rays.
//!   [`PipePlacement`] puts the pipe in the camera frame: `X_c = R (X_p - (0, 0, travel)) +
//!   (offset_x, offset_y, 0)`, `R = R_y(yaw) R_x(pitch)`, so the pipe axis crosses the camera's
//!   `z = 0` plane at `(offset_x, offset_y)` and the camera sits at axial position `travel`.
//! - **Laser azimuth**: the laser is a surface of rays from an origin about an axis: a cone
//!   (apex, axis, half-angle) or a plane (its normal is the axis, its origin where it crosses
//!   the camera's optical axis; a plane is a cone of half-angle 90°). The ray of azimuth `a`
//!   leaves the origin along `cos h axis + sin h (cos a e1 + sin a e2)`, where `e1` is the
//!   camera's x and `e2` its up (`-y`), both made orthogonal to the axis: the azimuth is
//!   counter-clockwise as seen, 0 = right, 90 = up, like the image rays.
//! - **Intensities** are fractions of full scale (0..1) in [`RingLook`]; rendered rasters hold
//!   DN of the bit depth's full scale (255 or 65535), already quantised.
//!
//! # Truth
//!
//! Computed by ray casting, never from pixels: each laser ray is marched to the first point
//! where it leaves the pipe (the wall: the oval, joints and dents), bisected to 1e-12 of the
//! pipe's size, projected through the camera (distortion as OpenCV's `projectPoints`) and
//! checked for visibility: the occlusion sectors (in laser azimuth), the line of sight from
//! the camera to the wall point (a joint's step or a dent can hide the wall behind it), in
//! front of the camera and inside the image. [`RingTruth::ray_intersection`] finds where an
//! image ray crosses the projected ring by bisection on the laser azimuth of the exact curve.
//!
//! # Rendering
//!
//! The ring is the projected curve of the wall points, sampled densely (under 0.4 px apart)
//! and drawn as a polyline: a pixel's laser light is `amplitude(azimuth) exp(-d^2 / (2
//! sigma^2))` of its distance `d` to the curve, averaged over `supersample^2` points in the
//! pixel (pixel integration). Only a band of `4 sigma + 2` px around the curve is drawn; an
//! occluded stretch of the curve gives no light (its ends are cut square). The amplitude
//! varies around the ring by `brightness_ratio` and has specular highlights; the background is
//! a dark far pipe and, with the lights on, a bright wall toward the image edge in the wall's
//! colour; the sensor adds bright edge columns and Gaussian read noise; samples are clipped to
//! full scale and quantised.

use nalgebra::{Matrix3, Rotation3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::SimError;
use crate::camera::{Camera, CameraPose, Intrinsics};
use crate::stripes::{MAX_SIDE_PX, RgbRaster};

/// Marching steps per pipe radius while casting a laser ray to the wall.
const MARCH_STEPS_PER_RADIUS: f64 = 64.0;
/// Farthest a laser ray is followed, in pipe radii.
const MARCH_REACH_RADII: f64 = 400.0;
/// Points checked on the line of sight from the camera to a wall point.
const SIGHT_SAMPLES: usize = 96;
/// Largest image distance between consecutive points of the drawn polyline (px).
const CURVE_STEP_PX: f64 = 0.4;
/// Largest number of points on the drawn polyline.
const MAX_CURVE_POINTS: usize = 1 << 17;
/// The drawn band reaches this many sigma from the curve (beyond, below 3.4e-4 of the peak).
const BAND_SIGMA: f64 = 4.0;

/// The laser surface, in the camera frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum RingLaser {
    /// A plane `normal . X = offset` (a ring generator with a flat fan).
    Plane {
        /// Normal of the plane (any length; it is normalised).
        normal: Vector3<f64>,
        /// `normal . X` on the plane, with `normal` normalised (scene units).
        offset: f64,
    },
    /// A cone of rays from `apex` at `half_angle_deg` from `axis` (a diffractive ring optic).
    Cone {
        /// The cone's apex.
        apex: Vector3<f64>,
        /// Its axis, pointing where the light goes (any length).
        axis: Vector3<f64>,
        /// Angle between the axis and every ray, degrees, in (0, 90].
        half_angle_deg: f64,
    },
}

/// A pipe joint at an axial position: a gap (a groove where the wall is deeper) and a radius
/// step beyond it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Joint {
    /// Axial position where the joint starts (pipe frame z).
    pub position: f64,
    /// Axial width of the gap between the two pipe ends.
    pub gap: f64,
    /// How much deeper the wall is in the gap (radius increase).
    pub gap_depth: f64,
    /// Radius change beyond the gap (positive: the next pipe is wider).
    pub step: f64,
}

/// A local deformation: the wall pushed inward by a smooth bump.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Dent {
    /// Axial position of its centre (pipe frame z).
    pub position: f64,
    /// Cross-section angle of its centre, degrees.
    pub angle_deg: f64,
    /// Inward depth at the centre (radius decrease).
    pub depth: f64,
    /// Gaussian sigma along the axis (scene units).
    pub axial_sigma: f64,
    /// Gaussian sigma around the pipe, degrees.
    pub angular_sigma_deg: f64,
}

/// The pipe's shape in its own frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pipe {
    /// Semi-axes of the cross-section (equal for a circular pipe): the first along
    /// `orientation_deg`, the second perpendicular to it.
    pub semi_axes: [f64; 2],
    /// Angle of the first semi-axis, degrees, counter-clockwise as seen from the camera.
    pub orientation_deg: f64,
    /// Joints along the pipe.
    pub joints: Vec<Joint>,
    /// Dents.
    pub dents: Vec<Dent>,
}

impl Pipe {
    /// A circular pipe of `radius` without joints or dents.
    pub fn circular(radius: f64) -> Self {
        Self {
            semi_axes: [radius, radius],
            orientation_deg: 0.0,
            joints: Vec::new(),
            dents: Vec::new(),
        }
    }

    /// The wall's distance from the axis at cross-section angle `angle_deg` and axial
    /// position `axial`: the oval, plus the joints' gaps and steps, less the dents.
    pub fn radius(&self, angle_deg: f64, axial: f64) -> f64 {
        let [a, b] = self.semi_axes;
        let psi = (angle_deg - self.orientation_deg).to_radians();
        let oval = a * b / ((b * psi.cos()).powi(2) + (a * psi.sin()).powi(2)).sqrt();
        let joints: f64 = self
            .joints
            .iter()
            .map(|j| {
                if axial >= j.position + j.gap {
                    j.step
                } else if axial >= j.position {
                    j.gap_depth
                } else {
                    0.0
                }
            })
            .sum();
        let dents: f64 = self
            .dents
            .iter()
            .map(|d| {
                let da = wrap_deg(angle_deg - d.angle_deg) / d.angular_sigma_deg;
                let dz = (axial - d.position) / d.axial_sigma;
                d.depth * (-0.5 * (da * da + dz * dz)).exp()
            })
            .sum();
        oval + joints - dents
    }

    fn size(&self) -> f64 {
        self.semi_axes[0].max(self.semi_axes[1])
    }

    fn validate(&self) -> Result<(), SimError> {
        let [a, b] = self.semi_axes;
        check("pipe semi-axis", a, 1e-9, 1e12)?;
        check("pipe semi-axis", b, 1e-9, 1e12)?;
        check("pipe orientation_deg", self.orientation_deg, -360.0, 360.0)?;
        let small = a.min(b);
        for j in &self.joints {
            check("joint position", j.position, -1e12, 1e12)?;
            check("joint gap", j.gap, 0.0, 1e12)?;
            check("joint gap_depth", j.gap_depth, -0.5 * small, small)?;
            check("joint step", j.step, -0.5 * small, small)?;
        }
        for d in &self.dents {
            check("dent position", d.position, -1e12, 1e12)?;
            check("dent angle_deg", d.angle_deg, -360.0, 360.0)?;
            check("dent depth", d.depth, -0.5 * small, 0.5 * small)?;
            check("dent axial_sigma", d.axial_sigma, 1e-6 * small, 1e12)?;
            check("dent angular_sigma_deg", d.angular_sigma_deg, 0.1, 180.0)?;
        }
        Ok(())
    }
}

/// Where the pipe is relative to the camera (see the module's conventions).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PipePlacement {
    /// Camera-frame x where the pipe axis crosses the camera's `z = 0` plane.
    pub offset_x: f64,
    /// Camera-frame y of that crossing.
    pub offset_y: f64,
    /// Rotation of the pipe axis about the camera's y, degrees (positive turns it toward +x).
    pub yaw_deg: f64,
    /// Rotation about the camera's x, degrees (positive turns it toward -y, up).
    pub pitch_deg: f64,
    /// Axial position of the camera along the pipe (the robot's travel).
    pub travel: f64,
}

impl PipePlacement {
    /// Pipe frame -> camera frame.
    pub fn pipe_to_camera(&self) -> CameraPose {
        let rotation = Rotation3::from_axis_angle(&Vector3::y_axis(), self.yaw_deg.to_radians())
            * Rotation3::from_axis_angle(&Vector3::x_axis(), self.pitch_deg.to_radians());
        let rotation: Matrix3<f64> = *rotation.matrix();
        let translation =
            Vector3::new(self.offset_x, self.offset_y, 0.0) - rotation * Vector3::z() * self.travel;
        CameraPose {
            rotation,
            translation,
        }
    }
}

/// An angular sector, in laser azimuth degrees, counter-clockwise from `start_deg` to `end_deg`
/// (it may wrap through 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sector {
    /// First azimuth of the sector, degrees.
    pub start_deg: f64,
    /// Last azimuth, degrees (counter-clockwise from `start_deg`).
    pub end_deg: f64,
}

impl Sector {
    /// Whether `azimuth_deg` lies in the sector.
    pub fn contains(&self, azimuth_deg: f64) -> bool {
        let span = (self.end_deg - self.start_deg).rem_euclid(360.0);
        (azimuth_deg - self.start_deg).rem_euclid(360.0) <= span
    }
}

/// A specular highlight: the ring brighter by `gain` times around an azimuth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Highlight {
    /// Laser azimuth of its centre, degrees.
    pub azimuth_deg: f64,
    /// Gaussian sigma in azimuth, degrees.
    pub sigma_deg: f64,
    /// Extra brightness at its centre, in multiples of the ring's own (4: five times as bright).
    pub gain: f64,
}

/// How a ring image is coloured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum RingColour {
    /// One grey channel (a monochrome sensor): the three raster channels are equal.
    Grey,
    /// RGB with a red laser ([`RingLook::laser_colour`]).
    Rgb,
}

/// The look of a ring image: laser, background, sensor. Levels are fractions of full scale.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RingLook {
    /// Gaussian sigma of the ring's cross-section, perpendicular to the curve (px).
    pub sigma_px: f64,
    /// Peak of the ring at its brightest azimuth (before highlights and clipping).
    pub peak: f64,
    /// Brightest over dimmest ring brightness around the ring (1 = uniform).
    pub brightness_ratio: f64,
    /// Laser azimuth of the dimmest part of the ring, degrees.
    pub dimmest_azimuth_deg: f64,
    /// Specular highlights on the ring.
    pub highlights: Vec<Highlight>,
    /// Level of the dark background (the far pipe, an unlit wall).
    pub background: f64,
    /// The robot's lights: level of the lit wall at the image's corners (0 = lights off); it
    /// falls off as the square of the distance from the principal point toward the centre.
    pub wall_light: f64,
    /// Colour of the lit wall, red, green, blue (relative, 0..=1; yellowish by default).
    pub wall_colour: [f64; 3],
    /// How the colour filters see the laser, red, green, blue.
    pub laser_colour: [f64; 3],
    /// Number of bright sensor columns at each side edge of the image.
    pub edge_columns: usize,
    /// Level those columns add.
    pub edge_column_level: f64,
    /// Gaussian read noise, standard deviation.
    pub read_noise: f64,
    /// 8 or 16 bits per sample.
    pub bit_depth: u8,
    /// Grey or RGB.
    pub colour: RingColour,
    /// Sub-samples per pixel side of the ring's light (pixel integration), 1..=16.
    pub supersample: usize,
}

impl Default for RingLook {
    /// An 8-bit RGB frame, lights off: a 1.5 px ring peaking at 0.8 of full scale, four times
    /// dimmer at its dimmest, on a background of 0.03 with read noise of 0.005.
    fn default() -> Self {
        Self {
            sigma_px: 1.5,
            peak: 0.8,
            brightness_ratio: 4.0,
            dimmest_azimuth_deg: 250.0,
            highlights: Vec::new(),
            background: 0.03,
            wall_light: 0.0,
            wall_colour: [1.0, 0.85, 0.5],
            laser_colour: [1.0, 0.08, 0.04],
            edge_columns: 0,
            edge_column_level: 0.0,
            read_noise: 0.005,
            bit_depth: 8,
            colour: RingColour::Rgb,
            supersample: 4,
        }
    }
}

impl RingLook {
    fn validate(&self) -> Result<(), SimError> {
        check("sigma_px", self.sigma_px, 0.3, 50.0)?;
        check("peak", self.peak, 0.0, 100.0)?;
        check("brightness_ratio", self.brightness_ratio, 1.0, 1e3)?;
        check(
            "dimmest_azimuth_deg",
            self.dimmest_azimuth_deg,
            -360.0,
            360.0,
        )?;
        for h in &self.highlights {
            check("highlight azimuth_deg", h.azimuth_deg, -360.0, 360.0)?;
            check("highlight sigma_deg", h.sigma_deg, 0.01, 180.0)?;
            check("highlight gain", h.gain, 0.0, 1e3)?;
        }
        check("background", self.background, 0.0, 1.0)?;
        check("wall_light", self.wall_light, 0.0, 10.0)?;
        for k in 0..3 {
            check("wall_colour", self.wall_colour[k], 0.0, 1.0)?;
            check("laser_colour", self.laser_colour[k], 0.0, 1.0)?;
        }
        check("edge_column_level", self.edge_column_level, 0.0, 10.0)?;
        check("read_noise", self.read_noise, 0.0, 1.0)?;
        if self.bit_depth != 8 && self.bit_depth != 16 {
            return Err(SimError::InvalidParameter(format!(
                "ring bit depth {}: expected 8 or 16",
                self.bit_depth
            )));
        }
        if !(1..=16).contains(&self.supersample) {
            return Err(SimError::InvalidParameter(format!(
                "ring supersample {}: expected 1..=16",
                self.supersample
            )));
        }
        Ok(())
    }

    /// Full scale in DN of the bit depth.
    pub fn full_scale(&self) -> f64 {
        if self.bit_depth == 16 {
            65_535.0
        } else {
            255.0
        }
    }

    /// The ring's peak at laser azimuth `azimuth_deg` (fraction of full scale): `peak` at the
    /// brightest, `peak / brightness_ratio` at `dimmest_azimuth_deg`, smooth in between, times
    /// the highlights.
    pub fn amplitude(&self, azimuth_deg: f64) -> f64 {
        let phase = (azimuth_deg - self.dimmest_azimuth_deg).to_radians();
        let dimming = self.brightness_ratio.powf(-(1.0 + phase.cos()) / 2.0);
        let highlight: f64 = self
            .highlights
            .iter()
            .map(|h| {
                let d = wrap_deg(azimuth_deg - h.azimuth_deg) / h.sigma_deg;
                h.gain * (-0.5 * d * d).exp()
            })
            .sum();
        self.peak * dimming * (1.0 + highlight)
    }
}

/// A camera and a ring laser in a pipe, and how the image looks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RingScene {
    /// The camera: pinhole, OpenCV five-coefficient distortion, image size.
    pub camera: Intrinsics,
    /// The laser surface in the camera frame.
    pub laser: RingLaser,
    /// The pipe's shape.
    pub pipe: Pipe,
    /// Where the pipe is relative to the camera.
    pub placement: PipePlacement,
    /// Laser azimuths where the wall is hidden (the camera's mount, cables, debris, water).
    pub occlusions: Vec<Sector>,
    /// How many laser azimuths the truth lists, evenly spaced from 0.
    pub azimuths: usize,
    /// The look.
    pub look: RingLook,
}

/// Why a ring point is not seen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Visibility {
    /// Seen by the camera.
    Visible,
    /// In an occlusion sector.
    Occluded,
    /// The line of sight from the camera is blocked by the wall (a joint's step, a dent).
    Shadowed,
    /// Behind the camera or outside the image.
    OffImage,
    /// The laser ray does not reach the wall within reach.
    NoWall,
}

/// The truth of one laser azimuth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RingPoint {
    /// Laser azimuth, degrees.
    pub azimuth_deg: f64,
    /// The lit wall point in the camera frame (scene units); `None` when the ray misses.
    pub wall: Option<Vector3<f64>>,
    /// Its image point `(u, v)`; `None` behind the camera or without a wall point.
    pub uv: Option<[f64; 2]>,
    /// Its distance from the pipe axis (NaN without a wall point).
    pub radius: f64,
    /// Whether, or why not, it is seen.
    pub visibility: Visibility,
}

impl RingPoint {
    /// Whether the camera sees the point.
    pub fn is_visible(&self) -> bool {
        self.visibility == Visibility::Visible
    }
}

/// The exact ring of a scene: its points per laser azimuth, and exact queries.
#[derive(Debug, Clone)]
pub struct RingTruth {
    scene: RingScene,
    rays: LaserRays,
    points: Vec<RingPoint>,
}

/// A rendered ring frame: the image and its truth.
#[derive(Debug, Clone)]
pub struct RingFrame {
    /// The image, DN of the bit depth's full scale, quantised (grey: equal channels).
    pub image: RgbRaster,
    /// The truth.
    pub truth: RingTruth,
}

fn check(name: &str, value: f64, low: f64, high: f64) -> Result<(), SimError> {
    if value.is_finite() && (low..=high).contains(&value) {
        Ok(())
    } else {
        Err(SimError::InvalidParameter(format!(
            "ring scene {name} = {value}: expected {low}..={high}"
        )))
    }
}

/// An angle difference in degrees wrapped to `[-180, 180)`.
fn wrap_deg(d: f64) -> f64 {
    (d + 180.0).rem_euclid(360.0) - 180.0
}

/// The laser as rays: origin, axis, the two in-plane directions and the half-angle's sine and
/// cosine.
#[derive(Debug, Clone, Copy)]
struct LaserRays {
    origin: Vector3<f64>,
    axis: Vector3<f64>,
    e1: Vector3<f64>,
    e2: Vector3<f64>,
    sin_h: f64,
    cos_h: f64,
}

impl LaserRays {
    fn new(laser: &RingLaser) -> Result<Self, SimError> {
        let (origin, axis, half_angle_deg) = match *laser {
            RingLaser::Plane { normal, offset } => {
                let n = normal.try_normalize(1e-12).ok_or_else(|| {
                    SimError::InvalidParameter("ring laser plane normal is zero".into())
                })?;
                check("laser plane offset", offset, -1e12, 1e12)?;
                if n.z.abs() < 0.05 {
                    return Err(SimError::InvalidParameter(format!(
                        "ring laser plane normal {n:?}: it must cross the optical axis (|n_z| >= 0.05)"
                    )));
                }
                let (n, offset) = if n.z < 0.0 {
                    (-n, -offset)
                } else {
                    (n, offset)
                };
                (Vector3::new(0.0, 0.0, offset / n.z), n, 90.0)
            }
            RingLaser::Cone {
                apex,
                axis,
                half_angle_deg,
            } => {
                let a = axis.try_normalize(1e-12).ok_or_else(|| {
                    SimError::InvalidParameter("ring laser cone axis is zero".into())
                })?;
                check("laser cone half_angle_deg", half_angle_deg, 1.0, 90.0)?;
                if !apex.iter().all(|x| x.is_finite()) {
                    return Err(SimError::InvalidParameter(format!(
                        "ring laser cone apex {apex:?}: expected finite"
                    )));
                }
                (apex, a, half_angle_deg)
            }
        };
        let x = Vector3::x();
        let e1 = (x - axis * axis.dot(&x))
            .try_normalize(1e-6)
            .ok_or_else(|| {
                SimError::InvalidParameter("ring laser axis is parallel to the camera's x".into())
            })?;
        let up = -Vector3::y();
        let e2 = (up - axis * axis.dot(&up) - e1 * e1.dot(&up))
            .try_normalize(1e-6)
            .ok_or_else(|| {
                SimError::InvalidParameter("ring laser axis is parallel to the camera's y".into())
            })?;
        let (sin_h, cos_h) = half_angle_deg.to_radians().sin_cos();
        Ok(Self {
            origin,
            axis,
            e1,
            e2,
            sin_h,
            cos_h,
        })
    }

    fn direction(&self, azimuth_deg: f64) -> Vector3<f64> {
        let (s, c) = azimuth_deg.to_radians().sin_cos();
        self.axis * self.cos_h + (self.e1 * c + self.e2 * s) * self.sin_h
    }
}

/// The scene's geometry prepared for ray casting.
#[derive(Debug, Clone)]
struct Geometry<'a> {
    scene: &'a RingScene,
    rays: LaserRays,
    pose: CameraPose,
    camera: Camera,
}

impl<'a> Geometry<'a> {
    /// The geometry of a checked scene and its laser's rays.
    fn with_rays(scene: &'a RingScene, rays: LaserRays) -> Self {
        Self {
            scene,
            rays,
            pose: scene.placement.pipe_to_camera(),
            camera: Camera {
                intrinsics: scene.camera,
                pose: CameraPose {
                    rotation: Matrix3::identity(),
                    translation: Vector3::zeros(),
                },
            },
        }
    }

    fn new(scene: &'a RingScene) -> Result<Self, SimError> {
        let rays = LaserRays::new(&scene.laser)?;
        let geometry = Self::with_rays(scene, rays);
        if geometry.outside(&Vector3::zeros()) > 0.0 {
            return Err(SimError::Geometry(
                "the camera is outside the pipe (check the placement's offsets)".into(),
            ));
        }
        if geometry.outside(&rays.origin) > 0.0 {
            return Err(SimError::Geometry(format!(
                "the laser's origin {:?} is outside the pipe",
                geometry.rays.origin
            )));
        }
        Ok(geometry)
    }

    /// How far a camera-frame point lies outside the wall (negative inside).
    fn outside(&self, p: &Vector3<f64>) -> f64 {
        let q = self.pose.to_world(p);
        let rho = q.x.hypot(q.y);
        let angle = (-q.y).atan2(q.x).to_degrees();
        rho - self.scene.pipe.radius(angle, q.z)
    }

    /// Distance of a camera-frame point from the pipe axis.
    fn axis_distance(&self, p: &Vector3<f64>) -> f64 {
        let q = self.pose.to_world(p);
        q.x.hypot(q.y)
    }

    /// The wall point the laser ray of `azimuth_deg` lights.
    fn wall_point(&self, azimuth_deg: f64) -> Option<Vector3<f64>> {
        let d = self.rays.direction(azimuth_deg);
        let o = self.rays.origin;
        let size = self.scene.pipe.size();
        let step = size / MARCH_STEPS_PER_RADIUS;
        let (mut lo, mut hi) = (0.0, None);
        let mut t = step;
        while t <= MARCH_REACH_RADII * size {
            if self.outside(&(o + d * t)) >= 0.0 {
                hi = Some(t);
                break;
            }
            lo = t;
            t += step;
        }
        let mut hi = hi?;
        while hi - lo > 1e-12 * size {
            let mid = 0.5 * (lo + hi);
            if self.outside(&(o + d * mid)) >= 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Some(o + d * (0.5 * (lo + hi)))
    }

    /// Whether the wall hides `wall` from the camera at the origin.
    fn shadowed(&self, wall: &Vector3<f64>) -> bool {
        let tolerance = 1e-9 * self.scene.pipe.size();
        (1..SIGHT_SAMPLES).any(|k| {
            let p = wall * (k as f64 / SIGHT_SAMPLES as f64);
            self.outside(&p) > tolerance
        })
    }

    fn in_image(&self, u: f64, v: f64) -> bool {
        let k = &self.scene.camera;
        (-0.5..=f64::from(k.width) - 0.5).contains(&u)
            && (-0.5..=f64::from(k.height) - 0.5).contains(&v)
    }

    /// The image point of a laser azimuth without the visibility checks (for curve searches).
    fn image_point(&self, azimuth_deg: f64) -> Option<[f64; 2]> {
        let wall = self.wall_point(azimuth_deg)?;
        self.camera.project_camera_point(&wall).map(|(u, v)| [u, v])
    }

    fn point(&self, azimuth_deg: f64) -> RingPoint {
        let Some(wall) = self.wall_point(azimuth_deg) else {
            return RingPoint {
                azimuth_deg,
                wall: None,
                uv: None,
                radius: f64::NAN,
                visibility: Visibility::NoWall,
            };
        };
        let uv = self.camera.project_camera_point(&wall).map(|(u, v)| [u, v]);
        let visibility = if self
            .scene
            .occlusions
            .iter()
            .any(|s| s.contains(azimuth_deg))
        {
            Visibility::Occluded
        } else if !uv.is_some_and(|[u, v]| self.in_image(u, v)) {
            Visibility::OffImage
        } else if self.shadowed(&wall) {
            Visibility::Shadowed
        } else {
            Visibility::Visible
        };
        RingPoint {
            azimuth_deg,
            wall: Some(wall),
            uv,
            radius: self.axis_distance(&wall),
            visibility,
        }
    }
}

impl RingScene {
    /// A 960x720 camera (fx = fy = 520, mild barrel distortion) on the axis of a circular pipe
    /// of radius 150, a laser plane 280 in front of the camera, perpendicular to the axis,
    /// lights off, 1080 truth azimuths.
    pub fn standard() -> Self {
        Self {
            camera: Intrinsics {
                fx: 520.0,
                fy: 520.0,
                cx: 479.5,
                cy: 359.5,
                distortion: crate::camera::BrownConrady {
                    k1: -0.08,
                    k2: 0.01,
                    p1: 0.0,
                    p2: 0.0,
                    k3: 0.0,
                },
                width: 960,
                height: 720,
            },
            laser: RingLaser::Plane {
                normal: Vector3::z(),
                offset: 280.0,
            },
            pipe: Pipe::circular(150.0),
            placement: PipePlacement::default(),
            occlusions: Vec::new(),
            azimuths: 1080,
            look: RingLook::default(),
        }
    }

    /// Checks every parameter (each error names the field and its range).
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] for a field outside its range; [`SimError::Geometry`]
    /// when the camera or the laser's origin is outside the pipe.
    pub fn validate(&self) -> Result<(), SimError> {
        let k = &self.camera;
        check("camera fx", k.fx, 1.0, 1e6)?;
        check("camera fy", k.fy, 1.0, 1e6)?;
        check("camera cx", k.cx, -1e6, 1e6)?;
        check("camera cy", k.cy, -1e6, 1e6)?;
        let d = &k.distortion;
        for (name, value) in [
            ("k1", d.k1),
            ("k2", d.k2),
            ("p1", d.p1),
            ("p2", d.p2),
            ("k3", d.k3),
        ] {
            check(&format!("distortion {name}"), value, -10.0, 10.0)?;
        }
        let max = MAX_SIDE_PX as u32;
        if !(1..=max).contains(&k.width) || !(1..=max).contains(&k.height) {
            return Err(SimError::InvalidParameter(format!(
                "ring scene image size {}x{}: expected each side in 1..={max}",
                k.width, k.height
            )));
        }
        self.pipe.validate()?;
        let p = &self.placement;
        check("placement offset_x", p.offset_x, -1e12, 1e12)?;
        check("placement offset_y", p.offset_y, -1e12, 1e12)?;
        check("placement yaw_deg", p.yaw_deg, -60.0, 60.0)?;
        check("placement pitch_deg", p.pitch_deg, -60.0, 60.0)?;
        check("placement travel", p.travel, -1e12, 1e12)?;
        for s in &self.occlusions {
            check("occlusion start_deg", s.start_deg, -360.0, 360.0)?;
            check("occlusion end_deg", s.end_deg, -360.0, 360.0)?;
        }
        if !(1..=1_000_000).contains(&self.azimuths) {
            return Err(SimError::InvalidParameter(format!(
                "ring scene azimuths = {}: expected 1..=1000000",
                self.azimuths
            )));
        }
        self.look.validate()?;
        Geometry::new(self).map(|_| ())
    }

    /// The exact ring of the scene.
    ///
    /// # Errors
    /// As [`RingScene::validate`].
    pub fn truth(&self) -> Result<RingTruth, SimError> {
        self.validate()?;
        let geometry = Geometry::new(self)?;
        let n = self.azimuths;
        let points = (0..n)
            .map(|i| geometry.point(360.0 * i as f64 / n as f64))
            .collect();
        Ok(RingTruth {
            scene: self.clone(),
            rays: geometry.rays,
            points,
        })
    }
}

impl RingTruth {
    /// The points, one per laser azimuth, in azimuth order from 0.
    pub fn points(&self) -> &[RingPoint] {
        &self.points
    }

    /// The scene this is the truth of.
    pub fn scene(&self) -> &RingScene {
        &self.scene
    }

    /// The truth at any laser azimuth (not only the listed ones).
    pub fn point_at(&self, azimuth_deg: f64) -> RingPoint {
        self.geometry().point(azimuth_deg)
    }

    /// The distance from the pipe axis of the wall point the laser lights at `azimuth_deg`
    /// (`None` when the ray misses the wall), seen or not.
    pub fn radius_at(&self, azimuth_deg: f64) -> Option<f64> {
        let g = self.geometry();
        g.wall_point(azimuth_deg).map(|w| g.axis_distance(&w))
    }

    fn geometry(&self) -> Geometry<'_> {
        Geometry::with_rays(&self.scene, self.rays)
    }

    /// Where the image ray from `centre_uv` at `angle_deg` (counter-clockwise, 0 = +u, 90 =
    /// up) first crosses the projected ring: the exact `(u, v)`, or `None` when the ray misses
    /// the ring or the crossing is not seen (an occluded sector, off the image, shadowed).
    pub fn ray_intersection(&self, centre_uv: (f64, f64), angle_deg: f64) -> Option<(f64, f64)> {
        let g = self.geometry();
        let (s, c) = angle_deg.to_radians().sin_cos();
        let dir = [c, -s];
        let (u0, v0) = centre_uv;
        // Signed distance of a point from the ray's line, and its distance along the ray.
        let side = |p: [f64; 2]| (p[0] - u0) * dir[1] - (p[1] - v0) * dir[0];
        let along = |p: [f64; 2]| (p[0] - u0) * dir[0] + (p[1] - v0) * dir[1];
        let n = self.points.len().max(720);
        let azimuth = |i: usize| 360.0 * i as f64 / n as f64;
        let samples: Vec<Option<[f64; 2]>> = if n == self.points.len() {
            self.points.iter().map(|p| p.uv).collect()
        } else {
            (0..n).map(|i| g.image_point(azimuth(i))).collect()
        };
        let mut best: Option<(f64, f64)> = None;
        for i in 0..n {
            let (Some(a), Some(b)) = (samples[i], samples[(i + 1) % n]) else {
                continue;
            };
            let (sa, sb) = (side(a), side(b));
            if sa.signum() == sb.signum() && sa != 0.0 {
                continue;
            }
            if along(a) < 0.0 && along(b) < 0.0 {
                continue;
            }
            // Bisection on the azimuth of the exact curve.
            let (mut lo, mut hi) = (azimuth(i), azimuth(i) + 360.0 / n as f64);
            let mut s_lo = sa;
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                let Some(p) = g.image_point(mid) else {
                    break;
                };
                let sm = side(p);
                if sm.signum() == s_lo.signum() && sm != 0.0 {
                    lo = mid;
                    s_lo = sm;
                } else {
                    hi = mid;
                }
            }
            let crossing = 0.5 * (lo + hi);
            let Some(p) = g.image_point(crossing) else {
                continue;
            };
            let r = along(p);
            if r >= 0.0 && best.is_none_or(|(r_best, _)| r < r_best) {
                best = Some((r, crossing));
            }
        }
        let (_, crossing) = best?;
        let point = g.point(crossing);
        let [u, v] = point.uv?;
        point.is_visible().then_some((u, v))
    }
}

/// The background (and laser-off) light of pixel `(x, y)` per channel, fraction of full scale.
fn background(scene: &RingScene, x: usize, y: usize) -> [f64; 3] {
    let look = &scene.look;
    let k = &scene.camera;
    let mut level = [look.background; 3];
    if look.wall_light > 0.0 {
        let (w, h) = (f64::from(k.width), f64::from(k.height));
        let corner2 = (w / 2.0).powi(2) + (h / 2.0).powi(2);
        let r2 = ((x as f64 - k.cx).powi(2) + (y as f64 - k.cy).powi(2)) / corner2;
        for (c, level) in level.iter_mut().enumerate() {
            *level += look.wall_light * look.wall_colour[c] * r2.min(1.5);
        }
    }
    let w = k.width as usize;
    if x < look.edge_columns || x + look.edge_columns >= w {
        for level in &mut level {
            *level += look.edge_column_level;
        }
    }
    level
}

/// The drawn ring: runs of consecutive visible curve points, with their amplitudes.
struct Curve {
    points: Vec<[f64; 2]>,
    amplitude: Vec<f64>,
    /// `(first, last)` point index of each run (inclusive; runs may wrap through the end).
    runs: Vec<(usize, usize)>,
}

impl Curve {
    fn new(geometry: &Geometry<'_>, look: &RingLook) -> Self {
        // A coarse pass sets the density: under CURVE_STEP_PX between points.
        let coarse = 360;
        let coarse_points: Vec<Option<[f64; 2]>> = (0..coarse)
            .map(|i| geometry.image_point(i as f64))
            .collect();
        let mut widest: f64 = 0.0;
        for i in 0..coarse {
            if let (Some(a), Some(b)) = (coarse_points[i], coarse_points[(i + 1) % coarse]) {
                widest = widest.max((a[0] - b[0]).hypot(a[1] - b[1]));
            }
        }
        let per_degree = ((widest / CURVE_STEP_PX).ceil() as usize).max(2);
        let n = (coarse * per_degree).min(MAX_CURVE_POINTS);
        let all: Vec<RingPoint> = (0..n)
            .map(|i| geometry.point(360.0 * i as f64 / n as f64))
            .collect();
        let mut points = Vec::new();
        let mut amplitude = Vec::new();
        let mut runs = Vec::new();
        // Start the runs after a hidden point so that a run never straddles index 0 unless the
        // whole ring is visible.
        let start = all
            .iter()
            .position(|p| !p.is_visible())
            .map_or(0, |i| i + 1);
        let mut run_start: Option<usize> = None;
        for k in 0..n {
            let p = &all[(start + k) % n];
            if let (true, Some(uv)) = (p.is_visible(), p.uv) {
                if run_start.is_none() {
                    run_start = Some(points.len());
                }
                points.push(uv);
                amplitude.push(look.amplitude(p.azimuth_deg));
            } else if let Some(s) = run_start.take() {
                runs.push((s, points.len() - 1));
            }
        }
        if let Some(s) = run_start {
            runs.push((s, points.len() - 1));
        }
        Self {
            points,
            amplitude,
            runs,
        }
    }

    /// Whether the whole ring is one closed run.
    fn closed(&self, run: (usize, usize)) -> bool {
        self.runs.len() == 1 && run.0 == 0 && run.1 + 1 == self.points.len()
    }
}

/// Renders the ring scene with the laser on; the noise depends only on `seed`.
///
/// # Errors
/// As [`RingScene::validate`].
pub fn render_ring(scene: &RingScene, seed: u64) -> Result<RingFrame, SimError> {
    let truth = scene.truth()?;
    let geometry = Geometry::new(scene)?;
    let curve = Curve::new(&geometry, &scene.look);
    let laser = draw_curve(scene, &curve);
    let image = finish(scene, Some(&laser), seed)?;
    Ok(RingFrame { image, truth })
}

/// Renders the same scene with the laser off (its own noise, from `seed`).
///
/// # Errors
/// As [`RingScene::validate`].
pub fn render_laser_off(scene: &RingScene, seed: u64) -> Result<RgbRaster, SimError> {
    scene.validate()?;
    finish(scene, None, seed)
}

/// The laser light per pixel (fraction of full scale, before the colour filters), drawn in a
/// band around the curve.
fn draw_curve(scene: &RingScene, curve: &Curve) -> Vec<f32> {
    let (w, h) = (scene.camera.width as usize, scene.camera.height as usize);
    let look = &scene.look;
    let sigma = look.sigma_px;
    let reach = BAND_SIGMA * sigma + 2.0;
    // Nearest segment per pixel centre, found by visiting each segment's neighbourhood.
    let mut nearest = vec![(f32::INFINITY, u32::MAX); w * h];
    let mut band = Vec::new();
    for &run in &curve.runs {
        for seg in segments(curve, run) {
            let (a, b) = (curve.points[seg.0], curve.points[seg.1]);
            let x0 = (a[0].min(b[0]) - reach).floor().max(0.0) as usize;
            let x1 = ((a[0].max(b[0]) + reach).ceil().max(0.0) as usize).min(w - 1);
            let y0 = (a[1].min(b[1]) - reach).floor().max(0.0) as usize;
            let y1 = ((a[1].max(b[1]) + reach).ceil().max(0.0) as usize).min(h - 1);
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let d = point_segment(x as f64, y as f64, a, b).0;
                    let cell = &mut nearest[y * w + x];
                    if d < reach && (d as f32) < cell.0 {
                        if cell.1 == u32::MAX {
                            band.push(y * w + x);
                        }
                        *cell = (d as f32, seg.0 as u32);
                    }
                }
            }
        }
    }
    let mut light = vec![0f32; w * h];
    let n = look.supersample;
    let inv2s2 = 0.5 / (sigma * sigma);
    for &pixel in &band {
        let (x, y) = ((pixel % w) as f64, (pixel / w) as f64);
        let first = nearest[pixel].1 as usize;
        let Some(&run) = curve.runs.iter().find(|r| in_run(curve, **r, first)) else {
            continue;
        };
        // Segments near the pixel centre's nearest one cover every sub-sample's nearest.
        let neighbours = neighbour_segments(curve, run, first, 4 + (sigma as usize));
        let mut sum = 0.0;
        for j in 0..n {
            let sy = y - 0.5 + (j as f64 + 0.5) / n as f64;
            for i in 0..n {
                let sx = x - 0.5 + (i as f64 + 0.5) / n as f64;
                let mut best = (f64::INFINITY, 0.0);
                for seg in &neighbours {
                    let (a, b) = (curve.points[seg.0], curve.points[seg.1]);
                    let (d, t) = point_segment(sx, sy, a, b);
                    let open_start = seg.0 == run.0 && !curve.closed(run);
                    let open_end = seg.1 == run.1 && !curve.closed(run);
                    // The ends of a run are cut square: no light beyond them.
                    if (open_start && t <= 0.0) || (open_end && t >= 1.0) {
                        continue;
                    }
                    if d < best.0 {
                        let amp = curve.amplitude[seg.0] * (1.0 - t.clamp(0.0, 1.0))
                            + curve.amplitude[seg.1] * t.clamp(0.0, 1.0);
                        best = (d, amp);
                    }
                }
                if best.0.is_finite() {
                    sum += best.1 * (-best.0 * best.0 * inv2s2).exp();
                }
            }
        }
        light[pixel] = (sum / (n * n) as f64) as f32;
    }
    light
}

/// The segments `(i, i + 1)` of a run (with the closing one of a closed ring).
fn segments(curve: &Curve, run: (usize, usize)) -> Vec<(usize, usize)> {
    let mut out: Vec<(usize, usize)> = (run.0..run.1).map(|i| (i, i + 1)).collect();
    if curve.closed(run) && run.1 > run.0 {
        out.push((run.1, run.0));
    }
    out
}

fn in_run(curve: &Curve, run: (usize, usize), i: usize) -> bool {
    (run.0..=run.1).contains(&i) && (i < run.1 || curve.closed(run))
}

/// Up to `reach` segments on each side of segment `first` within its run.
fn neighbour_segments(
    curve: &Curve,
    run: (usize, usize),
    first: usize,
    reach: usize,
) -> Vec<(usize, usize)> {
    let len = run.1 - run.0 + 1;
    if curve.closed(run) {
        let count = (2 * reach + 1).min(len);
        (0..count)
            .map(|k| {
                let i = (first + len - reach.min(len) + k) % len;
                (i, (i + 1) % len)
            })
            .collect()
    } else {
        let lo = first.saturating_sub(reach).max(run.0);
        let hi = (first + reach).min(run.1.saturating_sub(1));
        (lo..=hi).map(|i| (i, i + 1)).collect()
    }
}

/// Distance of `(x, y)` from the segment `a b` and the parameter of its foot, unclamped
/// outside `[0, 1]` (the distance is to the nearest end there).
fn point_segment(x: f64, y: f64, a: [f64; 2], b: [f64; 2]) -> (f64, f64) {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        ((x - a[0]) * dx + (y - a[1]) * dy) / len2
    } else {
        0.0
    };
    let tc = t.clamp(0.0, 1.0);
    let (px, py) = (a[0] + tc * dx, a[1] + tc * dy);
    ((x - px).hypot(y - py), t)
}

/// Background, laser light, sensor noise, clipping and quantisation.
fn finish(scene: &RingScene, laser: Option<&[f32]>, seed: u64) -> Result<RgbRaster, SimError> {
    let look = &scene.look;
    let (w, h) = (scene.camera.width as usize, scene.camera.height as usize);
    let full = look.full_scale();
    let mut raster = RgbRaster::filled(w, h, full, 0.0)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let data = raster.as_mut_slice();
    let channels = match look.colour {
        RingColour::Grey => 1,
        RingColour::Rgb => 3,
    };
    for y in 0..h {
        for x in 0..w {
            let pixel = y * w + x;
            let base = background(scene, x, y);
            let ring = laser.map_or(0.0, |l| f64::from(l[pixel]));
            let mut out = [0.0; 3];
            for c in 0..channels {
                let (light, filter) = match look.colour {
                    RingColour::Grey => (base[0], 1.0),
                    RingColour::Rgb => (base[c], look.laser_colour[c]),
                };
                let noise = if look.read_noise > 0.0 {
                    let z: f64 = StandardNormal.sample(&mut rng);
                    look.read_noise * z
                } else {
                    0.0
                };
                out[c] = ((light + ring * filter + noise) * full)
                    .round()
                    .clamp(0.0, full);
            }
            if channels == 1 {
                out = [out[0]; 3];
            }
            data[pixel * 3..pixel * 3 + 3].copy_from_slice(&out);
        }
    }
    Ok(raster)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_centred_plane_in_a_circular_pipe_lights_the_radius_everywhere() {
        let scene = RingScene::standard();
        let truth = scene.truth().unwrap();
        assert_eq!(truth.points().len(), 1080);
        for p in truth.points() {
            assert!(p.is_visible(), "{p:?}");
            assert!((p.radius - 150.0).abs() < 1e-9, "{p:?}");
            let wall = p.wall.unwrap();
            assert!((wall.z - 280.0).abs() < 1e-9, "{wall:?}");
        }
        let (u, v) = truth.ray_intersection((479.5, 359.5), 30.0).unwrap();
        let angle = (-(v - 359.5)).atan2(u - 479.5).to_degrees();
        assert!((angle - 30.0).abs() < 1e-9, "{angle}");
        let p = truth.point_at(30.0).uv.unwrap();
        assert!((p[0] - u).abs() < 1e-9 && (p[1] - v).abs() < 1e-9);
    }
}
