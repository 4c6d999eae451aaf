//! From corner-like points to the board's grid of inner corners.
//!
//! A grid is grown from a seed point by predicting each neighbour from the nodes before it
//! (which follows perspective). The seed's two grid steps are the pair of near points whose
//! cells read clearest (a board tilted 60 degrees is sheared so much in the image that a step to
//! a diagonal neighbour can be as short as a true one). A point joins the grid only if it is an inner corner of this
//! grid: the four cells around it, sampled along the grid's own diagonals, alternate dark and
//! light with the polarity its grid position demands (neighbours have opposite polarity). A
//! junction of the board's outer squares with the paper's edge or the background fails this
//! test (its two outer "cells" are margin or background, not a dark and a light square), so
//! the grid stops at the board instead of growing past it. Where no corner-like point lies near
//! a prediction, the saddle fit is tried there (a corner the point detector missed). The board
//! is then the `cols x rows` window of the grid that is complete and whose corners are the
//! most distinct.

use std::collections::{HashMap, VecDeque};

use nalgebra::Vector2;

use crate::channel_image::ChannelImage;
use crate::corner_refinement::{Refinement, refine_corner};

/// Smallest light-dark difference (of full scale) between the cells around an inner corner.
const MIN_CELL_CONTRAST: f64 = 0.03;
/// The darker of the two light cells must exceed the lighter of the two dark cells by this
/// fraction of the four cells' range.
const MIN_CELL_GAP: f64 = 0.35;

/// Largest ratio of the two grid steps at a seed: a board tilted 60 degrees is foreshortened
/// by 2 across the tilt, and perspective adds to it.
const MAX_STEP_RATIO: f64 = 3.0;

/// Largest |cosine| of the angle between the two grid steps at a seed: a board tilted 60
/// degrees about a diagonal shears its right angles to about 127 degrees (cosine -0.6), more
/// with perspective.
const MAX_SEED_COS: f64 = 0.8;

/// A grid node: its pixel and how distinct its cells are (the light-dark gap).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Node {
    pub(crate) p: Vector2<f64>,
    pub(crate) score: f64,
}

/// Grid nodes by integer grid position.
pub(crate) type Grid = HashMap<(i32, i32), Node>;

/// The mean level of the cell whose centre is at `p + half_diagonal`, sampled along the
/// diagonal (0.25 to 0.55 of it) so a tilted or small cell is still read inside itself.
fn cell_level(img: &ChannelImage, p: Vector2<f64>, half_diagonal: Vector2<f64>) -> f64 {
    let ts = [0.5, 0.8, 1.1];
    ts.iter()
        .map(|t| {
            let q = p + half_diagonal * *t;
            img.sample(q.x, q.y)
        })
        .sum::<f64>()
        / ts.len() as f64
}

/// Whether `p` is an inner corner of a grid whose steps there are `ex` (grid +x) and `ey`
/// (grid +y): the cells at `+x+y` and `-x-y` share one shade and those at `+x-y` and `-x+y`
/// the other. Returns the gap between the two shades and the polarity (+1 when the `+x+y` cell
/// is the light one).
fn inner_corner_test(
    img: &ChannelImage,
    p: Vector2<f64>,
    ex: Vector2<f64>,
    ey: Vector2<f64>,
) -> Option<(f64, i8)> {
    let cell = |sx: f64, sy: f64| cell_level(img, p, (ex * sx + ey * sy) * 0.5);
    let (pp, mm, pm, mp) = (
        cell(1.0, 1.0),
        cell(-1.0, -1.0),
        cell(1.0, -1.0),
        cell(-1.0, 1.0),
    );
    let hi = pp.max(mm).max(pm).max(mp);
    let lo = pp.min(mm).min(pm).min(mp);
    let range = hi - lo;
    if range < MIN_CELL_CONTRAST {
        return None;
    }
    let gap_pos = pp.min(mm) - pm.max(mp);
    let gap_neg = pm.min(mp) - pp.max(mm);
    let (gap, polarity) = if gap_pos >= gap_neg {
        (gap_pos, 1)
    } else {
        (gap_neg, -1)
    };
    (gap >= MIN_CELL_GAP * range).then_some((gap, polarity))
}

