//! Chessboard inner corners: detection, sub-pixel refinement, ordering, and corner files.
//!
//! Detection: the image (8- or 16-bit, scaled to 0..1) is smoothed (Gaussian, sigma 1.5 px);
//! the saddle response `Ixy^2 - Ixx Iyy` of its Hessian marks X-junctions; local maxima that pass
//! a ring test (four alternations of dark and light on a circle, point-symmetric) are candidate
//! corners. A grid is grown from the candidate nearest their centroid by predicting each
//! neighbour from the two before it (which follows perspective), and must have exactly the
//! board's `cols x rows` nodes. Each corner is then refined ([`Refinement`]) and the grid is
//! ordered row-major, x along the board's `cols`, with the board frame right-handed in the
//! image (never mirrored), starting from the corner nearest the image origin.

use std::collections::{HashMap, VecDeque};
use std::path::{Path, PathBuf};
use std::str::FromStr;

use image::{DynamicImage, ImageBuffer, Luma};
use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

use crate::JigError;

/// A board's inner-corner count: `cols` along its x axis, `rows` along y (`9x6`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct BoardSize {
    /// Inner corners along x.
    pub cols: usize,
    /// Inner corners along y.
    pub rows: usize,
}

impl BoardSize {
    /// Number of inner corners.
    pub fn count(self) -> usize {
        self.cols * self.rows
    }
}

impl std::fmt::Display for BoardSize {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{}", self.cols, self.rows)
    }
}

impl FromStr for BoardSize {
    type Err = JigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || {
            JigError::InvalidArgument(format!(
                "board size '{s}': expected COLSxROWS inner corners, both at least 2, e.g. 9x6"
            ))
        };
        let (a, b) = s.trim().split_once(['x', 'X']).ok_or_else(bad)?;
        let cols: usize = a.trim().parse().map_err(|_| bad())?;
        let rows: usize = b.trim().parse().map_err(|_| bad())?;
        if cols < 2 || rows < 2 {
            return Err(bad());
        }
        Ok(Self { cols, rows })
    }
}

/// Which channel of a colour image the corners are found in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Channel {
    /// Luma (Rec. 601 weights), the default.
    #[default]
    Luma,
    /// Red.
    Red,
    /// Green: the one to use when a red laser line crosses the board.
    Green,
    /// Blue.
    Blue,
}

/// A single-channel image scaled to 0..1, row-major.
#[derive(Debug, Clone)]
pub struct GrayImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Samples, `data[v * width + u]`.
    pub data: Vec<f32>,
}

impl GrayImage {
    /// One channel of a decoded image (8- or 16-bit, grey or colour), scaled to 0..1.
    pub fn from_dynamic(img: &DynamicImage, channel: Channel) -> Self {
        let (width, height) = (img.width() as usize, img.height() as usize);
        let data = match channel {
            Channel::Luma => img.to_luma32f().into_raw(),
            c => {
                let idx = match c {
                    Channel::Red => 0,
                    Channel::Green => 1,
                    _ => 2,
                };
                img.to_rgb32f().pixels().map(|p| p.0[idx]).collect()
            }
        };
        Self {
            width,
            height,
            data,
        }
    }

    /// Reads and decodes an image file.
    ///
    /// # Errors
    /// [`JigError::Io`] when the file cannot be read, [`JigError::CameraFile`] when it cannot
    /// be decoded.
    pub fn open(path: &Path, channel: Channel) -> Result<Self, JigError> {
        Ok(Self::from_dynamic(&decode_image_file(path)?, channel))
    }

    fn at(&self, u: isize, v: isize) -> f32 {
        let u = u.clamp(0, self.width as isize - 1) as usize;
        let v = v.clamp(0, self.height as isize - 1) as usize;
        self.data[v * self.width + u]
    }

