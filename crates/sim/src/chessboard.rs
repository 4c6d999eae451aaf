//! Chessboard images through a known camera, optionally with the laser line on the board.
//!
//! The board frame: x along the board's `cols` inner corners, y along its `rows`, z into the
//! board (away from a camera that sees its printed face), origin at the first inner corner.
//! Inner corner `(i, j)` is at `(i * square, j * square, 0)`; the square whose outer corner
//! touches corner `(0, 0)` is dark. A view's [`CameraPose`] maps board points into the camera
//! frame. Images are rendered by inverse mapping: every pixel corner is back-projected through
//! the distorted camera onto the board plane, pixels that straddle an edge are supersampled
//! (bilinear board coordinates inside the pixel, an error far below 1e-4 px), then blurred
//! (Gaussian), vignetted, given Gaussian noise and quantised. The laser adds to the red channel
//! a Gaussian of the 3-D distance from the laser plane, times the board's reflectance.

use image::{DynamicImage, ImageBuffer, Luma, Rgb};
use nalgebra::{Rotation3, Unit, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::SimError;
use crate::camera::{BrownConrady, Camera, CameraPose, Intrinsics};
/// How [`render_set`] encodes its images.
pub use crate::encode::ViewEncoding;
use crate::encode::encode_view;

/// A printed chessboard.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Board {
    /// Inner corners along x.
    pub cols: usize,
    /// Inner corners along y.
    pub rows: usize,
    /// Side of a square, in world units (the unit of the camera poses).
    pub square: f64,
    /// Width of the white border around the squares, in world units.
    pub margin: f64,
}

impl Board {
    /// The inner corners in the board frame, row-major (x fastest).
    pub fn corners(&self) -> Vec<Vector3<f64>> {
        (0..self.rows)
            .flat_map(|j| {
                (0..self.cols)
                    .map(move |i| Vector3::new(i as f64 * self.square, j as f64 * self.square, 0.0))
            })
            .collect()
    }

    /// The board's outline (outer edge of the white border), four corners in the board frame.
    pub fn outline(&self) -> [Vector3<f64>; 4] {
        let lo = -self.square - self.margin;
        let (hx, hy) = (
            self.cols as f64 * self.square + self.margin,
            self.rows as f64 * self.square + self.margin,
        );
        [
            Vector3::new(lo, lo, 0.0),
            Vector3::new(hx, lo, 0.0),
            Vector3::new(hx, hy, 0.0),
            Vector3::new(lo, hy, 0.0),
        ]
    }

    /// The board centre in the board frame.
    pub fn centre(&self) -> Vector3<f64> {
        Vector3::new(
            (self.cols as f64 - 1.0) * self.square / 2.0,
            (self.rows as f64 - 1.0) * self.square / 2.0,
            0.0,
        )
    }

    /// Reflectance at board point `(x, y)`: `dark`/`light` on the squares, `light` on the
    /// border, `None` off the board.
    pub(crate) fn reflectance(&self, x: f64, y: f64, look: &Look) -> Option<f64> {
        let s = self.square;
        let (lo, hx, hy) = (
            -s - self.margin,
            self.cols as f64 * s + self.margin,
            self.rows as f64 * s + self.margin,
        );
        if x < lo || y < lo || x > hx || y > hy {
            return None;
        }
        let (a, b) = ((x / s).floor(), (y / s).floor());
        let on_squares = a >= -1.0 && b >= -1.0 && a < self.cols as f64 && b < self.rows as f64;
        if on_squares && (a + b).rem_euclid(2.0) == 0.0 {
            Some(look.dark)
        } else {
            Some(look.light)
        }
    }
}

/// A laser plane in the camera frame: points `X` with `normal . X = distance`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LaserSheet {
    /// Unit normal of the plane in the camera frame.
    pub normal: Vector3<f64>,
    /// Signed distance of the plane from the camera centre, world units.
    pub distance: f64,
    /// Gaussian 1-sigma half-thickness of the sheet, world units.
    pub sigma: f64,
    /// Peak brightness added to the red channel on a white surface (0..1 of full scale).
    pub peak: f64,
}