/// Whether the cell at `p - (ex + ey) / 2` (beyond the corner against both grid steps) is the
/// dark one; `None` when `p` does not pass the inner-corner test.
pub(crate) fn outer_cell_is_dark(
    img: &ChannelImage,
    p: Vector2<f64>,
    ex: Vector2<f64>,
    ey: Vector2<f64>,
) -> Option<bool> {
    // The -x-y cell has the shade of the +x+y cell.
    inner_corner_test(img, p, ex, ey).map(|(_, polarity)| polarity < 0)
}

/// The polarity grid position `key` must have when the origin has `polarity0`.
fn expected_polarity(polarity0: i8, key: (i32, i32)) -> i8 {
    if (key.0 + key.1).rem_euclid(2) == 0 {
        polarity0
    } else {
        -polarity0
    }
}

/// A seeded grid: its three nodes, the points they use, the two grid steps at the seed and the
/// seed's polarity.
struct SeedGrid {
    grid: Grid,
    used: Vec<bool>,
    e1: Vector2<f64>,
    e2: Vector2<f64>,
    pol0: i8,
}

/// The grid grower over one image's candidate points.
pub(crate) struct GridFinder<'a> {
    img: &'a ChannelImage,
    cands: &'a [Vector2<f64>],
}

impl<'a> GridFinder<'a> {
    /// Over the smoothed detection image and its corner-like points.
    pub(crate) fn new(img: &'a ChannelImage, cands: &'a [Vector2<f64>]) -> Self {
        Self { img, cands }
    }