    /// Bilinear sample at a sub-pixel position (clamped at the border).
    pub fn sample(&self, u: f64, v: f64) -> f64 {
        let (u0, v0) = (u.floor(), v.floor());
        let (fu, fv) = (u - u0, v - v0);
        let (i, j) = (u0 as isize, v0 as isize);
        let a = f64::from(self.at(i, j));
        let b = f64::from(self.at(i + 1, j));
        let c = f64::from(self.at(i, j + 1));
        let d = f64::from(self.at(i + 1, j + 1));
        (a * (1.0 - fu) + b * fu) * (1.0 - fv) + (c * (1.0 - fu) + d * fu) * fv
    }

    fn blurred(&self, sigma: f64) -> Result<Self, JigError> {
        let buf: ImageBuffer<Luma<f32>, Vec<f32>> =
            ImageBuffer::from_raw(self.width as u32, self.height as u32, self.data.clone())
                .ok_or_else(|| JigError::InvalidArgument("image buffer size mismatch".into()))?;
        Ok(Self {
            width: self.width,
            height: self.height,
            data: image::imageops::blur(&buf, sigma as f32).into_raw(),
        })
    }
}

/// How a corner is refined to sub-pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Refinement {
    /// Gradient orthogonality (as OpenCV's `cornerSubPix`): the corner is the point to which
    /// every image gradient in a Gaussian-weighted window is orthogonal, iterated.
    Gradient,
    /// Saddle point of a quadratic surface fitted (QR least squares) to the lightly smoothed
    /// image in a Gaussian-weighted window, iterated. The default: on 8 sim boards (noise
    /// 2/255, blur 0.8 px) it measured 0.016 px RMS against 0.027 px for
    /// [`Refinement::Gradient`] (each at its best window; `corner_refinement_study`).
    #[default]
    Saddle,
}

/// Options of [`find_corners`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CornerOptions {
    /// Sub-pixel refinement.
    pub refinement: Refinement,
    /// Gaussian sigma (px) of the smoothing used for detection.
    pub detect_sigma: f64,
    /// Half-width (px) of the refinement window, `None` for the method's default (measured on
    /// sim boards: 3 px for the saddle fit, 9 px for gradient orthogonality); it is capped at 0.3
    /// of the local square size so the window never reaches a neighbouring corner.
    pub window: Option<f64>,
    /// Gaussian sigma (px) of the smoothing before a [`Refinement::Saddle`] fit (2 px measured
    /// best with a 3 px window: the smoothing keeps the X-junction point-symmetric, so the
    /// saddle stays on it, while averaging the noise).
    pub saddle_sigma: f64,
}

