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
//! front of the camera and inside the image, and not behind a cable (a band in the image, in
//! front of the wall: [`Visibility::Covered`]). [`RingTruth::ray_intersection`] finds where an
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
//! full scale and quantised. A [`Reflection`] adds a dimmer, blurred copy of the ring's curve
//! drawn the same way; a [`Cable`] is painted over the scene (ring, far pipe, wall), under the
//! sensor's edge columns and noise; one that crosses the laser's plane shows the ring on its
//! sheath, displaced toward the principal point ([`Cable::laser_offset_px`]).

use nalgebra::{Matrix3, Rotation3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::SimError;
use crate::camera::{Camera, CameraPose, Intrinsics};
use crate::stripes::{MAX_SIDE_PX, RgbRaster};

/// Marching steps per pipe radius while casting a laser ray to the wall.
const MARCH_STEPS_PER_RADIUS: f64 = 32.0;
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

impl RingLaser {
    /// A plane square to the optical axis, `distance` ahead of the camera.
    pub fn plane_ahead(distance: f64) -> Self {
        Self::Plane {
            normal: Vector3::z(),
            offset: distance,
        }
    }

    /// A cone from the camera centre about the optical axis, `half_angle_deg` wide.
    pub fn cone_ahead(half_angle_deg: f64) -> Self {
        Self::Cone {
            apex: Vector3::zeros(),
            axis: Vector3::z(),
            half_angle_deg,
        }
    }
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

/// A reflection of the ring (a wet invert, a shiny wall): a dimmer, blurred copy of the ring's
/// projected curve, scaled about the principal point, over some or all laser azimuths. It is
/// light only: the truth of the ring is unchanged by it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Reflection {
    /// Image scale of the copy about the principal point: below 1 it lies inside the ring
    /// (nearer the far pipe), above 1 outside it.
    pub scale: f64,
    /// Its brightness, in multiples of the ring's at the same azimuth (a reflection is dimmer:
    /// at most 1).
    pub gain: f64,
    /// Gaussian sigma of its cross-section, px (a blurred copy: usually wider than the ring).
    pub sigma_px: f64,
    /// The laser azimuths it covers; `None`: the whole circle.
    pub sector: Option<Sector>,
}

impl Reflection {
    /// The image point of the copy of the ring's image point `uv` (`principal` the
    /// principal point).
    pub fn image_of(&self, uv: [f64; 2], principal: [f64; 2]) -> [f64; 2] {
        [
            principal[0] + self.scale * (uv[0] - principal[0]),
            principal[1] + self.scale * (uv[1] - principal[1]),
        ]
    }

    fn validate(&self) -> Result<(), SimError> {
        check("reflection scale", self.scale, 0.2, 3.0)?;
        check("reflection gain", self.gain, 0.0, 1.0)?;
        check("reflection sigma_px", self.sigma_px, 0.3, 50.0)?;
        if let Some(s) = &self.sector {
            check("reflection start_deg", s.start_deg, -360.0, 360.0)?;
            check("reflection end_deg", s.end_deg, -360.0, 360.0)?;
        }
        Ok(())
    }
}

/// A cable in view, in front of the wall: a band of `width_px` about a curved centre line in
/// the image (a quadratic Bezier curve from `path[0]` through the control point `path[1]` to
/// `path[2]`), bright or dark. It hides what lies behind it: the ring where it crosses it
/// ([`Visibility::Covered`]), the far pipe and the lit wall.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Cable {
    /// Start, control point and end of the centre line, image px `(u, v)`.
    pub path: [[f64; 2]; 3],
    /// Width of the band, px.
    pub width_px: f64,
    /// Its level on the centre line, fraction of full scale (0: a black cable; a bright sheath
    /// near 1), falling to 0.6 of it at the band's sides (a round cable lit from the camera).
    pub level: f64,
    /// `Some(d)`: the cable crosses the laser's plane, so the ring shows on its sheath too, as
    /// bright as on the wall but displaced by `d` px toward the principal point (the parallax
    /// of a cable in front of the wall; negative: away from it). `None`: the laser passes it.
    #[serde(default)]
    pub laser_offset_px: Option<f64>,
}

