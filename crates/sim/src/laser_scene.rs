//! A red line laser across a printed chessboard on white paper, with its laser-off twin: the
//! scene where the paper's own red outshines the laser on the black squares.
//!
//! An independent generator for testing channel combinations and background subtraction: it
//! shares no code with the stripe renderer ([`crate::stripes`]) and its beam is not the
//! Gaussian the peak detectors model. Everything is rendered in linear DN of `full_scale`:
//!
//! - **Scene**: paper of reflectance `paper` (per red, green, blue) with a chessboard of
//!   `ink` squares printed on it, rotated by `board_angle_deg` about the image centre, lit by
//!   an ambient light of colour `illuminant` and level `ambient_dn` (a white of reflectance 1
//!   reads `ambient_dn * illuminant`), with a radial fall-off of `vignetting` at the corners.
//!   Each pixel averages 4 x 4 sub-samples, so square edges are anti-aliased.
//! - **Laser**: a sheet seen as a nearly vertical line `u = x0 + slope t + curvature t^2`,
//!   `t = row - height / 2` (the truth: the centre of the beam in each row). Across the line the
//!   beam is a super-Lorentzian `1 / (1 + (d / half_width)^4)` (flat-topped, heavy-tailed),
//!   integrated over each pixel by 8 sub-samples along the row. Its power varies along the line
//!   by `1 - brightness_variation * (1 + sin(2 pi row / 97)) / 2`. The light returned is the
//!   power times the surface's reflectance relative to the paper's, in red, so the line is
//!   `ink[0] / paper[0]` as bright on a black square; a colour camera's filters see it as
//!   `laser_colour` (red 1, a little green and blue). `laser_peak_dn` is the beam's peak on
//!   paper, in red, before clipping.
//! - **Camera**: Gaussian noise of variance `read_noise_dn^2 + signal / electrons_per_dn` per
//!   sample (read plus shot noise), then clipping to `[0, full_scale]`.
//! - **Twin**: the same scene without the laser, its ambient level scaled by
//!   `1 + ambient_flicker` (the light drifts between the two exposures), with its own noise.
//!
//! ```
//! use laserprof_sim::laser_scene::{LaserScene, render_laser_scene};
//! let scene = LaserScene { width: 160, height: 40, x0: 80.0, ..LaserScene::default() };
//! let rendered = render_laser_scene(&scene, 3).unwrap();
//! let row = 20;
//! let centre = rendered.centres[row].round() as usize;
//! // The laser adds red light at its centre; the twin has none.
//! let lit = rendered.laser.pixel(centre, row).unwrap()[0];
//! let dark = rendered.laser_off.pixel(centre, row).unwrap()[0];
//! assert!(lit > dark + 20.0, "{lit} vs {dark}");
//! ```

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::SimError;
use crate::stripes::RgbRaster;

/// Sub-samples per pixel side of the scene (the board's anti-aliasing).
const SCENE_SUBSAMPLES: usize = 4;
/// Sub-samples per pixel along the row of the laser beam (pixel integration).
const BEAM_SUBSAMPLES: usize = 8;
/// The beam is rendered within this many half-widths of its centre (beyond, below 1e-6).
const BEAM_REACH: f64 = 32.0;
/// Rows per cycle of the laser's power variation.
const POWER_PERIOD_ROWS: f64 = 97.0;