impl Default for CornerOptions {
    fn default() -> Self {
        Self {
            refinement: Refinement::Saddle,
            detect_sigma: 1.5,
            window: None,
            saddle_sigma: 2.0,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Candidate {
    p: Vector2<f64>,
}

fn saddle_candidates(smooth: &GrayImage) -> Vec<Candidate> {
    let (w, h) = (smooth.width, smooth.height);
    let mut resp = vec![0f64; w * h];
    for v in 1..h.saturating_sub(1) {
        for u in 1..w.saturating_sub(1) {
            let g = |du: isize, dv: isize| f64::from(smooth.at(u as isize + du, v as isize + dv));
            let c = g(0, 0);
            let ixx = g(1, 0) - 2.0 * c + g(-1, 0);
            let iyy = g(0, 1) - 2.0 * c + g(0, -1);
            let ixy = (g(1, 1) - g(1, -1) - g(-1, 1) + g(-1, -1)) / 4.0;
            resp[v * w + u] = ixy * ixy - ixx * iyy;
        }
    }
    let max = resp.iter().copied().fold(0.0, f64::max);
    if max <= 0.0 {
        return Vec::new();
    }
    let threshold = 0.01 * max;
    let r = 3isize;
    let mut out = Vec::new();
    for v in 6..h.saturating_sub(6) {
        for u in 6..w.saturating_sub(6) {
            let c = resp[v * w + u];
            if c < threshold {
                continue;
            }
            let mut is_max = true;
            'nms: for dv in -r..=r {
                for du in -r..=r {
                    if du == 0 && dv == 0 {
                        continue;
                    }
                    let o = resp[(v as isize + dv) as usize * w + (u as isize + du) as usize];
                    // Ties broken by scan order so a plateau yields one maximum.
                    if o > c || (o == c && (dv < 0 || (dv == 0 && du < 0))) {
                        is_max = false;
                        break 'nms;
                    }
                }
            }
            if is_max && ring_test(smooth, u as f64, v as f64) {
                out.push(Candidate {
                    p: Vector2::new(u as f64, v as f64),
                });
            }
        }
    }
    out
}

/// An X-junction seen on a circle around it alternates dark-light-dark-light, and opposite
/// points of the circle match (point symmetry).
fn ring_test(img: &GrayImage, u: f64, v: f64) -> bool {
    const N: usize = 32;
    for radius in [4.0, 6.0] {
        let s: Vec<f64> = (0..N)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / N as f64;
                img.sample(u + radius * a.cos(), v + radius * a.sin())
            })
            .collect();
        let (lo, hi) = s
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
        let contrast = hi - lo;
        if contrast < 0.05 {
            continue;
        }
        let mid = (lo + hi) / 2.0;
        let band = 0.15 * contrast;
        // Sign with hysteresis, then count changes around the circle.
        let mut signs: Vec<i8> = Vec::with_capacity(N);
        let mut last = 0i8;
        for &x in s.iter().chain(s.iter()) {
            if x > mid + band {
                last = 1;
            } else if x < mid - band {
                last = -1;
            }
            signs.push(last);
        }
        let signs = &signs[N..];
        let changes = (0..N)
            .filter(|&k| signs[k] != 0 && signs[(k + 1) % N] != 0 && signs[k] != signs[(k + 1) % N])
            .count();
        let asym = (0..N / 2)
            .map(|k| (s[k] - s[k + N / 2]).abs())
            .fold(0.0, f64::max);
        if changes == 4 && asym < 0.5 * contrast {
            return true;
        }
    }
    false
}

type Grid = HashMap<(i32, i32), usize>;

fn nearest(cands: &[Candidate], used: &[bool], p: &Vector2<f64>, tol: f64) -> Option<usize> {
    cands
        .iter()
        .enumerate()
        .filter(|(i, _)| !used[*i])
        .map(|(i, c)| (i, (c.p - p).norm()))
        .filter(|(_, d)| *d < tol)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
}

/// Grows a grid from one seed candidate.
fn grow_grid(cands: &[Candidate], seed: usize) -> Option<Grid> {
    let p0 = cands[seed].p;
    let mut by_dist: Vec<(usize, f64)> = cands
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != seed)
        .map(|(i, c)| (i, (c.p - p0).norm()))
        .collect();
    by_dist.sort_by(|a, b| a.1.total_cmp(&b.1));
    let &(n1, d1) = by_dist.first()?;
    let e1 = cands[n1].p - p0;
    let (n2, _) = by_dist.iter().take(8).copied().find(|&(i, d)| {
        let e = cands[i].p - p0;
        let cos = e.dot(&e1) / (e.norm() * d1);
        cos.abs() < 0.5 && d < 2.0 * d1
    })?;
    let e2 = cands[n2].p - p0;
    let mut grid: Grid = HashMap::new();
    let mut used = vec![false; cands.len()];
    for (key, idx) in [((0, 0), seed), ((1, 0), n1), ((0, 1), n2)] {
        grid.insert(key, idx);
        used[idx] = true;
    }
    let mut queue: VecDeque<(i32, i32)> = [(0, 0), (1, 0), (0, 1)].into_iter().collect();
    let step = |g: &Grid, at: (i32, i32), d: (i32, i32)| -> Option<Vector2<f64>> {
        let p = cands[*g.get(&at)?].p;
        // Continue the line through the node behind; else copy a parallel neighbour's step.
        if let Some(&b) = g.get(&(at.0 - d.0, at.1 - d.1)) {
            return Some(p + (p - cands[b].p));
        }
        for side in [(d.1, d.0), (-d.1, -d.0)] {
            let s0 = (at.0 + side.0, at.1 + side.1);
            let s1 = (s0.0 + d.0, s0.1 + d.1);
            if let (Some(&a), Some(&b)) = (g.get(&s0), g.get(&s1)) {
                return Some(p + (cands[b].p - cands[a].p));
            }
        }
        Some(
            p + if d.0 != 0 {
                e1 * f64::from(d.0)
            } else {
                e2 * f64::from(d.1)
            },
        )
    };
    while let Some(at) = queue.pop_front() {
        for d in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
            let next = (at.0 + d.0, at.1 + d.1);
            if grid.contains_key(&next) {
                continue;
            }
            let Some(pred) = step(&grid, at, d) else {
                continue;
            };
            let here = cands[grid[&at]].p;
            let tol = 0.35 * (pred - here).norm();
            if let Some(i) = nearest(cands, &used, &pred, tol) {
                used[i] = true;
                grid.insert(next, i);
                queue.push_back(next);
            }
        }
    }
    Some(grid)
}

