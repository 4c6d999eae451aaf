//! Jig image sets from a known camera-laser geometry.
//!
//! The head frame (inches): the origin is the head's point of measurement P on the stepper's
//! rotation axis; `y` runs along that axis; `x` is the jig's sliding axis (the radial
//! measurement direction); `z = x × y`. The laser plane is `z = 0`, so it contains the stepper
//! axis and the sliding axis, as on the dissertation's jig ("the sliding axis was aligned
//! perpendicularly to the robot and parallel to the laser plane"). The aluminium block's face
//! is the plane `x = d`; the laser draws on it the line `(d, s, 0)`, every point of which lies
//! at radius `d` from the stepper axis. A [`JigHead`] holds the camera posed in this frame; the
//! image column of the laser line on any row comes from intersecting that line with the row's
//! pre-image (Newton on the line parameter `s`).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::SimError;
use crate::camera::{BrownConrady, Camera, CameraPose, Intrinsics};
use crate::stripes::{RgbRaster, StripeStyle, render_stripe};

/// One camera-laser head on the jig: a posed camera in the head frame (see the module doc).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JigHead {
    /// The head's name (`front`, `rear`).
    pub name: String,
    /// The camera, posed in the head frame (inches).
    pub camera: Camera,
}

/// A plane `normal · X = offset` with a unit normal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Plane {
    /// Unit normal.
    pub normal: Vector3<f64>,
    /// Signed distance of the plane from the origin along `normal`.
    pub offset: f64,
}

impl JigHead {
    /// The laser plane in the head frame: `z = 0`.
    pub fn laser_plane_head(&self) -> Plane {
        Plane {
            normal: Vector3::z(),
            offset: 0.0,
        }
    }

    /// The laser plane in the camera frame (OpenCV axes, inches).
    pub fn laser_plane_camera(&self) -> Plane {
        let r = self.camera.pose.rotation;
        let normal = r * Vector3::z();
        let point = self.camera.pose.to_camera(&Vector3::zeros());
        Plane {
            normal,
            offset: normal.dot(&point),
        }
    }

    /// The pixel of the laser-line point `(distance, s, 0)`; `None` behind the camera.
    pub fn pixel_of(&self, distance: f64, s: f64) -> Option<(f64, f64)> {
        self.camera.project(&Vector3::new(distance, s, 0.0))
    }

    /// The exact column `u` where the laser line on a block face at `distance` crosses image row
    /// `v` (a row coordinate, not necessarily an integer), solved to 1e-12 px.
    ///
    /// # Errors
    /// [`SimError::Geometry`] when the line does not cross the row in front of the camera.
    pub fn column_at_row(&self, distance: f64, v: f64) -> Result<f64, SimError> {
        let fail = || {
            SimError::Geometry(format!(
                "head {}: the laser line at distance {distance} in does not cross row {v}",
                self.name
            ))
        };
        let v_at = |s: f64| self.pixel_of(distance, s).map(|p| p.1);
        let mut s = 0.0;
        for _ in 0..60 {
            let f = v_at(s).ok_or_else(fail)? - v;
            if f.abs() < 1e-12 {
                return self.pixel_of(distance, s).map(|p| p.0).ok_or_else(fail);
            }
            // Central difference: the root is the fixed point; h only sets the speed.
            let h = 1e-6;
            let slope = (v_at(s + h).ok_or_else(fail)? - v_at(s - h).ok_or_else(fail)?) / (2.0 * h);
            if slope.abs() < 1e-9 || !slope.is_finite() {
                return Err(fail());
            }
            let step = (f / slope).clamp(-0.5, 0.5);
            s -= step;
        }
        Err(fail())
    }

    /// The true distance (radius from the stepper axis) of the laser-line point seen at pixel
    /// `(u, v)`: the pixel's ray intersected with the laser plane, in the head frame.
    ///
    /// # Errors
    /// [`SimError::Geometry`] when the ray is parallel to the laser plane, meets it behind the
    /// camera, or the distortion cannot be inverted at this pixel.
    pub fn distance_at_pixel(&self, u: f64, v: f64) -> Result<f64, SimError> {
        let ray = self.camera.ray_camera(u, v)?;
        let plane = self.laser_plane_camera();
        let denom = plane.normal.dot(&ray);
        if denom.abs() < 1e-12 {
            return Err(SimError::Geometry(format!(
                "pixel ({u}, {v}) looks along the laser plane"
            )));
        }
        let t = plane.offset / denom;
        if t <= 0.0 {
            return Err(SimError::Geometry(format!(
                "pixel ({u}, {v}) meets the laser plane behind the camera"
            )));
        }
        let head = self.camera.pose.to_world(&(ray * t));
        Ok(head.x.hypot(head.z))
    }
}

