//! Chessboard inner corners: detection, ordering and sub-pixel refinement of a whole board.
//!
//! Detection: the image (8- or 16-bit, scaled to 0..1) is smoothed (Gaussian, sigma 1.5 px);
//! the saddle response `Ixy^2 - Ixx Iyy` of its Hessian marks X-junctions; local maxima that pass
//! a ring test (four alternations of dark and light on a circle, point-symmetric) are candidate
//! corners. A grid is grown from candidates near their centroid, and a point joins it only as an
//! inner corner of that grid: its four cells, sampled along the grid's diagonals, alternate dark
//! and light with the polarity of its grid position. Junctions of the outer squares with the
//! paper's edge or the background fail that test, so a board with no white margin, or cut by the
//! image frame, does not grow past its edge (`corner_grid`). The board is the complete
//! `cols x rows` window of a grid (its other nodes, if any, clearly less distinct). Each corner
//! is then refined ([`Refinement`]).
//!
//! Order ([`CornerOrder`]): row-major, `cols` corners per row, x along a row, with the board
//! frame right-handed in the image (never mirrored). That leaves two orderings, 180 degrees
//! apart (four for a square board): [`CornerOrder::Laserprof`], the default, takes the one whose
//! first corner is nearest the image origin; [`CornerOrder::Opencv`] the one OpenCV's
//! `findChessboardCorners` gives, whose first corner is a corner of a dark outer square (for a
//! board with one count odd and one even that fixes it; otherwise, as OpenCV does for even
//! boards, the first row is the one above the last in the image).

use std::path::{Path, PathBuf};

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::CameraError;
use crate::board::BoardSize;
use crate::channel_image::{ChannelImage, ColourChannel};
use crate::corner_grid::{
    Grid, GridFinder, board_window, extent, largest_complete, outer_cell_is_dark,
};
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
    /// Order of the corners of a found board.
    pub order: CornerOrder,
}

/// The order in which a board's corners are given: always row-major, `cols` corners per row,
/// with the board frame (x along a row, y from row to row) right-handed in the image, so a
/// view is never mirrored. The orders differ in which of the two (for a square board, four)
/// such orderings is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CornerOrder {
    /// laserprof's: the ordering whose first corner is nearest the image origin (the top-left
    /// pixel).
    #[default]
    Laserprof,
    /// OpenCV's `findChessboardCorners` order for the same photo, so corner files swap with
    /// OpenCV-based tools.
    Opencv,
}