/// Finds the inner corners of a `board`-sized chessboard in `img`, refined to sub-pixel and
/// ordered row-major (see the module documentation).
///
/// # Errors
/// [`JigError::BoardNotFound`] with the reason: no corner-like points, a grid of another size
/// (a wrong `--board` or a partly visible board), or a grid that is not complete.
pub fn find_corners(
    img: &GrayImage,
    board: BoardSize,
    opts: &CornerOptions,
) -> Result<Vec<Vector2<f64>>, JigError> {
    if img.width < 16 || img.height < 16 {
        return Err(JigError::BoardNotFound(format!(
            "image of {}x{} px is too small",
            img.width, img.height
        )));
    }
    let smooth = img.blurred(opts.detect_sigma)?;
    let cands = saddle_candidates(&smooth);
    if cands.len() < board.count() {
        return Err(JigError::BoardNotFound(format!(
            "{} corner-like points found, the {board} board needs {}",
            cands.len(),
            board.count()
        )));
    }
    // Seed from the strongest candidates nearest the centroid; keep the largest grid.
    let centroid = cands.iter().map(|c| c.p).sum::<Vector2<f64>>() / cands.len() as f64;
    let mut order: Vec<usize> = (0..cands.len()).collect();
    order.sort_by(|&a, &b| {
        (cands[a].p - centroid)
            .norm()
            .total_cmp(&(cands[b].p - centroid).norm())
    });
    let mut best: Option<Grid> = None;
    for &seed in order.iter().take(5) {
        if let Some(g) = grow_grid(&cands, seed) {
            if best.as_ref().is_none_or(|b| g.len() > b.len()) {
                best = Some(g);
            }
            if best.as_ref().is_some_and(|b| b.len() >= board.count()) {
                break;
            }
        }
    }
    let grid = best.ok_or_else(|| JigError::BoardNotFound("no grid of corners found".into()))?;
    let (imin, imax) = (
        grid.keys().map(|k| k.0).min().unwrap_or(0),
        grid.keys().map(|k| k.0).max().unwrap_or(0),
    );
    let (jmin, jmax) = (
        grid.keys().map(|k| k.1).min().unwrap_or(0),
        grid.keys().map(|k| k.1).max().unwrap_or(0),
    );
    let (nx, ny) = ((imax - imin + 1) as usize, (jmax - jmin + 1) as usize);
    let complete = grid.len() == nx * ny;
    let fits = (nx == board.cols && ny == board.rows) || (nx == board.rows && ny == board.cols);
    if !complete || !fits {
        let found = if complete {
            format!("a complete {nx}x{ny} grid")
        } else {
            format!(
                "an incomplete grid of {} corners spanning {nx}x{ny}",
                grid.len()
            )
        };
        let hint = if complete && nx * ny > board.count() {
            " (is the board size right?)"
        } else if nx * ny < board.count() {
            " (is the whole board in view and in focus?)"
        } else {
            " (is the board size right?)"
        };
        return Err(JigError::BoardNotFound(format!(
            "found {found}, expected {board} inner corners{hint}"
        )));
    }
    let at = |i: i32, j: i32| cands[grid[&(i + imin, j + jmin)]].p;
    // The eight orderings of the grid; keep those with x along `cols` and a right-handed
    // (image-like) frame, then the one that starts nearest the image origin.
    let (sx, sy) = (nx as i32 - 1, ny as i32 - 1);
    let mut best_order: Option<(f64, Vec<Vector2<f64>>)> = None;
    for transpose in [false, true] {
        let (ncols, nrows) = if transpose { (ny, nx) } else { (nx, ny) };
        if ncols != board.cols || nrows != board.rows {
            continue;
        }
        for (flip_a, flip_b) in [(false, false), (true, false), (false, true), (true, true)] {
            let map = |c: usize, r: usize| {
                let (mut a, mut b) = if transpose {
                    (r as i32, c as i32)
                } else {
                    (c as i32, r as i32)
                };
                if flip_a {
                    a = sx - a;
                }
                if flip_b {
                    b = sy - b;
                }
                at(a, b)
            };
            let origin = map(0, 0);
            let ex = map(1, 0) - origin;
            let ey = map(0, 1) - origin;
            if ex.x * ey.y - ex.y * ey.x <= 0.0 {
                continue;
            }
            let pts: Vec<Vector2<f64>> = (0..nrows)
                .flat_map(|r| (0..ncols).map(move |c| (c, r)))
                .map(|(c, r)| map(c, r))
                .collect();
            let d = origin.norm();
            if best_order.as_ref().is_none_or(|(bd, _)| d < *bd) {
                best_order = Some((d, pts));
            }
        }
    }
    let (_, coarse) =
        best_order.ok_or_else(|| JigError::BoardNotFound("grid cannot be ordered".into()))?;
    let refine_src = if opts.saddle_sigma > 0.0 {
        img.blurred(opts.saddle_sigma)?
    } else {
        img.clone()
    };
    coarse
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let (c, r) = (k % board.cols, k / board.cols);
            // Local square size from the grid neighbours caps the window.
            let nb = if c + 1 < board.cols {
                coarse[k + 1]
            } else {
                coarse[k - 1]
            };
            let nb2 = if r + 1 < board.rows {
                coarse[k + board.cols]
            } else {
                coarse[k - board.cols]
            };
            let square = (nb - p).norm().min((nb2 - p).norm());
            let default = match opts.refinement {
                Refinement::Saddle => 3.0,
                Refinement::Gradient => 9.0,
            };
            let half = opts.window.unwrap_or(default).min(0.3 * square).max(2.0);
            let src = match opts.refinement {
                Refinement::Gradient => img,
                Refinement::Saddle => &refine_src,
            };
            refine_corner(src, *p, half, opts.refinement).ok_or_else(|| {
                JigError::BoardNotFound(format!(
                    "corner {k} near ({:.1}, {:.1}) could not be refined to sub-pixel",
                    p.x, p.y
                ))
            })
        })
        .collect()
}