/// The shipped ground-truth heads, like the dissertation's robot: a front and a rear head whose
/// cameras (1024x768, about 50° horizontal field of view) sit about 2.3 in off the laser plane and
/// look at the middle of the 4.50–7.25 in jig range, with realistic Brown–Conrady distortion and a
/// principal point a few pixels off centre.
///
/// # Errors
/// Never in practice; [`SimError::Geometry`] if the built-in poses were degenerate.
pub fn seed_like_heads() -> Result<[JigHead; 2], SimError> {
    let head = |name: &str,
                eye: [f64; 3],
                target: [f64; 3],
                f: (f64, f64),
                c: (f64, f64),
                distortion: BrownConrady|
     -> Result<JigHead, SimError> {
        // Image "down" is the head's +y: the laser line runs down the image and the column
        // grows with distance, as in the dissertation's calibration curves.
        let pose = CameraPose::look_at(eye.into(), target.into(), Vector3::y())?;
        Ok(JigHead {
            name: name.to_string(),
            camera: Camera {
                intrinsics: Intrinsics {
                    fx: f.0,
                    fy: f.1,
                    cx: c.0,
                    cy: c.1,
                    distortion,
                    width: 1024,
                    height: 768,
                },
                pose,
            },
        })
    };
    Ok([
        head(
            "front",
            [2.50, 0.05, -2.20],
            [5.90, 0.0, 0.0],
            (1100.0, 1098.5),
            (517.3, 379.6),
            BrownConrady {
                k1: -0.085,
                k2: 0.021,
                p1: 0.0006,
                p2: -0.0004,
                k3: 0.0,
            },
        )?,
        head(
            "rear",
            [2.35, -0.04, -2.35],
            [5.85, 0.02, 0.0],
            (1085.0, 1086.2),
            (509.1, 388.2),
            BrownConrady {
                k1: -0.072,
                k2: 0.015,
                p1: -0.0003,
                p2: 0.0005,
                k3: 0.0,
            },
        )?,
    ])
}

/// A jig image set for one head: the block at each true distance, the caliper's recorded
/// distance (true + Gaussian reading error), and the stripe image rendered from the head's
/// geometry (the laser line's exact column on every row) with [`render_stripe`].
#[derive(Debug, Clone, PartialEq)]
pub struct JigSet {
    /// The head.
    pub head: JigHead,
    /// True block distances (inches), one per image, in image order (repeats allowed).
    pub distances: Vec<f64>,
    /// Standard deviation of the caliper reading (inches).
    pub caliper_sd: f64,
    /// Caliper readings are rounded to this resolution (inches; 0 keeps them unrounded).
    pub caliper_resolution: f64,
    /// How every image looks.
    pub style: StripeStyle,
    /// Images (indices) that carry the style's reflection; the others have none.
    pub reflection_images: Vec<usize>,
    /// Seed of every random stream (noise per image, caliper readings).
    pub seed: u64,
}

/// One rendered jig image with its truth.
#[derive(Debug, Clone, PartialEq)]
pub struct JigImage {
    /// Index in the set.
    pub index: usize,
    /// True block distance (inches).
    pub true_distance: f64,
    /// The laser line's exact column on each row (`None` outside the image).
    pub centres: Vec<Option<f64>>,
    /// The image.
    pub raster: RgbRaster,
}