    /// The seed triple (seed, +x neighbour, +y neighbour) and the seed's polarity: of the
    /// nearest points, the two grid steps whose three nodes pass the inner-corner test with
    /// alternating polarity and the largest smallest gap. A strongly tilted board is sheared in
    /// the image, and a step to a diagonal neighbour can then be as short as a true one and
    /// pass the test (its "cells" straddle squares' edges): the true steps read the cells at
    /// their centres, so they give the clearer gap.
    fn seed_grid(&self, seed: usize) -> Option<SeedGrid> {
        let p0 = self.cands[seed];
        let mut by_dist: Vec<(usize, f64)> = self
            .cands
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != seed)
            .map(|(i, c)| (i, (c - p0).norm()))
            .collect();
        by_dist.sort_by(|a, b| a.1.total_cmp(&b.1));
        let near = &by_dist[..by_dist.len().min(8)];
        // (seed, +x, +y nodes with their gaps), the two steps, the seed's polarity.
        type Candidate = ([(usize, f64); 3], Vector2<f64>, Vector2<f64>, i8);
        let mut best: Option<Candidate> = None;
        for &(n1, d1) in near.iter().take(4) {
            let e1 = self.cands[n1] - p0;
            for &(n2, d2) in near {
                let e2 = self.cands[n2] - p0;
                let cos = e1.dot(&e2) / (d1 * d2);
                if n2 == n1
                    || cos.abs() > MAX_SEED_COS
                    || d2 > MAX_STEP_RATIO * d1
                    || d1 > MAX_STEP_RATIO * d2
                {
                    continue;
                }
                let Some((s0, pol0)) = inner_corner_test(self.img, p0, e1, e2) else {
                    continue;
                };
                let at_n1 = inner_corner_test(self.img, self.cands[n1], e1, e2);
                let at_n2 = inner_corner_test(self.img, self.cands[n2], e1, e2);
                if let (Some((s1, -1)), Some((s2, -1))) = (
                    at_n1.map(|(s, p)| (s, p * pol0)),
                    at_n2.map(|(s, p)| (s, p * pol0)),
                ) {
                    let score = s0.min(s1).min(s2);
                    if best.as_ref().is_none_or(|(b, ..)| {
                        score > b.iter().map(|x| x.1).fold(f64::MAX, f64::min)
                    }) {
                        best = Some(([(seed, s0), (n1, s1), (n2, s2)], e1, e2, pol0));
                    }
                }
            }
        }
        let (nodes, e1, e2, pol0) = best?;
        let mut grid = Grid::new();
        let mut used = vec![false; self.cands.len()];
        for (key, (idx, score)) in [(0, 0), (1, 0), (0, 1)].into_iter().zip(nodes) {
            grid.insert(
                key,
                Node {
                    p: self.cands[idx],
                    score,
                },
            );
            used[idx] = true;
        }
        Some(SeedGrid {
            grid,
            used,
            e1,
            e2,
            pol0,
        })
    }

    /// Grows a grid from one seed point; `None` when the seed is not an inner corner of a grid.
    pub(crate) fn grow(&self, seed: usize, refine_src: &ChannelImage) -> Option<Grid> {
        let SeedGrid {
            mut grid,
            mut used,
            e1,
            e2,
            pol0,
        } = self.seed_grid(seed)?;
        let mut queue: VecDeque<(i32, i32)> = [(0, 0), (1, 0), (0, 1)].into_iter().collect();
        while let Some(at) = queue.pop_front() {
            for d in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
                let next = (at.0 + d.0, at.1 + d.1);
                if grid.contains_key(&next) {
                    continue;
                }
                let here = grid[&at].p;
                let pred = predict(&grid, at, d, e1, e2);
                let step = (pred - here).norm();
                // The step across, for the cell test: from a neighbour across, else the seed's.
                let across = if d.0 != 0 { (0, 1) } else { (1, 0) };
                let cross = grid
                    .get(&(at.0 + across.0, at.1 + across.1))
                    .map(|n| n.p - here)
                    .or_else(|| {
                        grid.get(&(at.0 - across.0, at.1 - across.1))
                            .map(|n| here - n.p)
                    })
                    .unwrap_or(if d.0 != 0 { e2 } else { e1 });
                let along = |p: Vector2<f64>| (p - here) * f64::from(d.0 + d.1);
                let want = expected_polarity(pol0, next);
                let accept = |p: Vector2<f64>| -> Option<f64> {
                    let (ex, ey) = if d.0 != 0 {
                        (along(p), cross)
                    } else {
                        (cross, along(p))
                    };
                    inner_corner_test(self.img, p, ex, ey)
                        .filter(|&(_, pol)| pol == want)
                        .map(|(s, _)| s)
                };
                let tol = 0.35 * step;
                let mut near: Vec<(usize, f64)> = self
                    .cands
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| !used[*i])
                    .map(|(i, c)| (i, (c - pred).norm()))
                    .filter(|(_, dist)| *dist < tol)
                    .collect();
                near.sort_by(|a, b| a.1.total_cmp(&b.1));
                let found = near
                    .iter()
                    .find_map(|&(i, _)| accept(self.cands[i]).map(|s| (Some(i), self.cands[i], s)))
                    .or_else(|| {
                        // No point there: a corner the detector missed is found by the saddle fit.
                        let p = refine_corner(
                            refine_src,
                            pred,
                            (0.3 * step).max(2.0),
                            Refinement::Saddle,
                        )?;
                        let clear = grid.values().all(|n| (n.p - p).norm() > 0.5 * step);
                        if !clear || (p - pred).norm() > tol {
                            return None;
                        }
                        accept(p).map(|s| (None, p, s))
                    });
                if let Some((idx, p, score)) = found {
                    if let Some(i) = idx {
                        used[i] = true;
                    }
                    grid.insert(next, Node { p, score });
                    queue.push_back(next);
                }
            }
        }
        Some(grid)
    }
}

/// Predicts the node beyond `at` in direction `d`: the line through the node behind, else a
/// parallel neighbour's step, else the seed's step.
fn predict(
    grid: &Grid,
    at: (i32, i32),
    d: (i32, i32),
    e1: Vector2<f64>,
    e2: Vector2<f64>,
) -> Vector2<f64> {
    let p = grid[&at].p;
    if let Some(b) = grid.get(&(at.0 - d.0, at.1 - d.1)) {
        return p + (p - b.p);
    }
    for side in [(d.1, d.0), (-d.1, -d.0)] {
        let s0 = (at.0 + side.0, at.1 + side.1);
        let s1 = (s0.0 + d.0, s0.1 + d.1);
        if let (Some(a), Some(b)) = (grid.get(&s0), grid.get(&s1)) {
            return p + (b.p - a.p);
        }
    }
    p + if d.0 != 0 {
        e1 * f64::from(d.0)
    } else {
        e2 * f64::from(d.1)
    }
}