/// Refines one corner from a start within about a pixel of it; `None` if it leaves the window.
pub fn refine_corner(
    img: &GrayImage,
    start: Vector2<f64>,
    half: f64,
    method: Refinement,
) -> Option<Vector2<f64>> {
    let mut q = start;
    let sigma = half / 2.0;
    let r = half.ceil() as isize;
    for _ in 0..50 {
        let (cu, cv) = (q.x.round() as isize, q.y.round() as isize);
        let next = match method {
            Refinement::Gradient => {
                let mut a = Matrix2::zeros();
                let mut b = Vector2::zeros();
                for dv in -r..=r {
                    for du in -r..=r {
                        let (u, v) = (cu + du, cv + dv);
                        let p = Vector2::new(u as f64, v as f64);
                        let d2 = (p - q).norm_squared();
                        if d2 > half * half {
                            continue;
                        }
                        let wgt = (-d2 / (2.0 * sigma * sigma)).exp();
                        let gx = f64::from(img.at(u + 1, v) - img.at(u - 1, v)) / 2.0;
                        let gy = f64::from(img.at(u, v + 1) - img.at(u, v - 1)) / 2.0;
                        let g = Vector2::new(gx, gy);
                        let ggt = g * g.transpose() * wgt;
                        a += ggt;
                        b += ggt * p;
                    }
                }
                a.try_inverse().map(|inv| inv * b)?
            }
            Refinement::Saddle => {
                let mut rows: Vec<[f64; 6]> = Vec::new();
                let mut rhs = Vec::new();
                for dv in -r..=r {
                    for du in -r..=r {
                        let (u, v) = (cu + du, cv + dv);
                        let (x, y) = (u as f64 - q.x, v as f64 - q.y);
                        let d2 = x * x + y * y;
                        if d2 > half * half {
                            continue;
                        }
                        let s = (-d2 / (2.0 * sigma * sigma)).exp().sqrt();
                        rows.push([x * x * s, x * y * s, y * y * s, x * s, y * s, s]);
                        rhs.push(f64::from(img.at(u, v)) * s);
                    }
                }
                let m = nalgebra::DMatrix::from_fn(rows.len(), 6, |i, j| rows[i][j]);
                let c = m
                    .svd(true, true)
                    .solve(&nalgebra::DVector::from_vec(rhs), 1e-12)
                    .ok()?;
                let hess = Matrix2::new(2.0 * c[0], c[1], c[1], 2.0 * c[2]);
                if hess.determinant() >= 0.0 {
                    return None;
                }
                q + hess.try_inverse()? * -Vector2::new(c[3], c[4])
            }
        };
        if !next.iter().all(|x| x.is_finite()) || (next - start).norm() > half {
            return None;
        }
        let moved = (next - q).norm();
        q = next;
        if moved < 1e-4 {
            break;
        }
    }
    Some(q)
}