/// How the images look: reflectances, optics and sensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Look {
    /// Reflectance of the dark squares (0..1 of full scale).
    pub dark: f64,
    /// Reflectance of the light squares and border.
    pub light: f64,
    /// Level of the background off the board.
    pub background: f64,
    /// Gaussian blur sigma in pixels (optics); 0 for none.
    pub blur_px: f64,
    /// Gaussian noise sigma in output counts (for example 2.0 of 255).
    pub noise_counts: f64,
    /// Fractional brightness loss at the image corners (cos^4-like falloff approximated by
    /// `1 - vignetting * (r / r_corner)^2`).
    pub vignetting: f64,
    /// 8 or 16 bits per sample.
    pub bit_depth: u8,
    /// Supersampling per axis for pixels that straddle an edge.
    pub supersample: usize,
}

impl Default for Look {
    fn default() -> Self {
        Self {
            dark: 0.12,
            light: 0.85,
            background: 0.35,
            blur_px: 0.8,
            noise_counts: 2.0,
            vignetting: 0.2,
            bit_depth: 8,
            supersample: 16,
        }
    }
}

/// One rendered view and its truth.
#[derive(Debug, Clone)]
pub struct ChessboardView {
    /// The image: grey (`Luma`) without a laser, RGB with one (laser in red).
    pub image: DynamicImage,
    /// The true pixel of every inner corner, row-major in the board frame.
    pub corners: Vec<[f64; 2]>,
    /// Board -> camera.
    pub pose: CameraPose,
}

fn ray_board_hit(
    camera: &Camera,
    u: f64,
    v: f64,
) -> Result<Option<(f64, f64, Vector3<f64>)>, SimError> {
    let ray = camera.ray_camera(u, v)?;
    let pose = &camera.pose;
    let n = pose.rotation * Vector3::z();
    let denom = n.dot(&ray);
    if denom.abs() < 1e-12 {
        return Ok(None);
    }
    let s = n.dot(&pose.translation) / denom;
    if s <= 0.0 {
        return Ok(None);
    }
    let p = ray * s;
    let b = pose.to_world(&p);
    Ok(Some((b.x, b.y, p)))
}

/// The simulator's standard test rig: a VGA camera (640x480, fx 620, fy 615, moderate barrel
/// distortion) as a reference for tests, benchmarks and `laserprof-sim chessboard --camera test`.
pub fn vga_test_camera() -> Intrinsics {
    Intrinsics {
        fx: 620.0,
        fy: 615.0,
        cx: 325.5,
        cy: 236.0,
        distortion: BrownConrady {
            k1: -0.18,
            k2: 0.06,
            p1: 0.0008,
            p2: -0.0006,
            k3: 0.0,
        },
        width: 640,
        height: 480,
    }
}

/// The test rig's board: 9x6 inner corners, 20 mm squares, a 12 mm white margin.
pub fn test_board_9x6() -> Board {
    Board {
        cols: 9,
        rows: 6,
        square: 20.0,
        margin: 12.0,
    }
}

/// The test rig's poses: the board 330-480 mm from the camera, tilted up to 40 deg.
pub fn vga_test_poses() -> PoseRange {
    PoseRange {
        depth: (330.0, 480.0),
        max_tilt_deg: 40.0,
        max_roll_deg: 25.0,
        border_px: 8.0,
    }
}