/// The look of a [`render_laser_scene`] scene; see the module documentation.
#[derive(Debug, Clone, PartialEq)]
pub struct LaserScene {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Full scale of the samples (DN).
    pub full_scale: f64,
    /// Side of a board square (px).
    pub square_px: f64,
    /// Rotation of the board about the image centre (degrees).
    pub board_angle_deg: f64,
    /// Reflectance of the paper in red, green, blue (0..=1).
    pub paper: [f64; 3],
    /// Reflectance of the printed squares in red, green, blue (0..=1).
    pub ink: [f64; 3],
    /// Ambient light on a white of reflectance 1 at the image centre (DN).
    pub ambient_dn: f64,
    /// Colour of the ambient light, per red, green, blue (relative, 0..=1).
    pub illuminant: [f64; 3],
    /// Fractional fall-off of the ambient light at the image corners (0..1).
    pub vignetting: f64,
    /// The laser line's centre at the middle row (px).
    pub x0: f64,
    /// Its slope (px per row).
    pub slope: f64,
    /// Its curvature (px per row squared).
    pub curvature: f64,
    /// The beam's peak on paper, in red, before clipping (DN).
    pub laser_peak_dn: f64,
    /// Half width of the beam at half maximum (px).
    pub half_width_px: f64,
    /// How the colour filters see the laser: red, green, blue responses.
    pub laser_colour: [f64; 3],
    /// Relative variation of the laser power along the line (0..1).
    pub brightness_variation: f64,
    /// Read noise (DN, standard deviation).
    pub read_noise_dn: f64,
    /// Photo-electrons per DN (shot noise; 0 = none).
    pub electrons_per_dn: f64,
    /// The twin's ambient level relative to the laser image's, minus 1.
    pub ambient_flicker: f64,
}

impl Default for LaserScene {
    /// A 640 x 480 8-bit view of a board of 44 px squares under warm light: paper reads about
    /// (170, 163, 133) DN, ink (17, 16, 14); the laser peaks at 350 DN on paper (clipped at
    /// 255) and at a tenth of that on ink.
    fn default() -> Self {
        Self {
            width: 640,
            height: 480,
            full_scale: 255.0,
            square_px: 44.0,
            board_angle_deg: 6.0,
            paper: [0.85, 0.84, 0.80],
            ink: [0.085, 0.085, 0.09],
            ambient_dn: 200.0,
            illuminant: [1.0, 0.97, 0.83],
            vignetting: 0.15,
            x0: 331.4,
            slope: 0.08,
            curvature: 2e-4,
            laser_peak_dn: 350.0,
            half_width_px: 2.0,
            laser_colour: [1.0, 0.08, 0.04],
            brightness_variation: 0.25,
            read_noise_dn: 1.5,
            electrons_per_dn: 40.0,
            ambient_flicker: 0.01,
        }
    }
}

/// A rendered scene: the laser image, its laser-off twin and the truth.
#[derive(Debug, Clone)]
pub struct RenderedScene {
    /// The scene with the laser.
    pub laser: RgbRaster,
    /// The same scene without it.
    pub laser_off: RgbRaster,
    /// The beam's centre in each row (px).
    pub centres: Vec<f64>,
    /// Whether the beam's centre lies on a printed (black) square, per row.
    pub on_ink: Vec<bool>,
}

fn check(name: &str, value: f64, low: f64, high: f64) -> Result<(), SimError> {
    if value.is_finite() && (low..=high).contains(&value) {
        Ok(())
    } else {
        Err(SimError::InvalidParameter(format!(
            "laser scene {name} = {value}: expected {low}..={high}"
        )))
    }
}

impl LaserScene {
    fn validate(&self) -> Result<(), SimError> {
        check("full_scale", self.full_scale, 1e-9, 1e12)?;
        check("square_px", self.square_px, 1.0, 1e6)?;
        check("board_angle_deg", self.board_angle_deg, -360.0, 360.0)?;
        for k in 0..3 {
            check("paper", self.paper[k], 1e-3, 1.0)?;
            check("ink", self.ink[k], 0.0, 1.0)?;
            check("illuminant", self.illuminant[k], 0.0, 1.0)?;
            check("laser_colour", self.laser_colour[k], 0.0, 1.0)?;
        }
        check("ambient_dn", self.ambient_dn, 0.0, 1e12)?;
        check("vignetting", self.vignetting, 0.0, 0.99)?;
        check("x0", self.x0, -1e6, 1e6)?;
        check("slope", self.slope, -10.0, 10.0)?;
        check("curvature", self.curvature, -1.0, 1.0)?;
        check("laser_peak_dn", self.laser_peak_dn, 0.0, 1e12)?;
        check("half_width_px", self.half_width_px, 0.1, 1e3)?;
        check("brightness_variation", self.brightness_variation, 0.0, 0.99)?;
        check("read_noise_dn", self.read_noise_dn, 0.0, 1e6)?;
        check("electrons_per_dn", self.electrons_per_dn, 0.0, 1e12)?;
        check("ambient_flicker", self.ambient_flicker, -0.5, 0.5)
    }