impl Default for CornerOptions {
    fn default() -> Self {
        Self {
            refinement: Refinement::Saddle,
            detect_sigma: 1.5,
            window: None,
            saddle_sigma: 2.0,
            order: CornerOrder::Laserprof,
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

/// Finds the inner corners of a `board`-sized chessboard in `img`, refined to sub-pixel and
/// ordered row-major (see the module documentation).
///
/// # Errors
/// [`CameraError::BoardNotFound`] saying what was seen: how many corner-like points, the
/// largest grid of inner corners and its largest complete part, against the `board` asked.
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
    let cands: Vec<Vector2<f64>> = saddle_candidates(&smooth).iter().map(|c| c.p).collect();
    if cands.len() < 3 {
        return Err(CameraError::BoardNotFound(format!(
            "saw {} X-junctions, the {board} board has {} inner corners",
            cands.len(),
            board.count()
        )));
    }
    let refine_src = if opts.saddle_sigma > 0.0 {
        img.blurred(opts.saddle_sigma)?
    } else {
        img.clone()
    };
    let coarse = find_board_grid(&smooth, &refine_src, &cands, board)?;
    let coarse = order_corners(&smooth, &coarse, board, opts.order)?;
    refine_board(img, &refine_src, &coarse, board, opts)
}

/// The board's `cols x rows` window of inner corners (unordered: grid x fastest), grown from
/// seeds nearest the points' centroid until one grid holds a complete board.
fn find_board_grid(
    smooth: &ChannelImage,
    refine_src: &ChannelImage,
    cands: &[Vector2<f64>],
    board: BoardSize,
) -> Result<BoardWindow, CameraError> {
    let centroid = cands.iter().sum::<Vector2<f64>>() / cands.len() as f64;
    let mut order: Vec<usize> = (0..cands.len()).collect();
    order.sort_by(|&a, &b| {
        (cands[a] - centroid)
            .norm()
            .total_cmp(&(cands[b] - centroid).norm())
    });
    let finder = GridFinder::new(smooth, cands);
    let mut in_a_grid = vec![false; cands.len()];
    let mut best: Option<(BoardWindow, f64)> = None;
    let mut largest: Option<Grid> = None;
    let mut tried = 0;
    for &seed in &order {
        if tried == MAX_SEEDS {
            break;
        }
        if in_a_grid[seed] {
            continue;
        }
        tried += 1;
        let Some(grid) = finder.grow(seed, refine_src) else {
            continue;
        };
        for node in grid.values() {
            if let Some(i) = cands.iter().position(|c| (c - node.p).norm() < 1.0) {
                in_a_grid[i] = true;
            }
        }
        if let Some((pts, nx, ny, score)) = board_window(&grid, board.cols, board.rows)
            && best.as_ref().is_none_or(|(_, s)| score > *s)
        {
            best = Some((BoardWindow { pts, nx, ny }, score));
        }
        if largest.as_ref().is_none_or(|g| grid.len() > g.len()) {
            largest = Some(grid);
        }
    }
    if let Some((window, _)) = best {
        return Ok(window);
    }
    Err(CameraError::BoardNotFound(not_found_reason(
        cands.len(),
        largest.as_ref(),
        board,
    )))
}

/// Seeds tried before giving up (each grows one grid; clutter off the board makes many points).
const MAX_SEEDS: usize = 40;

/// A complete window of `nx x ny` grid nodes, x fastest.
struct BoardWindow {
    pts: Vec<Vector2<f64>>,
    nx: usize,
    ny: usize,
}

/// What the detector saw, said against the board asked for.
fn not_found_reason(points: usize, largest: Option<&Grid>, board: BoardSize) -> String {
    let Some(grid) = largest else {
        return format!(
            "saw {points} X-junctions but no three of them form a grid of inner corners \
             (dark and light cells alternating around each); the {board} board was not seen"
        );
    };
    // Sizes said in the board's orientation, for comparison.
    let oriented = |(a, b): (usize, usize)| {
        if (a >= b) == (board.cols >= board.rows) {
            format!("{a}x{b}")
        } else {
            format!("{b}x{a}")
        }
    };
    let (_, _, ex, ey) = extent(grid);
    let (cx, cy) = largest_complete(grid);
    let complete = cx * cy == grid.len();
    let seen = if complete {
        format!(
            "the largest consistent grid is {} (complete)",
            oriented((cx, cy))
        )
    } else {
        format!(
            "the largest consistent grid has {} inner corners spanning {}, its largest complete part {}",
            grid.len(),
            oriented((ex, ey)),
            oriented((cx, cy))
        )
    };
    let (lo, hi) = (cx.min(cy), cx.max(cy));
    let (blo, bhi) = (board.cols.min(board.rows), board.cols.max(board.rows));
    let hint = if lo >= blo && hi >= bhi {
        "; its corners are all as distinct, so it is not the board with extra rows: is the board size right?"
    } else if lo > blo || hi > bhi {
        "; is the board size right, and the whole board in view?"
    } else {
        "; is the whole board in view, unobstructed and in focus?"
    };
    format!("saw {points} X-junctions; {seen}, {board} asked{hint}")
}
/// The orderings of a `nx x ny` window (x fastest) that put `board.cols` along x and make the
/// board frame right-handed in the image (never mirrored): two for a non-square board, 180
/// degrees apart (four for a square one).
fn right_handed_orderings(window: &BoardWindow, board: BoardSize) -> Vec<Vec<Vector2<f64>>> {
    let (nx, ny) = (window.nx, window.ny);
    let at = |i: usize, j: usize| window.pts[j * nx + i];
    let mut out = Vec::new();
    for transpose in [false, true] {
        let (ncols, nrows) = if transpose { (ny, nx) } else { (nx, ny) };
        if ncols != board.cols || nrows != board.rows {
            continue;
        }
        for (flip_a, flip_b) in [(false, false), (true, false), (false, true), (true, true)] {
            let map = |c: usize, r: usize| {
                let (mut a, mut b) = if transpose { (r, c) } else { (c, r) };
                if flip_a {
                    a = nx - 1 - a;
                }
                if flip_b {
                    b = ny - 1 - b;
                }
                at(a, b)
            };
            let origin = map(0, 0);
            let ex = map(1, 0) - origin;
            let ey = map(0, 1) - origin;
            if ex.x * ey.y - ex.y * ey.x <= 0.0 {
                continue;
            }
            out.push(
                (0..nrows)
                    .flat_map(|r| (0..ncols).map(move |c| (c, r)))
                    .map(|(c, r)| map(c, r))
                    .collect(),
            );
        }
    }
    out
}

/// Orders the board's corners row-major as `order` says.
fn order_corners(
    smooth: &ChannelImage,
    window: &BoardWindow,
    board: BoardSize,
    order: CornerOrder,
) -> Result<Vec<Vector2<f64>>, CameraError> {
    let candidates = right_handed_orderings(window, board);
    let cols = board.cols;
    let key = |pts: &Vec<Vector2<f64>>| -> (bool, f64) {
        match order {
            CornerOrder::Laserprof => (false, pts[0].norm()),
            // OpenCV starts at a corner of a dark outer square (its quads are the dark
            // squares); where both orderings do (both counts odd or both even), its rule for
            // such boards: the first row above the last.
            CornerOrder::Opencv => {
                let dark = outer_cell_is_dark(smooth, pts[0], pts[1] - pts[0], pts[cols] - pts[0]);
                let last_row = pts[pts.len() - cols];
                (dark != Some(true), pts[0].y - last_row.y)
            }
        }
    };
    candidates
        .into_iter()
        .min_by(|a, b| {
            let (ka, kb) = (key(a), key(b));
            ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
        })
        .ok_or_else(|| CameraError::BoardNotFound("the grid cannot be ordered".into()))
}

/// Refines every corner to sub-pixel, the window capped by the local square size.
fn refine_board(
    img: &ChannelImage,
    refine_src: &ChannelImage,
    coarse: &[Vector2<f64>],
    board: BoardSize,
    opts: &CornerOptions,
) -> Result<Vec<Vector2<f64>>, CameraError> {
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
                Refinement::Saddle => refine_src,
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