/// Renders a view of `board` through `camera` (whose pose is board -> camera).
///
/// # Errors
/// [`SimError::InvalidParameter`] for a bit depth other than 8 or 16 or a zero supersampling;
/// [`SimError::Geometry`] when the distortion cannot be inverted over the image.
pub fn render_view(
    camera: &Camera,
    board: &Board,
    laser: Option<&LaserSheet>,
    look: &Look,
    rng: &mut ChaCha8Rng,
) -> Result<ChessboardView, SimError> {
    if look.bit_depth != 8 && look.bit_depth != 16 {
        return Err(SimError::InvalidParameter(format!(
            "bit depth must be 8 or 16, got {}",
            look.bit_depth
        )));
    }
    if look.supersample == 0 {
        return Err(SimError::InvalidParameter(
            "supersample must be at least 1".into(),
        ));
    }
    let k: &Intrinsics = &camera.intrinsics;
    let (w, h) = (k.width as usize, k.height as usize);
    // Board coordinates at the pixel corners (u - 0.5, v - 0.5).
    let mut lattice = Vec::with_capacity((w + 1) * (h + 1));
    for j in 0..=h {
        for i in 0..=w {
            lattice.push(ray_board_hit(camera, i as f64 - 0.5, j as f64 - 0.5)?);
        }
    }
    let mut grey = vec![0f32; w * h];
    let mut red = vec![0f32; if laser.is_some() { w * h } else { 0 }];
    let n = look.supersample;
    for y in 0..h {
        for x in 0..w {
            let c = [
                lattice[y * (w + 1) + x],
                lattice[y * (w + 1) + x + 1],
                lattice[(y + 1) * (w + 1) + x],
                lattice[(y + 1) * (w + 1) + x + 1],
            ];
            let level = match c {
                [Some(a), Some(b), Some(cc), Some(d)] => {
                    let r: Vec<Option<f64>> = [a, b, cc, d]
                        .iter()
                        .map(|p| board.reflectance(p.0, p.1, look))
                        .collect();
                    let cells: Vec<(i64, i64)> = [a, b, cc, d]
                        .iter()
                        .map(|p| {
                            (
                                (p.0 / board.square).floor() as i64,
                                (p.1 / board.square).floor() as i64,
                            )
                        })
                        .collect();
                    let uniform =
                        r.iter().all(|v| *v == r[0]) && cells.iter().all(|v| *v == cells[0]);
                    if uniform {
                        r[0].unwrap_or(look.background)
                    } else {
                        let mut sum = 0.0;
                        for sj in 0..n {
                            let fy = (sj as f64 + 0.5) / n as f64;
                            for si in 0..n {
                                let fx = (si as f64 + 0.5) / n as f64;
                                let bx = (a.0 * (1.0 - fx) + b.0 * fx) * (1.0 - fy)
                                    + (cc.0 * (1.0 - fx) + d.0 * fx) * fy;
                                let by = (a.1 * (1.0 - fx) + b.1 * fx) * (1.0 - fy)
                                    + (cc.1 * (1.0 - fx) + d.1 * fx) * fy;
                                sum += board.reflectance(bx, by, look).unwrap_or(look.background);
                            }
                        }
                        sum / (n * n) as f64
                    }
                }
                _ => look.background,
            };
            grey[y * w + x] = level as f32;
            if let Some(sheet) = laser {
                // The laser is smooth on the pixel scale: sample it at the pixel centre.
                if let Some((bx, by, p)) = ray_board_hit(camera, x as f64, y as f64)?
                    && let Some(refl) = board.reflectance(bx, by, look)
                {
                    let dist = sheet.normal.dot(&p) - sheet.distance;
                    let g = (-0.5 * (dist / sheet.sigma).powi(2)).exp();
                    red[y * w + x] = (sheet.peak * refl * g) as f32;
                }
            }
        }
    }
    let finish = |plane: Vec<f32>, rng: &mut ChaCha8Rng| -> Result<Vec<f64>, SimError> {
        let buf: ImageBuffer<Luma<f32>, Vec<f32>> =
            ImageBuffer::from_raw(w as u32, h as u32, plane)
                .ok_or_else(|| SimError::Geometry("image buffer size".into()))?;
        let blurred = if look.blur_px > 0.0 {
            image::imageops::blur(&buf, look.blur_px as f32)
        } else {
            buf
        };
        let full = if look.bit_depth == 8 { 255.0 } else { 65535.0 };
        let noise = Normal::new(0.0, look.noise_counts.max(0.0))
            .map_err(|e| SimError::InvalidParameter(format!("noise: {e}")))?;
        let (cxi, cyi) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
        let r_corner2 = cxi * cxi + cyi * cyi;
        Ok(blurred
            .enumerate_pixels()
            .map(|(x, y, p)| {
                let (dx, dy) = (x as f64 - cxi, y as f64 - cyi);
                let vig = 1.0 - look.vignetting * (dx * dx + dy * dy) / r_corner2;
                let val = f64::from(p.0[0]) * vig * full + noise.sample(rng);
                val.round().clamp(0.0, full)
            })
            .collect())
    };
    let grey = finish(grey, rng)?;
    let image = if laser.is_some() {
        let red_extra = finish(red, rng)?;
        let full = if look.bit_depth == 8 { 255.0 } else { 65535.0 };
        let rgb = |i: usize| [(grey[i] + red_extra[i]).min(full), grey[i], grey[i]];
        if look.bit_depth == 8 {
            let data: Vec<u8> = (0..w * h).flat_map(|i| rgb(i).map(|v| v as u8)).collect();
            DynamicImage::ImageRgb8(
                ImageBuffer::<Rgb<u8>, _>::from_raw(w as u32, h as u32, data)
                    .ok_or_else(|| SimError::Geometry("image buffer size".into()))?,
            )
        } else {
            let data: Vec<u16> = (0..w * h).flat_map(|i| rgb(i).map(|v| v as u16)).collect();
            DynamicImage::ImageRgb16(
                ImageBuffer::<Rgb<u16>, _>::from_raw(w as u32, h as u32, data)
                    .ok_or_else(|| SimError::Geometry("image buffer size".into()))?,
            )
        }
    } else if look.bit_depth == 8 {
        DynamicImage::ImageLuma8(
            ImageBuffer::from_raw(w as u32, h as u32, grey.iter().map(|v| *v as u8).collect())
                .ok_or_else(|| SimError::Geometry("image buffer size".into()))?,
        )
    } else {
        DynamicImage::ImageLuma16(
            ImageBuffer::from_raw(w as u32, h as u32, grey.iter().map(|v| *v as u16).collect())
                .ok_or_else(|| SimError::Geometry("image buffer size".into()))?,
        )
    };
    let corners = board
        .corners()
        .iter()
        .map(|p| {
            camera
                .project(p)
                .map(|(u, v)| [u, v])
                .ok_or_else(|| SimError::Geometry("a corner is behind the camera".into()))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(ChessboardView {
        image,
        corners,
        pose: camera.pose,
    })
}

/// Where the boards are placed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseRange {
    /// Nearest and farthest distance of the board centre from the camera (world units).
    pub depth: (f64, f64),
    /// Largest tilt of the board away from fronto-parallel, degrees (the smallest is a third
    /// of it, so that every view carries perspective).
    pub max_tilt_deg: f64,
    /// Largest rotation of the board about its normal, degrees.
    pub max_roll_deg: f64,
    /// Smallest distance, in pixels, of the board's outline from the image border.
    pub border_px: f64,
}

/// Random board poses (board -> camera) with the whole board outline inside the image.
///
/// With `laser`, each board is centred on a point of the laser plane so the line crosses it.
///
/// # Errors
/// [`SimError::Geometry`] when no valid pose is found in 2000 attempts for a view (the board
/// cannot fit the image at these depths).
pub fn random_poses(
    intrinsics: &Intrinsics,
    board: &Board,
    range: &PoseRange,
    laser: Option<&LaserSheet>,
    count: usize,
    rng: &mut ChaCha8Rng,
) -> Result<Vec<CameraPose>, SimError> {
    let ok = |x: f64| x.is_finite();
    if !(ok(range.depth.0)
        && ok(range.depth.1)
        && range.depth.0 > 0.0
        && range.depth.0 < range.depth.1)
    {
        return Err(SimError::InvalidParameter(format!(
            "depth range {:?}: expected 0 < near < far",
            range.depth
        )));
    }
    if !(ok(range.max_tilt_deg) && range.max_tilt_deg > 0.0 && range.max_tilt_deg < 80.0) {
        return Err(SimError::InvalidParameter(format!(
            "max tilt {} deg: expected 0 < tilt < 80 (a board needs some tilt)",
            range.max_tilt_deg
        )));
    }
    let roll_ok = ok(range.max_roll_deg) && range.max_roll_deg >= 0.0;
    if !roll_ok || !ok(range.border_px) {
        return Err(SimError::InvalidParameter(format!(
            "max roll {} deg, border {} px: expected finite, roll >= 0",
            range.max_roll_deg, range.border_px
        )));
    }
    let mut poses = Vec::with_capacity(count);
    let probe = Camera {
        intrinsics: *intrinsics,
        pose: CameraPose {
            rotation: nalgebra::Matrix3::identity(),
            translation: Vector3::zeros(),
        },
    };
    let (w, h) = (f64::from(intrinsics.width), f64::from(intrinsics.height));
    for view in 0..count {
        let mut found = None;
        for _ in 0..2000 {
            let u0 = rng.random_range(0.3 * w..0.7 * w);
            let v0 = rng.random_range(0.3 * h..0.7 * h);
            let ray = probe.ray_camera(u0, v0)?;
            let centre = match laser {
                Some(sheet) => {
                    let d = sheet.normal.dot(&ray);
                    if d.abs() < 1e-9 {
                        continue;
                    }
                    let s = sheet.distance / d;
                    if !(range.depth.0..=range.depth.1).contains(&(s * ray.z)) {
                        continue;
                    }
                    ray * s
                }
                None => ray * (rng.random_range(range.depth.0..range.depth.1) / ray.z),
            };
            let tilt = rng
                .random_range(range.max_tilt_deg / 3.0..range.max_tilt_deg)
                .to_radians();
            let axis_angle = rng.random_range(0.0..std::f64::consts::TAU);
            let axis = Unit::new_normalize(Vector3::new(axis_angle.cos(), axis_angle.sin(), 0.0));
            let roll = rng
                .random_range(-range.max_roll_deg..=range.max_roll_deg)
                .to_radians();
            let rotation = Rotation3::from_axis_angle(&axis, tilt)
                * Rotation3::from_axis_angle(&Vector3::z_axis(), roll);
            let pose = CameraPose {
                rotation: *rotation.matrix(),
                translation: centre - rotation * board.centre(),
            };
            let cam = Camera {
                intrinsics: *intrinsics,
                pose,
            };
            let inside = board.outline().iter().all(|p| {
                cam.project(p).is_some_and(|(u, v)| {
                    u > range.border_px
                        && v > range.border_px
                        && u < w - 1.0 - range.border_px
                        && v < h - 1.0 - range.border_px
                })
            });
            if inside {
                found = Some(pose);
                break;
            }
        }
        poses.push(found.ok_or_else(|| {
            SimError::Geometry(format!(
                "no pose for view {view} keeps the board inside the image"
            ))
        })?);
    }
    Ok(poses)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::BrownConrady;
    use rand::SeedableRng;

    fn intrinsics() -> Intrinsics {
        Intrinsics {
            fx: 600.0,
            fy: 605.0,
            cx: 322.0,
            cy: 238.0,
            distortion: BrownConrady {
                k1: -0.15,
                k2: 0.05,
                p1: 0.001,
                p2: -0.0005,
                k3: 0.0,
            },
            width: 640,
            height: 480,
        }
    }

    #[test]
    fn rendered_board_has_dark_and_light_squares_at_true_corners() {
        let board = Board {
            cols: 9,
            rows: 6,
            square: 20.0,
            margin: 15.0,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let range = PoseRange {
            depth: (350.0, 450.0),
            max_tilt_deg: 30.0,
            max_roll_deg: 15.0,
            border_px: 10.0,
        };
        let poses = random_poses(&intrinsics(), &board, &range, None, 2, &mut rng).unwrap();
        let look = Look {
            noise_counts: 0.0,
            ..Look::default()
        };
        for pose in poses {
            let cam = Camera {
                intrinsics: intrinsics(),
                pose,
            };
            let view = render_view(&cam, &board, None, &look, &mut rng).unwrap();
            let img = view.image.to_luma8();
            assert_eq!(view.corners.len(), 54);
            // Half a square inside the (0,0) corner's outer square is dark, the next is light.
            let dark = cam.project(&Vector3::new(-10.0, -10.0, 0.0)).unwrap();
            let light = cam.project(&Vector3::new(10.0, -10.0, 0.0)).unwrap();
            let at = |p: (f64, f64)| img.get_pixel(p.0.round() as u32, p.1.round() as u32).0[0];
            assert!(at(dark) < 60, "dark {}", at(dark));
            assert!(at(light) > 150, "light {}", at(light));
        }
    }
}

/// The truth of one rendered view.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ViewTruth {
    /// Image file name.
    pub image: String,
    /// Board -> camera.
    pub pose: CameraPose,
    /// True inner-corner pixels, row-major in the board frame.
    pub corners: Vec<[f64; 2]>,
}

/// Everything a chessboard set was made from, written beside it as `truth.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SetTruth {
    /// `"laserprof/sim-chessboard"`.
    pub format: String,
    /// 1.
    pub version: u32,
    /// Length unit of the board, poses and plane.
    pub unit: String,
    /// The camera.
    pub intrinsics: Intrinsics,
    /// The board.
    pub board: Board,
    /// The laser sheet of the laser views, camera frame.
    pub laser: Option<LaserSheet>,
    /// The look.
    pub look: Look,
    /// The seed.
    pub seed: u64,
    /// Plain chessboard views.
    pub views: Vec<ViewTruth>,
    /// Views with the laser line on the board.
    pub laser_views: Vec<ViewTruth>,
}