    /// The beam's centre in row `v`.
    fn centre(&self, v: usize) -> f64 {
        let t = v as f64 - (self.height / 2) as f64;
        self.x0 + self.slope * t + self.curvature * t * t
    }

    /// Whether the point `(u, v)` lies on a printed square.
    fn is_ink(&self, u: f64, v: f64) -> bool {
        let (cu, cv) = (self.width as f64 / 2.0, self.height as f64 / 2.0);
        let (sin, cos) = self.board_angle_deg.to_radians().sin_cos();
        let (du, dv) = (u - cu, v - cv);
        let a = (cos * du + sin * dv) / self.square_px;
        let b = (-sin * du + cos * dv) / self.square_px;
        (a.floor() + b.floor()).rem_euclid(2.0) == 0.0
    }

    /// The mean reflectance of pixel `(u, v)` per channel (paper and ink by area).
    fn reflectance(&self, u: usize, v: usize) -> [f64; 3] {
        let n = SCENE_SUBSAMPLES as f64;
        let mut ink = 0.0;
        for i in 0..SCENE_SUBSAMPLES {
            for j in 0..SCENE_SUBSAMPLES {
                let su = u as f64 - 0.5 + (i as f64 + 0.5) / n;
                let sv = v as f64 - 0.5 + (j as f64 + 0.5) / n;
                if self.is_ink(su, sv) {
                    ink += 1.0;
                }
            }
        }
        let ink = ink / (n * n);
        [0, 1, 2].map(|k| ink * self.ink[k] + (1.0 - ink) * self.paper[k])
    }

    /// The ambient level at `(u, v)`: `ambient_dn` with the radial fall-off.
    fn ambient(&self, u: usize, v: usize) -> f64 {
        let (cu, cv) = (self.width as f64 / 2.0, self.height as f64 / 2.0);
        let r2 = ((u as f64 - cu).powi(2) + (v as f64 - cv).powi(2)) / (cu * cu + cv * cv);
        self.ambient_dn * (1.0 - self.vignetting * r2)
    }

    /// The laser light in row `v` at pixel `u` (red DN on paper before the colour filters),
    /// the beam integrated over the pixel and scaled by the surface under each sub-sample.
    fn laser(&self, u: usize, v: usize, centre: f64, power: f64) -> f64 {
        let n = BEAM_SUBSAMPLES as f64;
        let mut sum = 0.0;
        for i in 0..BEAM_SUBSAMPLES {
            let su = u as f64 - 0.5 + (i as f64 + 0.5) / n;
            let d = (su - centre) / self.half_width_px;
            let surface = if self.is_ink(su, v as f64) {
                self.ink[0] / self.paper[0]
            } else {
                1.0
            };
            sum += surface / (1.0 + d.powi(4));
        }
        power * self.laser_peak_dn * sum / n
    }

    fn noisy(&self, signal: f64, rng: &mut ChaCha8Rng) -> f64 {
        let shot = if self.electrons_per_dn > 0.0 {
            signal.max(0.0) / self.electrons_per_dn
        } else {
            0.0
        };
        let sd = (self.read_noise_dn.powi(2) + shot).sqrt();
        let z: f64 = StandardNormal.sample(rng);
        (signal + sd * z).clamp(0.0, self.full_scale)
    }
}