/// The extent of a grid: (min i, min j, nx, ny).
pub(crate) fn extent(grid: &Grid) -> (i32, i32, usize, usize) {
    let imin = grid.keys().map(|k| k.0).min().unwrap_or(0);
    let imax = grid.keys().map(|k| k.0).max().unwrap_or(0);
    let jmin = grid.keys().map(|k| k.1).min().unwrap_or(0);
    let jmax = grid.keys().map(|k| k.1).max().unwrap_or(0);
    (
        imin,
        jmin,
        (imax - imin + 1) as usize,
        (jmax - jmin + 1) as usize,
    )
}

/// Complete `w x h` windows of the grid: each window's origin key and the sum of its scores.
fn complete_windows(grid: &Grid, w: usize, h: usize) -> Vec<((i32, i32), f64)> {
    let (imin, jmin, nx, ny) = extent(grid);
    let mut out = Vec::new();
    if w > nx || h > ny {
        return out;
    }
    for j0 in jmin..=jmin + (ny - h) as i32 {
        for i0 in imin..=imin + (nx - w) as i32 {
            let score: Option<f64> = (0..h as i32)
                .flat_map(|j| (0..w as i32).map(move |i| (i0 + i, j0 + j)))
                .map(|k| grid.get(&k).map(|n| n.score))
                .sum();
            if let Some(s) = score {
                out.push(((i0, j0), s));
            }
        }
    }
    out
}

/// The best complete window of `w x h` nodes (or `h x w`): its nodes (x fastest), its size and
/// score. A window is taken out of a grid with complete extra rows or columns only when the
/// nodes left out are clearly less distinct than the window's (junctions at the board's edge
/// that passed the test); such a grid whose extra nodes are as distinct as the rest is another
/// board size, and gives `None`. Partial extra rows never make a board.
pub(crate) fn board_window(
    grid: &Grid,
    w: usize,
    h: usize,
) -> Option<(Vec<Vector2<f64>>, usize, usize, f64)> {
    let mut best: Option<((i32, i32), usize, usize, f64)> = None;
    for (a, b) in [(w, h), (h, w)] {
        for (origin, score) in complete_windows(grid, a, b) {
            if best.is_none_or(|bst| score > bst.3) {
                best = Some((origin, a, b, score));
            }
        }
    }
    let ((i0, j0), a, b, score) = best?;
    let inside =
        |k: &(i32, i32)| (i0..i0 + a as i32).contains(&k.0) && (j0..j0 + b as i32).contains(&k.1);
    let outside: Vec<f64> = grid
        .iter()
        .filter(|(k, _)| !inside(k))
        .map(|(_, n)| n.score)
        .collect();
    // Only a complete extra row or column can be a larger board; partial ones are edge junctions.
    let larger = !complete_windows(grid, a + 1, b).is_empty()
        || !complete_windows(grid, a, b + 1).is_empty();
    if larger && !outside.is_empty() {
        let mean_out = outside.iter().sum::<f64>() / outside.len() as f64;
        if mean_out > MAX_LEFT_OUT_SCORE * score / (a * b) as f64 {
            return None;
        }
    }
    let pts = (0..b as i32)
        .flat_map(|j| (0..a as i32).map(move |i| (i0 + i, j0 + j)))
        .map(|k| grid[&k].p)
        .collect();
    Some((pts, a, b, score))
}

/// Nodes left out of a board window must be less distinct than this fraction of the window's
/// mean.
const MAX_LEFT_OUT_SCORE: f64 = 0.6;

/// The largest complete rectangle of a grid (by node count), as (nx, ny).
pub(crate) fn largest_complete(grid: &Grid) -> (usize, usize) {
    let (_, _, nx, ny) = extent(grid);
    let mut best = (0, 0);
    for h in 1..=ny {
        for w in 1..=nx {
            if w * h > best.0 * best.1 && !complete_windows(grid, w, h).is_empty() {
                best = (w, h);
            }
        }
    }
    best
}