/// The corners of one image as read from a file or found by [`find_corners`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImageCorners {
    /// The image file name as given.
    pub image: String,
    /// Row-major inner corners `[u, v]`; `None` when the board was not found.
    pub corners: Option<Vec<[f64; 2]>>,
    /// Why the board was not found.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// A corners file: `{"format": "laserprof/corners", "version": 1, "board": "9x6", ...}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CornersFile {
    /// `"laserprof/corners"`.
    pub format: String,
    /// 1.
    pub version: u32,
    /// Board size, `COLSxROWS`.
    pub board: String,
    /// Image width and height in pixels, when known.
    #[serde(default)]
    pub image_size: Option<[u32; 2]>,
    /// One record per image, in input order.
    pub images: Vec<ImageCorners>,
}

fn corner_file_error(path: &Path, line: usize, message: impl Into<String>) -> JigError {
    JigError::CameraFile {
        path: path.to_path_buf(),
        line,
        message: message.into(),
    }
}

/// Reads corners: mrgingham's `filename x y level` lines (a `filename - - -` line for an image
/// without a board; `#` comments), a laserprof corners file, or a bare JSON list of
/// `{"image": ..., "corners": [[u, v], ...]}`.
///
/// # Errors
/// [`JigError::Io`] or [`JigError::CameraFile`] naming the line and what was expected,
/// including a count of corners that does not match `board`.
pub fn read_corners(path: &Path, board: BoardSize) -> Result<Vec<ImageCorners>, JigError> {
    let text = std::fs::read_to_string(path).map_err(|source| JigError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let trimmed = text.trim_start();
    let records = if trimmed.starts_with('{') || trimmed.starts_with('[') {
        let value: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| corner_file_error(path, e.line(), format!("invalid JSON: {e}")))?;
        if value.is_object() {
            let f: CornersFile = serde_json::from_value(value).map_err(|e| {
                corner_file_error(path, 0, format!("not a laserprof corners file: {e}"))
            })?;
            if f.format != "laserprof/corners" {
                return Err(corner_file_error(
                    path,
                    0,
                    format!("format '{}', expected laserprof/corners", f.format),
                ));
            }
            f.images
        } else {
            serde_json::from_value(value).map_err(|e| {
                corner_file_error(
                    path,
                    0,
                    format!("expected a list of {{\"image\", \"corners\"}}: {e}"),
                )
            })?
        }
    } else {
        parse_mrgingham(path, &text)?
    };
    for (k, r) in records.iter().enumerate() {
        if let Some(c) = &r.corners {
            if c.len() != board.count() {
                return Err(corner_file_error(
                    path,
                    0,
                    format!(
                        "image {} ('{}') has {} corners, the {board} board has {}",
                        k + 1,
                        r.image,
                        c.len(),
                        board.count()
                    ),
                ));
            }
            if c.iter().flatten().any(|v| !v.is_finite()) {
                return Err(corner_file_error(
                    path,
                    0,
                    format!("image '{}' has a non-finite corner", r.image),
                ));
            }
        }
    }
    Ok(records)
}