/// Segments of the polyline that stands for a cable's centre line.
const CABLE_SEGMENTS: usize = 64;

impl Cable {
    /// The centre line as a polyline of `CABLE_SEGMENTS` segments.
    fn polyline(&self) -> Vec<[f64; 2]> {
        let [a, c, b] = self.path;
        (0..=CABLE_SEGMENTS)
            .map(|k| {
                let t = k as f64 / CABLE_SEGMENTS as f64;
                let (p, q, r) = ((1.0 - t) * (1.0 - t), 2.0 * t * (1.0 - t), t * t);
                [
                    p * a[0] + q * c[0] + r * b[0],
                    p * a[1] + q * c[1] + r * b[1],
                ]
            })
            .collect()
    }

    /// The distance of `(u, v)` from the centre line, px.
    fn distance(polyline: &[[f64; 2]], u: f64, v: f64) -> f64 {
        polyline
            .windows(2)
            .map(|s| point_segment(u, v, s[0], s[1]).0)
            .fold(f64::INFINITY, f64::min)
            .sqrt()
    }

    /// Whether the band hides the image point `(u, v)`.
    pub fn covers(&self, u: f64, v: f64) -> bool {
        Self::distance(&self.polyline(), u, v) <= 0.5 * self.width_px
    }

    fn validate(&self) -> Result<(), SimError> {
        for p in &self.path {
            check("cable path u", p[0], -1e6, 1e6)?;
            check("cable path v", p[1], -1e6, 1e6)?;
        }
        check("cable width_px", self.width_px, 0.5, 1e4)?;
        if let Some(d) = self.laser_offset_px {
            check("cable laser_offset_px", d, -1e4, 1e4)?;
        }
        check("cable level", self.level, 0.0, 1.0)
    }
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
    /// Reflections of the ring (light only; the ring's truth is unchanged).
    #[serde(default)]
    pub reflections: Vec<Reflection>,
    /// Cables in view, in front of the wall: they hide the ring where they cross it.
    #[serde(default)]
    pub cables: Vec<Cable>,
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
    /// Behind a cable in view (its image point under the cable's band).
    Covered,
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
    /// The point of a laser ray that reaches no surface.
    fn missing(azimuth_deg: f64) -> Self {
        Self {
            azimuth_deg,
            wall: None,
            uv: None,
            radius: f64::NAN,
            visibility: Visibility::NoWall,
        }
    }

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

/// The root of `f` in `[lo, hi]`, where `f(lo) < 0 <= f(hi)`, to `tolerance` in `t`: the
/// Illinois variant of regula falsi (superlinear on a smooth wall), falling back to bisection
/// when an interpolated step would not shrink the bracket enough (a joint's step face, where
/// `f` jumps).
fn bracketed_root(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64, tolerance: f64) -> f64 {
    let (mut f_lo, mut f_hi) = (f(lo), f(hi));
    let mut side = 0;
    for _ in 0..200 {
        if hi - lo <= tolerance {
            break;
        }
        let width = hi - lo;
        let mut t = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
        if !(t > lo + 0.01 * width && t < hi - 0.01 * width) {
            t = 0.5 * (lo + hi);
        }
        let ft = f(t);
        if ft >= 0.0 {
            (hi, f_hi) = (t, ft);
            if side == 1 {
                f_lo *= 0.5;
            }
            side = 1;
        } else {
            (lo, f_lo) = (t, ft);
            if side == -1 {
                f_hi *= 0.5;
            }
            side = -1;
        }
        if ft == 0.0 {
            return t;
        }
    }
    0.5 * (lo + hi)
}

fn check_count(azimuths: usize) -> Result<(), SimError> {
    if (1..=1_000_000).contains(&azimuths) {
        Ok(())
    } else {
        Err(SimError::InvalidParameter(format!(
            "ring azimuths = {azimuths}: expected 1..=1000000"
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
        let hi = hi?;
        let t = bracketed_root(|t| self.outside(&(o + d * t)), lo, hi, 1e-12 * size);
        Some(o + d * t)
    }

    /// Whether the wall hides `wall` from the camera at the origin. A pipe without joints or
    /// dents is convex inside, so nothing on its wall is hidden from a camera inside it.
    fn shadowed(&self, wall: &Vector3<f64>) -> bool {
        let pipe = &self.scene.pipe;
        if pipe.joints.is_empty() && pipe.dents.is_empty() {
            return false;
        }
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
            return RingPoint::missing(azimuth_deg);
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
        } else if uv.is_some_and(|[u, v]| self.scene.cables.iter().any(|c| c.covers(u, v))) {
            Visibility::Covered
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
            laser: RingLaser::plane_ahead(280.0),
            pipe: Pipe::circular(150.0),
            placement: PipePlacement::default(),
            occlusions: Vec::new(),
            reflections: Vec::new(),
            cables: Vec::new(),
            azimuths: 1080,
            look: RingLook::default(),
        }
    }

    /// A calibration pipe: a circular pipe of `diameter` at a known `placement`, without
    /// joints, dents or occlusions, seen by `camera` with `laser`, in the standard look.
    pub fn calibration_pipe(
        camera: Intrinsics,
        laser: RingLaser,
        diameter: f64,
        placement: PipePlacement,
    ) -> Self {
        Self {
            camera,
            laser,
            pipe: Pipe::circular(diameter / 2.0),
            placement,
            ..Self::standard()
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
        for r in &self.reflections {
            r.validate()?;
        }
        for c in &self.cables {
            c.validate()?;
        }
        check_count(self.azimuths)?;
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
            // A point on the line counts on the positive side: a ray through a sample point
            // crosses exactly one of the two segments that meet there.
            let (sa, sb) = (side(a) >= 0.0, side(b) >= 0.0);
            if sa == sb {
                continue;
            }
            if along(a) < 0.0 && along(b) < 0.0 {
                continue;
            }
            // Bisection on the azimuth of the exact curve.
            let (mut lo, mut hi) = (azimuth(i), azimuth(i) + 360.0 / n as f64);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                let Some(p) = g.image_point(mid) else {
                    break;
                };
                if (side(p) >= 0.0) == sa {
                    lo = mid;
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

/// A run of consecutive visible curve points `start..=end`; a closed run (the whole ring
/// seen) repeats its first point at `end`.
#[derive(Debug, Clone, Copy)]
struct Run {
    start: usize,
    end: usize,
    closed: bool,
}

impl Run {
    fn segments(&self) -> usize {
        self.end - self.start
    }
}

/// The drawn ring: runs of consecutive visible curve points, with their amplitudes.
struct Curve {
    points: Vec<[f64; 2]>,
    amplitude: Vec<f64>,
    runs: Vec<Run>,
}

impl Curve {
    /// The curve of `point` (the truth at a laser azimuth), each point's amplitude from
    /// `amplitude`.
    fn new(point: impl Fn(f64) -> RingPoint, amplitude: impl Fn(&RingPoint) -> f64) -> Self {
        // A coarse pass sets the density: under CURVE_STEP_PX between points.
        let coarse = 360;
        let coarse_points: Vec<Option<[f64; 2]>> =
            (0..coarse).map(|i| point(i as f64).uv).collect();
        let mut widest: f64 = 0.0;
        for i in 0..coarse {
            if let (Some(a), Some(b)) = (coarse_points[i], coarse_points[(i + 1) % coarse]) {
                widest = widest.max((a[0] - b[0]).hypot(a[1] - b[1]));
            }
        }
        let per_degree = ((widest / CURVE_STEP_PX).ceil() as usize).max(2);
        let n = (coarse * per_degree).min(MAX_CURVE_POINTS);
        let all: Vec<RingPoint> = (0..n).map(|i| point(360.0 * i as f64 / n as f64)).collect();
        let mut curve = Self {
            points: Vec::with_capacity(n + 1),
            amplitude: Vec::with_capacity(n + 1),
            runs: Vec::new(),
        };
        let Some(hidden) = all.iter().position(|p| !p.is_visible()) else {
            for p in all.iter().chain(all.first()) {
                curve.push(p, amplitude(p));
            }
            curve.runs.push(Run {
                start: 0,
                end: n,
                closed: true,
            });
            return curve;
        };
        // Start after a hidden point so that no run straddles the end of the list.
        let mut start: Option<usize> = None;
        for k in 1..=n {
            let p = &all[(hidden + k) % n];
            if p.is_visible() {
                start.get_or_insert(curve.points.len());
                curve.push(p, amplitude(p));
            } else if let Some(first) = start.take() {
                curve.close_run(first);
            }
        }
        if let Some(first) = start {
            curve.close_run(first);
        }
        curve
    }

    fn push(&mut self, p: &RingPoint, amplitude: f64) {
        if let Some(uv) = p.uv {
            self.points.push(uv);
            self.amplitude.push(amplitude);
        }
    }

    fn close_run(&mut self, first: usize) {
        let end = self.points.len() - 1;
        if end > first {
            self.runs.push(Run {
                start: first,
                end,
                closed: false,
            });
        }
    }

    /// The end points of segment `s` of `run`.
    fn segment(&self, run: &Run, s: usize) -> ([f64; 2], [f64; 2]) {
        (self.points[run.start + s], self.points[run.start + s + 1])
    }

    /// The amplitude at parameter `t` of segment `s` of `run`.
    fn amplitude_at(&self, run: &Run, s: usize, t: f64) -> f64 {
        let t = t.clamp(0.0, 1.0);
        self.amplitude[run.start + s] * (1.0 - t) + self.amplitude[run.start + s + 1] * t
    }
}

/// Renders the ring scene with the laser on; the noise depends only on `seed`.
///
/// # Errors
/// As [`RingScene::validate`].
pub fn render_ring(scene: &RingScene, seed: u64) -> Result<RingFrame, SimError> {
    let truth = scene.truth()?;
    let geometry = Geometry::new(scene)?;
    let curve = Curve::new(
        |a| geometry.point(a),
        |p| scene.look.amplitude(p.azimuth_deg),
    );
    let mut laser = draw_curve(&scene.camera, &scene.look, scene.look.sigma_px, &curve);
    let principal = [scene.camera.cx, scene.camera.cy];
    for reflection in &scene.reflections {
        // The ring's curve scaled, seen wherever it falls in the image over its sector.
        add_copy(
            &mut laser,
            scene,
            &geometry,
            (reflection.sigma_px, reflection.gain),
            |uv| reflection.image_of(uv, principal),
            |p| reflection.sector.is_none_or(|s| s.contains(p.azimuth_deg)),
        );
    }
    // The ring on the cables that cross the laser's plane: the ring's curve displaced toward
    // the principal point, lit only where that copy lies on the cable (the wall's own ring
    // there is hidden, `Visibility::Covered`); shown through the cable's cover in `finish`.
    let mut on_cables = vec![0f32; laser.len()];
    for cable in &scene.cables {
        let Some(offset) = cable.laser_offset_px else {
            continue;
        };
        let line = cable.polyline();
        let half = 0.5 * cable.width_px;
        add_copy(
            &mut on_cables,
            scene,
            &geometry,
            (scene.look.sigma_px, 1.0),
            |[u, v]| {
                let (du, dv) = (u - principal[0], v - principal[1]);
                let norm = du.hypot(dv).max(1e-9);
                [u - offset * du / norm, v - offset * dv / norm]
            },
            |p| {
                p.visibility != Visibility::Occluded
                    && p.uv
                        .is_some_and(|[u, v]| Cable::distance(&line, u, v) <= half)
            },
        );
    }
    let image = finish(scene, Some((&laser, &on_cables)), seed)?;
    Ok(RingFrame { image, truth })
}

/// Adds to `light` a copy of the ring's curve moved to `moved(uv)`, of cross-section and gain
/// `(sigma_px, gain)` (times the ring's amplitude), drawn where the moved point lies in the
/// image and `seen` holds of it (the point with its moved `uv` and the ring's visibility).
fn add_copy(
    light: &mut [f32],
    scene: &RingScene,
    geometry: &Geometry,
    (sigma_px, gain): (f64, f64),
    moved: impl Fn([f64; 2]) -> [f64; 2],
    seen: impl Fn(&RingPoint) -> bool,
) {
    let copy = Curve::new(
        |a| {
            let mut p = geometry.point(a);
            p.uv = p.uv.map(&moved);
            let drawn = p.uv.is_some_and(|[u, v]| geometry.in_image(u, v)) && seen(&p);
            p.visibility = if drawn {
                Visibility::Visible
            } else {
                Visibility::OffImage
            };
            p
        },
        |p| gain * scene.look.amplitude(p.azimuth_deg),
    );
    let drawn = draw_curve(&scene.camera, &scene.look, sigma_px, &copy);
    light.iter_mut().zip(drawn).for_each(|(l, r)| *l += r);
}

/// Renders the same scene with the laser off (its own noise, from `seed`).
///
/// # Errors
/// As [`RingScene::validate`].
pub fn render_laser_off(scene: &RingScene, seed: u64) -> Result<RgbRaster, SimError> {
    scene.validate()?;
    finish(scene, None, seed)
}

/// The laser light per pixel (fraction of full scale, before the colour filters) of a curve of
/// Gaussian cross-section `sigma_px`, drawn in a band around it.
fn draw_curve(camera: &Intrinsics, look: &RingLook, sigma_px: f64, curve: &Curve) -> Vec<f32> {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let sigma = sigma_px;
    let reach = BAND_SIGMA * sigma + 2.0;
    // A seed segment per band pixel: the first segment whose normal line, stepped at half a
    // pixel out to the band's reach on both sides, passes through the pixel.
    let mut seed = vec![(u32::MAX, u32::MAX); w * h];
    let mut band = Vec::new();
    let steps = (2.0 * reach).ceil() as i32;
    for (r, run) in curve.runs.iter().enumerate() {
        for s in 0..run.segments() {
            let (a, b) = curve.segment(run, s);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len = dx.hypot(dy);
            if len == 0.0 {
                continue;
            }
            let (nx, ny) = (-dy / len, dx / len);
            let (mx, my) = (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]));
            for k in -steps..=steps {
                let (px, py) = (mx + nx * 0.5 * f64::from(k), my + ny * 0.5 * f64::from(k));
                let (x, y) = (px.round(), py.round());
                if x < 0.0 || y < 0.0 || x >= w as f64 || y >= h as f64 {
                    continue;
                }
                let pixel = y as usize * w + x as usize;
                if seed[pixel].0 == u32::MAX {
                    seed[pixel] = (r as u32, s as u32);
                    band.push(pixel);
                }
            }
        }
    }
    let mut light = vec![0f32; w * h];
    let n = look.supersample;
    let inv2s2 = 0.5 / (sigma * sigma);
    for &pixel in &band {
        let (x, y) = ((pixel % w) as f64, (pixel / w) as f64);
        let (r, first) = seed[pixel];
        let run = &curve.runs[r as usize];
        let m = run.segments();
        // The neighbour of segment `s` one step along `dir` (+1 or -1), wrapping on a closed run.
        let step = |s: usize, forward: bool| -> Option<usize> {
            match (forward, run.closed) {
                (true, _) if s + 1 < m => Some(s + 1),
                (true, true) => Some(0),
                (false, _) if s > 0 => Some(s - 1),
                (false, true) => Some(m - 1),
                _ => None,
            }
        };
        let mut sum = 0.0;
        let mut s = first as usize;
        for j in 0..n {
            let sy = y - 0.5 + (j as f64 + 0.5) / n as f64;
            for i in 0..n {
                let sx = x - 0.5 + (i as f64 + 0.5) / n as f64;
                // Walk from the last sub-sample's segment to this one's nearest: the distance
                // along a smooth curve has one minimum within the band.
                let (a, b) = curve.segment(run, s);
                let (mut d2, mut t) = point_segment(sx, sy, a, b);
                for forward in [true, false] {
                    while (forward && t > 1.0) || (!forward && t < 0.0) {
                        let Some(next) = step(s, forward) else {
                            break;
                        };
                        let (a, b) = curve.segment(run, next);
                        let (d2n, tn) = point_segment(sx, sy, a, b);
                        if d2n > d2 {
                            break;
                        }
                        (s, d2, t) = (next, d2n, tn);
                    }
                }
                // The ends of an open run are cut square: no light beyond them.
                let beyond = !run.closed && ((s == 0 && t < 0.0) || (s + 1 == m && t > 1.0));
                if !beyond {
                    sum += curve.amplitude_at(run, s, t) * (-d2 * inv2s2).exp();
                }
            }
        }
        light[pixel] = (sum / (n * n) as f64) as f32;
    }
    light
}

/// Squared distance of `(x, y)` from the segment `a b` and the parameter of its foot,
/// unclamped outside `[0, 1]` (the distance is to the nearest end there).
fn point_segment(x: f64, y: f64, a: [f64; 2], b: [f64; 2]) -> (f64, f64) {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        ((x - a[0]) * dx + (y - a[1]) * dy) / len2
    } else {
        0.0
    };
    let tc = t.clamp(0.0, 1.0);
    let (ex, ey) = (x - a[0] - tc * dx, y - a[1] - tc * dy);
    (ex * ex + ey * ey, t)
}

/// The cables' cover per pixel: how much of the pixel a cable hides (0..=1, a 1 px ramp at
/// the band's sides) and the cable's level there; the last cable listed lies in front.
fn cable_cover(scene: &RingScene) -> Vec<(f32, f32)> {
    let (w, h) = (scene.camera.width as usize, scene.camera.height as usize);
    let mut cover = vec![(0f32, 0f32); w * h];
    for cable in &scene.cables {
        let line = cable.polyline();
        let half = 0.5 * cable.width_px;
        let reach = half + 1.0;
        let (mut u0, mut v0, mut u1, mut v1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for p in &line {
            (u0, v0) = (u0.min(p[0] - reach), v0.min(p[1] - reach));
            (u1, v1) = (u1.max(p[0] + reach), v1.max(p[1] + reach));
        }
        let columns =
            (u0.ceil().max(0.0) as usize)..((u1.floor() + 1.0).clamp(0.0, w as f64) as usize);
        let rows =
            (v0.ceil().max(0.0) as usize)..((v1.floor() + 1.0).clamp(0.0, h as f64) as usize);
        for y in rows {
            for x in columns.clone() {
                let d = Cable::distance(&line, x as f64, y as f64);
                let alpha = (half + 0.5 - d).clamp(0.0, 1.0);
                if alpha > 0.0 {
                    let across = (d / half).min(1.0);
                    let shade = cable.level * (0.6 + 0.4 * (1.0 - across * across).sqrt());
                    let (a, l) = cover[y * w + x];
                    // Over what is already there, as a painter would.
                    let a2 = alpha + f64::from(a) * (1.0 - alpha);
                    let l2 = (shade * alpha + f64::from(l * a) * (1.0 - alpha)) / a2;
                    cover[y * w + x] = (a2 as f32, l2 as f32);
                }
            }
        }
    }
    cover
}

/// Background, laser light, cables, sensor noise, clipping and quantisation.
///
/// The background is `background` everywhere, plus the lit wall `wall_light * wall_colour *
/// min(r^2, 1.5)` (`r` the distance from the principal point over the half-diagonal); a cable
/// replaces the background and the laser light by its own grey level (plus the ring's light
/// on it, `laser.1`, where it crosses the laser's plane) where it covers the pixel; the edge
/// columns add `edge_column_level` over everything.
fn finish(
    scene: &RingScene,
    laser: Option<(&[f32], &[f32])>,
    seed: u64,
) -> Result<RgbRaster, SimError> {
    let look = &scene.look;
    let k = &scene.camera;
    let (w, h) = (k.width as usize, k.height as usize);
    let full = look.full_scale();
    let mut raster = RgbRaster::filled(w, h, full, 0.0)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let data = raster.as_mut_slice();
    let (wall, filter) = match look.colour {
        RingColour::Grey => ([look.wall_light; 3], [1.0; 3]),
        RingColour::Rgb => (
            look.wall_colour.map(|c| c * look.wall_light),
            look.laser_colour,
        ),
    };
    let channels = if look.colour == RingColour::Grey {
        1
    } else {
        3
    };
    let corner2 = (w as f64 / 2.0).powi(2) + (h as f64 / 2.0).powi(2);
    let cover = cable_cover(scene);
    for y in 0..h {
        let dy2 = (y as f64 - k.cy).powi(2);
        for x in 0..w {
            let pixel = y * w + x;
            let r2 = (((x as f64 - k.cx).powi(2) + dy2) / corner2).min(1.5);
            let edge = if x < look.edge_columns || x + look.edge_columns >= w {
                look.edge_column_level
            } else {
                0.0
            };
            let (ring, on_cable) = laser.map_or((0.0, 0.0), |(l, c)| {
                (f64::from(l[pixel]), f64::from(c[pixel]))
            });
            let out = &mut data[pixel * 3..pixel * 3 + 3];
            for c in 0..channels {
                let noise = if look.read_noise > 0.0 {
                    let z: f64 = StandardNormal.sample(&mut rng);
                    look.read_noise * z
                } else {
                    0.0
                };
                let (alpha, cable) = (f64::from(cover[pixel].0), f64::from(cover[pixel].1));
                let scene_light = look.background + wall[c] * r2 + ring * filter[c];
                let cable = cable + on_cable * filter[c];
                let light = scene_light * (1.0 - alpha) + cable * alpha + edge + noise;
                out[c] = (light * full).round().clamp(0.0, full);
            }
            if channels == 1 {
                out[1] = out[0];
                out[2] = out[0];
            }
        }
    }
    Ok(raster)
}

/// The header of the truth table: one row per frame and laser azimuth.
pub const TRUTH_CSV_HEADER: &str = "frame,azimuth_deg,visible,x,y,z,u,v,radius";

impl RingTruth {
    /// Appends this truth's rows of the truth table (see [`TRUTH_CSV_HEADER`]) for `frame`:
    /// `visible` is 1 or 0; the wall point, image point and radius are empty where there is
    /// none.
    pub fn write_csv_rows(&self, frame: usize, out: &mut String) {
        use std::fmt::Write as _;
        for p in &self.points {
            let wall = p
                .wall
                .map_or(",,".to_string(), |w| format!("{},{},{}", w.x, w.y, w.z));
            let uv = p.uv.map_or(",".to_string(), |[u, v]| format!("{u},{v}"));
            let radius = if p.radius.is_finite() {
                p.radius.to_string()
            } else {
                String::new()
            };
            // Writing to a String cannot fail.
            let _ = writeln!(
                out,
                "{frame},{},{},{wall},{uv},{radius}",
                p.azimuth_deg,
                u8::from(p.is_visible())
            );
        }
    }
}

/// A rendered ring raster as PNG bytes: one grey channel for [`RingColour::Grey`], RGB
/// otherwise, at the look's bit depth (feature `images`).
///
/// # Errors
/// [`SimError::Encode`] when the encoder fails.
#[cfg(feature = "images")]
pub fn encode_ring_png(raster: &RgbRaster, look: &RingLook) -> Result<Vec<u8>, SimError> {
    use crate::encode::{ImageFormat, ViewEncoding, encode_raster, encode_view};
    let sixteen = look.bit_depth == 16;
    match look.colour {
        RingColour::Rgb => encode_raster(
            raster,
            if sixteen {
                ImageFormat::Png16
            } else {
                ImageFormat::Png8
            },
        ),
        RingColour::Grey => {
            let (w, h) = (raster.width() as u32, raster.height() as u32);
            let grey = raster.as_slice().iter().step_by(3);
            let size = || SimError::Encode("ring image buffer size".into());
            let image = if sixteen {
                image::DynamicImage::ImageLuma16(
                    image::ImageBuffer::from_raw(w, h, grey.map(|&x| x as u16).collect())
                        .ok_or_else(size)?,
                )
            } else {
                image::DynamicImage::ImageLuma8(
                    image::ImageBuffer::from_raw(w, h, grey.map(|&x| x as u8).collect())
                        .ok_or_else(size)?,
                )
            };
            encode_view(&image, ViewEncoding::Png)
        }
    }
}

#[cfg(feature = "images")]
mod board;
#[cfg(feature = "images")]
pub use board::{RingBoardScene, RingBoardView, render_ring_board};

#[cfg(test)]
mod tests;