/// Renders `scene` and its laser-off twin; the noise depends only on `seed`.
///
/// # Errors
/// [`SimError::InvalidParameter`] when a field is outside its range (each named with it) or the
/// image size is 0 or too large.
pub fn render_laser_scene(scene: &LaserScene, seed: u64) -> Result<RenderedScene, SimError> {
    scene.validate()?;
    let (w, h) = (scene.width, scene.height);
    let mut laser = RgbRaster::filled(w, h, scene.full_scale, 0.0)?;
    let mut laser_off = RgbRaster::filled(w, h, scene.full_scale, 0.0)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut twin_rng = ChaCha8Rng::seed_from_u64(seed ^ 0x9e37_79b9_7f4a_7c15);
    let reach = BEAM_REACH * scene.half_width_px;
    let centres: Vec<f64> = (0..h).map(|v| scene.centre(v)).collect();
    let on_ink = centres
        .iter()
        .enumerate()
        .map(|(v, &c)| scene.is_ink(c, v as f64))
        .collect();
    let (lit, dark) = (laser.as_mut_slice(), laser_off.as_mut_slice());
    for (v, &centre) in centres.iter().enumerate() {
        let phase = 2.0 * std::f64::consts::PI * v as f64 / POWER_PERIOD_ROWS;
        let power = 1.0 - scene.brightness_variation * (1.0 + phase.sin()) / 2.0;
        for u in 0..w {
            let reflectance = scene.reflectance(u, v);
            let ambient = scene.ambient(u, v);
            let beam = if (u as f64 - centre).abs() <= reach {
                scene.laser(u, v, centre, power)
            } else {
                0.0
            };
            let pixel = (v * w + u) * 3;
            for (k, &reflect) in reflectance.iter().enumerate() {
                let scene_light = ambient * scene.illuminant[k] * reflect;
                lit[pixel + k] = scene.noisy(scene_light + beam * scene.laser_colour[k], &mut rng);
                dark[pixel + k] =
                    scene.noisy(scene_light * (1.0 + scene.ambient_flicker), &mut twin_rng);
            }
        }
    }
    Ok(RenderedScene {
        laser,
        laser_off,
        centres,
        on_ink,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_outshines_the_laser_on_ink_in_red() {
        let scene = LaserScene::default();
        let out = render_laser_scene(&scene, 1).unwrap();
        let rows_on_ink = out.on_ink.iter().filter(|&&b| b).count();
        // The line crosses squares of both colours.
        assert!((150..=330).contains(&rows_on_ink), "{rows_on_ink}");
        let v = out.on_ink.iter().position(|&b| b).unwrap();
        let c = out.centres[v].round() as usize;
        let red_on_line = out.laser.pixel(c, v).unwrap()[0];
        let brightest_red = out.laser.channel_row(0, v).into_iter().fold(0.0, f64::max);
        assert!(
            red_on_line < 0.5 * brightest_red,
            "{red_on_line} {brightest_red}"
        );
        // The laser on ink is still well above the ink itself.
        let ink_red = out.laser_off.pixel(c, v).unwrap()[0];
        assert!(red_on_line > ink_red + 15.0, "{red_on_line} {ink_red}");
    }

    #[test]
    fn the_twin_differs_only_by_the_laser_flicker_and_noise() {
        let scene = LaserScene {
            read_noise_dn: 0.0,
            electrons_per_dn: 0.0,
            ambient_flicker: 0.0,
            width: 120,
            height: 30,
            x0: 60.0,
            ..LaserScene::default()
        };
        let out = render_laser_scene(&scene, 2).unwrap();
        // 55 px from the line, only the beam's far tail (below 1e-3 DN) is left.
        let (far, twin) = (
            out.laser.pixel(5, 10).unwrap(),
            out.laser_off.pixel(5, 10).unwrap(),
        );
        assert!(
            (0..3).all(|k| (far[k] - twin[k]).abs() < 1e-3),
            "{far:?} {twin:?}"
        );
        let centre = out.laser.pixel(60, 15).unwrap();
        assert!(centre[0] > out.laser_off.pixel(60, 15).unwrap()[0]);
    }

    #[test]
    fn bad_parameters_are_named() {
        let err = render_laser_scene(
            &LaserScene {
                half_width_px: 0.0,
                ..LaserScene::default()
            },
            1,
        )
        .unwrap_err();
        assert!(err.to_string().contains("half_width_px = 0"), "{err}");
        let err = render_laser_scene(
            &LaserScene {
                width: 0,
                ..LaserScene::default()
            },
            1,
        )
        .unwrap_err();
        assert!(err.to_string().contains("image size"), "{err}");
    }
}
