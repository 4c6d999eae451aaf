//! Chessboard inner corners: detection, ordering and sub-pixel refinement of a whole board.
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

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::CameraError;
use crate::board::BoardSize;
use crate::channel_image::{ChannelImage, ColourChannel};
use crate::corner_refinement::{Refinement, refine_corner};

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

fn saddle_candidates(smooth: &ChannelImage) -> Vec<Candidate> {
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
fn ring_test(img: &ChannelImage, u: f64, v: f64) -> bool {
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
/// [`CameraError::BoardNotFound`] with the reason: no corner-like points, a grid of another size
/// (a wrong `--board` or a partly visible board), or a grid that is not complete.
pub fn find_corners(
    img: &ChannelImage,
    board: BoardSize,
    opts: &CornerOptions,
) -> Result<Vec<Vector2<f64>>, CameraError> {
    if img.width < 16 || img.height < 16 {
        return Err(CameraError::BoardNotFound(format!(
            "image of {}x{} px is too small",
            img.width, img.height
        )));
    }
    let smooth = img.blurred(opts.detect_sigma)?;
    let cands = saddle_candidates(&smooth);
    if cands.len() < board.count() {
        return Err(CameraError::BoardNotFound(format!(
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
    let grid = best.ok_or_else(|| CameraError::BoardNotFound("no grid of corners found".into()))?;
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
        return Err(CameraError::BoardNotFound(format!(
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
        best_order.ok_or_else(|| CameraError::BoardNotFound("grid cannot be ordered".into()))?;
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
                CameraError::BoardNotFound(format!(
                    "corner {k} near ({:.1}, {:.1}) could not be refined to sub-pixel",
                    p.x, p.y
                ))
            })
        })
        .collect()
}

/// The corners of an image and its size `[width, height]`.
pub type FoundCorners = (Vec<Vector2<f64>>, [u32; 2]);

/// Reads one image and finds its corners; also returns the image size.
///
/// # Errors
/// As [`ChannelImage::open`] and [`find_corners`].
pub fn find_corners_in_file(
    path: &Path,
    board: BoardSize,
    channel: ColourChannel,
    opts: &CornerOptions,
) -> Result<FoundCorners, CameraError> {
    let img = ChannelImage::open(path, channel)?;
    let c = find_corners(&img, board, opts)?;
    Ok((c, [img.width as u32, img.height as u32]))
}

/// [`find_corners_in_file`] for every image, in input order, one record each (`rayon` across
/// images; identical to the sequential calls). `done` is called once per finished image.
pub fn find_corners_batch(
    paths: &[PathBuf],
    board: BoardSize,
    channel: ColourChannel,
    opts: &CornerOptions,
    done: &(dyn Fn() + Sync),
) -> Vec<(PathBuf, Result<FoundCorners, CameraError>)> {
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