/// Encoded images `(file name, bytes)` and the truth of a set.
pub type RenderedSet = (Vec<(String, Vec<u8>)>, SetTruth);

/// Renders a set: `views` plain boards (`board_NN`) and `laser_views` boards crossed by the
/// laser line (`laser_NN`), each encoded, with the truth. `done` is called after each image.
///
/// # Errors
/// Pose sampling, rendering or encoding errors; laser views without a laser sheet.
#[allow(clippy::too_many_arguments)]
pub fn render_set(
    intrinsics: &Intrinsics,
    board: &Board,
    laser: Option<&LaserSheet>,
    look: &Look,
    range: &PoseRange,
    counts: (usize, usize),
    encoding: ViewEncoding,
    seed: u64,
    done: &dyn Fn(),
) -> Result<RenderedSet, SimError> {
    use rand::SeedableRng;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    if counts.1 > 0 && laser.is_none() {
        return Err(SimError::InvalidParameter(
            "laser views need a laser sheet".into(),
        ));
    }
    let plain = random_poses(intrinsics, board, range, None, counts.0, &mut rng)?;
    let lased = random_poses(intrinsics, board, range, laser, counts.1, &mut rng)?;
    let mut files = Vec::new();
    let mut truth = SetTruth {
        format: "laserprof/sim-chessboard".into(),
        version: 1,
        unit: String::new(),
        intrinsics: *intrinsics,
        board: *board,
        laser: laser.copied(),
        look: *look,
        seed,
        views: Vec::new(),
        laser_views: Vec::new(),
    };
    for (kind, poses, sheet) in [("board", plain, None), ("laser", lased, laser)] {
        for (i, pose) in poses.into_iter().enumerate() {
            let cam = Camera {
                intrinsics: *intrinsics,
                pose,
            };
            let view = render_view(&cam, board, sheet, look, &mut rng)?;
            let name = format!("{kind}_{i:02}.{}", encoding.extension());
            files.push((name.clone(), encode_view(&view.image, encoding)?));
            let record = ViewTruth {
                image: name,
                pose,
                corners: view.corners,
            };
            if sheet.is_some() {
                truth.laser_views.push(record);
            } else {
                truth.views.push(record);
            }
            done();
        }
    }
    Ok((files, truth))
}