fn parse_mrgingham(path: &Path, text: &str) -> Result<Vec<ImageCorners>, JigError> {
    let mut out: Vec<ImageCorners> = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line_no = n + 1;
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() < 3 || f.len() > 4 {
            return Err(corner_file_error(
                path,
                line_no,
                format!("expected 'filename x y [level]', got '{line}'"),
            ));
        }
        let same = out.last().is_some_and(|r| r.image == f[0]);
        if f[1] == "-" {
            if same {
                return Err(corner_file_error(
                    path,
                    line_no,
                    format!("'{}' has both corners and a no-board line", f[0]),
                ));
            }
            out.push(ImageCorners {
                image: f[0].to_string(),
                corners: None,
                error: Some("no board (mrgingham)".into()),
            });
            continue;
        }
        let num = |s: &str, what: &str| -> Result<f64, JigError> {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    corner_file_error(
                        path,
                        line_no,
                        format!("{what} '{s}' is not a finite number"),
                    )
                })
        };
        let (u, v) = (num(f[1], "x")?, num(f[2], "y")?);
        if !same {
            if out.iter().any(|r| r.image == f[0]) {
                return Err(corner_file_error(
                    path,
                    line_no,
                    format!("the lines of '{}' are not contiguous", f[0]),
                ));
            }
            out.push(ImageCorners {
                image: f[0].to_string(),
                corners: Some(Vec::new()),
                error: None,
            });
        }
        match out.last_mut().and_then(|r| r.corners.as_mut()) {
            Some(c) => c.push([u, v]),
            None => {
                return Err(corner_file_error(
                    path,
                    line_no,
                    format!("'{}' has both corners and a no-board line", f[0]),
                ));
            }
        }
    }
    Ok(out)
}

/// The corners of an image and its size `[width, height]`.
pub type FoundCorners = (Vec<Vector2<f64>>, [u32; 2]);

/// Reads one image and finds its corners; also returns the image size.
///
/// # Errors
/// As [`GrayImage::open`] and [`find_corners`].
pub fn find_corners_in_file(
    path: &Path,
    board: BoardSize,
    channel: Channel,
    opts: &CornerOptions,
) -> Result<FoundCorners, JigError> {
    let img = GrayImage::open(path, channel)?;
    let c = find_corners(&img, board, opts)?;
    Ok((c, [img.width as u32, img.height as u32]))
}

/// [`find_corners_in_file`] for every image, in input order, one record each (`rayon` across
/// images; identical to the sequential calls). `done` is called once per finished image.
pub fn find_corners_batch(
    paths: &[PathBuf],
    board: BoardSize,
    channel: Channel,
    opts: &CornerOptions,
    done: &(dyn Fn() + Sync),
) -> Vec<(PathBuf, Result<FoundCorners, JigError>)> {
    use rayon::prelude::*;
    paths
        .par_iter()
        .map(|p| {
            let r = find_corners_in_file(p, board, channel, opts);
            done();
            (p.clone(), r)
        })
        .collect()
}

/// Reads and decodes an image file of any format `image` knows.
///
/// # Errors
/// [`JigError::Io`] when the file cannot be read, [`JigError::CameraFile`] when it cannot be
/// decoded.
pub(crate) fn decode_image_file(path: &Path) -> Result<image::DynamicImage, JigError> {
    let bytes = std::fs::read(path).map_err(|source| JigError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    image::load_from_memory(&bytes).map_err(|e| JigError::CameraFile {
        path: path.to_path_buf(),
        line: 0,
        message: format!("cannot decode image: {e}"),
    })
}