impl JigSet {
    /// The caliper's recorded distances (inches), one per image: the true distance plus a
    /// seeded Gaussian reading error, rounded to the caliper's resolution. Repeats (images at
    /// the same true distance) share one reading: the block was not moved between them.
    pub fn recorded_distances(&self) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ 0xCA11_BE25);
        let mut readings: Vec<(f64, f64)> = Vec::new();
        self.distances
            .iter()
            .map(|&d| {
                if let Some(&(_, r)) = readings.iter().find(|(t, _)| *t == d) {
                    return r;
                }
                let z: f64 = rng.sample(StandardNormal);
                let reading = d + self.caliper_sd * z;
                let reading = if self.caliper_resolution > 0.0 {
                    (reading / self.caliper_resolution).round() * self.caliper_resolution
                } else {
                    reading
                };
                readings.push((d, reading));
                reading
            })
            .collect()
    }

    /// The laser line's exact column on every row of the image for a block at `distance`.
    ///
    /// # Errors
    /// [`SimError::Geometry`] when the line crosses no row of the image.
    pub fn centres(&self, distance: f64) -> Result<Vec<Option<f64>>, SimError> {
        let k = &self.head.camera.intrinsics;
        let width = f64::from(k.width);
        let centres: Vec<Option<f64>> = (0..k.height)
            .map(|v| {
                self.head
                    .column_at_row(distance, f64::from(v))
                    .ok()
                    .filter(|u| (-10.0..width + 10.0).contains(u))
            })
            .collect();
        if centres.iter().all(Option::is_none) {
            return Err(SimError::Geometry(format!(
                "head {}: the laser line at {distance} in is outside the image",
                self.head.name
            )));
        }
        Ok(centres)
    }

    /// Renders image `index`.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] for an index past the set; the renderer's errors.
    pub fn render(&self, index: usize) -> Result<JigImage, SimError> {
        let &true_distance = self.distances.get(index).ok_or_else(|| {
            SimError::InvalidParameter(format!(
                "image {index} of a set of {}",
                self.distances.len()
            ))
        })?;
        let centres = self.centres(true_distance)?;
        let mut style = self.style.clone();
        if !self.reflection_images.contains(&index) {
            style.reflection = None;
        }
        let k = &self.head.camera.intrinsics;
        let seed = self
            .seed
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .wrapping_add(index as u64);
        let raster = render_stripe(k.width as usize, k.height as usize, &centres, &style, seed)?;
        Ok(JigImage {
            index,
            true_distance,
            centres,
            raster,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_and_distance_are_inverse_on_every_row() {
        for head in seed_like_heads().unwrap() {
            for &d in &[4.5, 5.9, 7.25] {
                for &v in &[10.0, 384.0, 760.0] {
                    let u = head.column_at_row(d, v).unwrap();
                    assert!(
                        (0.0..1024.0).contains(&u),
                        "{} d {d} v {v}: u {u}",
                        head.name
                    );
                    let back = head.distance_at_pixel(u, v).unwrap();
                    assert!((back - d).abs() < 1e-9, "{}: {back} vs {d}", head.name);
                }
            }
        }
    }

    #[test]
    fn column_grows_with_distance_and_spans_most_of_the_image() {
        for head in seed_like_heads().unwrap() {
            let near = head.column_at_row(4.5, 384.0).unwrap();
            let far = head.column_at_row(7.25, 384.0).unwrap();
            assert!(near < far, "{}: {near} {far}", head.name);
            assert!(far - near > 400.0, "{}: span {}", head.name, far - near);
        }
    }

    #[test]
    fn jig_set_renders_the_geometry_and_records_noisy_distances() {
        let [front, _] = seed_like_heads().unwrap();
        let set = JigSet {
            head: front.clone(),
            distances: vec![4.5, 5.0, 5.0, 7.25],
            caliper_sd: 3e-4,
            caliper_resolution: 1e-4,
            style: StripeStyle::default(),
            reflection_images: vec![],
            seed: 11,
        };
        let rec = set.recorded_distances();
        assert_eq!(rec, set.recorded_distances(), "seeded");
        for (r, d) in rec.iter().zip(&set.distances) {
            assert!((r - d).abs() < 2e-3);
            assert!(((r * 1e4).round() - r * 1e4).abs() < 1e-6);
        }
        assert!(rec.iter().zip(&set.distances).any(|(r, d)| r != d));
        assert_eq!(rec[1], rec[2], "a repeat shares its reading");
        let img = set.render(3).unwrap();
        let u = img.centres[384].unwrap();
        assert_eq!(u, front.column_at_row(7.25, 384.0).unwrap());
        let row = img.raster.channel_row(0, 384);
        let brightest = (0..row.len())
            .max_by(|&a, &b| row[a].total_cmp(&row[b]))
            .unwrap();
        assert!((brightest as f64 - u).abs() <= 1.0);
        assert!(set.render(4).is_err());
    }

    #[test]
    fn laser_plane_in_the_camera_frame_holds_the_line() {
        let [front, _] = seed_like_heads().unwrap();
        let plane = front.laser_plane_camera();
        let p = front.camera.pose.to_camera(&Vector3::new(6.0, 0.7, 0.0));
        assert!((plane.normal.dot(&p) - plane.offset).abs() < 1e-12);
    }
}
