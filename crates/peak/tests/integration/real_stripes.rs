//! Laser-line extraction on real photographs: a red line laser across a folded printed board
//! and across a dark wood slice on white card, each with its laser-off twin taken from the same
//! pose (`tests/data/real-stripes/README.md` says where they come from and under which licence).
//! Nothing here was rendered: webcam noise, laser speckle, white paper whose red outshines the
//! laser on the black squares, and a line that breaks where it leaves the wood.
//!
//! The reference (no hand labels): the laser is what the laser-off frame does not have. In the
//! difference of the two frames' `r+g+b` (where the laser clips the red, the green and blue
//! still rise, so the sum keeps one peak at the line's core), a row holds the line when its
//! largest value stands [`REFERENCE_SNR`] noise SDs above the row's median; the line's position
//! there is the centroid of the difference over the 7 columns about that maximum. Rows whose
//! positions run on without a jump of more than [`PIECE_JUMP_PX`] make one piece of the line
//! (the line jumps where the surface steps: the wood's edges, its crack); pieces of at least
//! [`MIN_PIECE_ROWS`] rows are the line, and its reference position in a row is a local
//! quadratic fit (least squares over the piece's positions within [`SMOOTH_HALF_ROWS`] rows,
//! refitted without those more than 2 px off) — smooth, and still sharp at the fold of the
//! board. A method's point is on the line when it lies within [`ON_LINE_PX`] of that
//! reference. Its scatter is the RMS distance of its on-line points from the same local fit
//! made to its own on-line points, so the reference's own error does not enter it.
//!
//! The goals: the line found on >= 98 % of its rows, <= 1 % of the points given in its rows
//! off it, and a scatter of at most 0.7 x that of the per-row argmax of the same profiles (the
//! OpenCV way; the argmax of the raw red channel is printed beside it). The method under test is
//! `gauss-fit` with its defaults: on the red channel less the laser-off frame, and, without a
//! laser-off frame, on `r-(g+b)/2` (the other methods and channels are printed beside it).
//!
//! The figures: `cargo test -p laserprof-peak --test integration real_stripes:: -- --nocapture`

#![allow(clippy::unwrap_used)] // Test code: a failed unwrap is a failed test.

use std::path::{Path, PathBuf};

use laserprof_peak::{
    Background, BackgroundPattern, Channel, Method, RowRecord, RowSpec, RowStatus, detect_batch,
    detect_file, read_rows,
};

use crate::support::options;
use nalgebra::{DMatrix, DVector};

/// A point within this distance of the reference is on the line (px).
const ON_LINE_PX: f64 = 3.0;
/// A row holds the line (for the reference) when the laser stands this many noise SDs out.
const REFERENCE_SNR: f64 = 6.0;
/// Consecutive reference positions farther apart than this start a new piece (px).
const PIECE_JUMP_PX: f64 = 2.0;
/// The reference may skip this many rows inside a piece (a speckle-dark row).
const PIECE_GAP_ROWS: usize = 3;
/// Shorter pieces are not part of the line (glints, the laser's spill at an edge).
const MIN_PIECE_ROWS: usize = 20;
/// The local fits use the points within this many rows.
const SMOOTH_HALF_ROWS: f64 = 10.0;

/// `r-(g+b)/2`: white paper, black ink and the grey card cancel; the red laser does not.
const RED_DIFFERENCE: Channel = Channel::Weighted([1.0, -0.5, -0.5]);

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/real-stripes")
        .join(name)
}

/// The two photographed scenes: (name, laser image, laser-off image).
fn scenes() -> [(&'static str, PathBuf, PathBuf); 2] {
    [
        ("board", data("board_laser.png"), data("board_off.png")),
        ("wood", data("wood_laser.png"), data("wood_off.png")),
    ]
}

/// Every row's profile of `channel`, decoded by the `image` crate, in floating point.
fn profiles(path: &Path, channel: [f64; 3]) -> Vec<Vec<f64>> {
    let rgb = image::open(path).unwrap().to_rgb8();
    (0..rgb.height())
        .map(|v| {
            (0..rgb.width())
                .map(|u| {
                    let p = rgb.get_pixel(u, v).0;
                    (0..3).map(|c| channel[c] * f64::from(p[c])).sum()
                })
                .collect()
        })
        .collect()
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    }
}

/// The first column of the largest value.
fn argmax(profile: &[f64]) -> usize {
    let best = profile.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    profile.iter().position(|&v| v == best).unwrap()
}

/// The reference position of the line in each row where the laser-off difference shows it.
fn reference_positions(laser: &Path, off: &Path) -> Vec<Option<f64>> {
    let weights = [1.0, 1.0, 1.0];
    let (on, off) = (profiles(laser, weights), profiles(off, weights));
    on.iter()
        .zip(&off)
        .map(|(a, b)| {
            let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
            let level = median(&mut d.clone());
            let mut deviations: Vec<f64> = d.iter().map(|x| (x - level).abs()).collect();
            let sd = 1.4826 * median(&mut deviations);
            let c = argmax(&d);
            if d[c] - level < REFERENCE_SNR * sd.max(1.0) {
                return None;
            }
            let (lo, hi) = (c.saturating_sub(3), (c + 3).min(d.len() - 1));
            let (mut sum, mut weight) = (0.0, 0.0);
            for (u, &x) in d.iter().enumerate().take(hi + 1).skip(lo) {
                let w = (x - level).max(0.0);
                sum += w * u as f64;
                weight += w;
            }
            Some(sum / weight)
        })
        .collect()
}

/// Splits the positions into pieces of rows that run on without a jump; keeps the long ones.
fn pieces(positions: &[Option<f64>]) -> Vec<Vec<(usize, f64)>> {
    let mut out: Vec<Vec<(usize, f64)>> = Vec::new();
    let mut current: Vec<(usize, f64)> = Vec::new();
    for (v, p) in positions.iter().enumerate() {
        let Some(u) = *p else { continue };
        let joins = current.last().is_some_and(|&(lv, lu)| {
            v - lv <= PIECE_GAP_ROWS + 1 && (u - lu).abs() <= PIECE_JUMP_PX
        });
        if !joins && !current.is_empty() {
            out.push(std::mem::take(&mut current));
        }
        current.push((v, u));
    }
    out.push(current);
    out.retain(|piece| piece.len() >= MIN_PIECE_ROWS);
    out
}

/// The least-squares quadratic through `points` (row, position) in `t = (row - at) / h`,
/// solved by SVD: its coefficients, constant first. `None` with fewer than 6 points.
fn quadratic_about(points: &[(usize, f64)], at: usize) -> Option<[f64; 3]> {
    if points.len() < 6 {
        return None;
    }
    let design = DMatrix::from_fn(points.len(), 3, |i, j| {
        offset(points[i].0, at).powi(j as i32)
    });
    let target = DVector::from_iterator(points.len(), points.iter().map(|p| p.1));
    let c = design.svd(true, true).solve(&target, 1e-12).unwrap();
    Some([c[0], c[1], c[2]])
}

/// Row `v`'s offset from row `at`, in units of [`SMOOTH_HALF_ROWS`].
fn offset(v: usize, at: usize) -> f64 {
    (v as f64 - at as f64) / SMOOTH_HALF_ROWS
}

/// The local quadratic fit of `points` at each of `rows`: the points within
/// [`SMOOTH_HALF_ROWS`] rows, fitted, those more than 2 px off that fit dropped, fitted again.
fn local_fit(points: &[(usize, f64)], rows: &[usize]) -> Vec<Option<f64>> {
    rows.iter()
        .map(|&v| {
            let near: Vec<(usize, f64)> = points
                .iter()
                .copied()
                .filter(|&(w, _)| offset(w, v).abs() <= 1.0)
                .collect();
            let [a, b, c] = quadratic_about(&near, v)?;
            let kept: Vec<(usize, f64)> = near
                .into_iter()
                .filter(|&(w, u)| {
                    let t = offset(w, v);
                    (u - (a + b * t + c * t * t)).abs() <= 2.0
                })
                .collect();
            quadratic_about(&kept, v).map(|c| c[0])
        })
        .collect()
}

/// The line: its rows, the piece each belongs to, and its reference position in each.
struct Reference {
    rows: Vec<usize>,
    pieces: Vec<usize>,
    positions: Vec<f64>,
}

fn reference(laser: &Path, off: &Path) -> Reference {
    let (mut rows, mut pieces_of_rows, mut positions) = (Vec::new(), Vec::new(), Vec::new());
    for (index, piece) in pieces(&reference_positions(laser, off))
        .into_iter()
        .enumerate()
    {
        let (first, last) = (piece[0].0, piece[piece.len() - 1].0);
        let piece_rows: Vec<usize> = (first..=last).collect();
        for (v, fit) in piece_rows.iter().zip(local_fit(&piece, &piece_rows)) {
            if let Some(u) = fit {
                rows.push(*v);
                pieces_of_rows.push(index);
                positions.push(u);
            }
        }
    }
    Reference {
        rows,
        pieces: pieces_of_rows,
        positions,
    }
}

/// How a method's points (one per image row, `None`: no point) sit on the line.
#[derive(Debug)]
struct Score {
    /// The line's rows with a point on it.
    on_rate: f64,
    /// The points given in the line's rows that are off it.
    off_rate: f64,
    /// RMS distance of the on-line points from their own local fit (px).
    scatter: f64,
}

fn score(points: &[Option<f64>], line: &Reference) -> Score {
    // The on-line points of each piece.
    let mut on: Vec<Vec<(usize, f64)>> = vec![Vec::new(); line.pieces.last().map_or(0, |p| p + 1)];
    let mut off = 0usize;
    for ((&v, &piece), &reference) in line.rows.iter().zip(&line.pieces).zip(&line.positions) {
        match points[v] {
            Some(u) if (u - reference).abs() <= ON_LINE_PX => on[piece].push((v, u)),
            Some(_) => off += 1,
            None => {}
        }
    }
    // The scatter: each on-line point's distance from the local fit of its piece's points.
    let mut residuals = Vec::new();
    for points in &on {
        let rows: Vec<usize> = points.iter().map(|p| p.0).collect();
        for (&(_, u), fit) in points.iter().zip(local_fit(points, &rows)) {
            residuals.extend(fit.map(|f| u - f));
        }
    }
    let hits: usize = on.iter().map(Vec::len).sum();
    Score {
        on_rate: hits as f64 / line.rows.len() as f64,
        off_rate: off as f64 / (hits + off).max(1) as f64,
        scatter: (residuals.iter().map(|r| r * r).sum::<f64>() / residuals.len() as f64).sqrt(),
    }
}

/// The per-row argmax of `profiles` (OpenCV's `argmax` along each row).
fn argmax_points(profiles: &[Vec<f64>]) -> Vec<Option<f64>> {
    profiles.iter().map(|p| Some(argmax(p) as f64)).collect()
}

/// The profiles a detector sees: `channel`, less the laser-off frame's when given.
fn detector_profiles(laser: &Path, channel: Channel, off: Option<&Path>) -> Vec<Vec<f64>> {
    let read = |path: &Path| -> Vec<Vec<f64>> {
        read_rows(path, channel, &RowSpec::All, 0)
            .unwrap()
            .rows
            .into_iter()
            .map(|(_, row)| row.unwrap())
            .collect()
    };
    let on = read(laser);
    match off {
        None => on,
        Some(off) => on
            .iter()
            .zip(read(off))
            .map(|(a, b)| a.iter().zip(b).map(|(x, y)| x - y).collect())
            .collect(),
    }
}

fn points(records: &[RowRecord]) -> Vec<Option<f64>> {
    assert!(records.iter().all(|r| r.status != RowStatus::Error));
    records
        .iter()
        .map(|r| r.peaks.first().map(|p| p.location))
        .collect()
}

/// The scatter goal: at most this fraction of the argmax's.
const SCATTER_RATIO: f64 = 0.7;

/// Scores `gauss-fit` (and, for the figures, the other methods) on one scene, with or without
/// its laser-off frame, beside the argmax of the same profiles; returns gauss-fit's score and
/// the argmax's.
fn run(scene: &str, laser: &Path, off: &Path, channel: Channel, subtract: bool) -> (Score, Score) {
    let line = reference(laser, off);
    let background = subtract.then_some(off);
    let baseline = score(
        &argmax_points(&detector_profiles(laser, channel, background)),
        &line,
    );
    let red_argmax = score(&argmax_points(&profiles(laser, [1.0, 0.0, 0.0])), &line);
    let case = format!("{channel}{}", if subtract { " - laser-off" } else { "" });
    println!("{scene}, red argmax: {red_argmax:?}");
    println!("{scene}, {case}, argmax: {baseline:?}");
    let frame = background.map(|f| Background::Frame(f.to_path_buf()));
    let mut gauss_fit = None;
    for method in [
        Method::GaussFit,
        Method::Com,
        Method::Ni,
        Method::Parabolic3,
    ] {
        let records = detect_file(laser, &options(method, channel, frame.clone()));
        let found = score(&points(&records), &line);
        println!("{scene}, {case}, {}: {found:?}", method.name());
        gauss_fit.get_or_insert(found);
    }
    (gauss_fit.unwrap(), baseline)
}

/// Asserts the goals on `found` against the argmax's `baseline`.
fn assert_goals(case: &str, found: &Score, baseline: &Score) {
    assert!(found.on_rate >= 0.98, "{case}: {found:?}");
    assert!(found.off_rate <= 0.01, "{case}: {found:?}");
    assert!(
        found.scatter <= SCATTER_RATIO * baseline.scatter,
        "{case}: {found:?} against the argmax's {baseline:?}"
    );
}

#[test]
fn the_reference_line_covers_the_photographs() {
    for (name, laser, off) in scenes() {
        let line = reference(&laser, &off);
        let rows = image::image_dimensions(&laser).unwrap().1 as usize;
        println!("{name}: the line in {} of {rows} rows", line.rows.len());
        // The line crosses the board from top to bottom, and the card above, across and below
        // the wood: most rows hold it (faint rows on the black squares are gaps).
        assert!(
            line.rows.len() >= rows * 4 / 5,
            "{name}: {}",
            line.rows.len()
        );
    }
}

/// The goals with the laser-off frame: gauss-fit on red less the frame (the colour
/// difference less the frame printed beside it).
fn goals_with_the_laser_off_frame((name, laser, off): (&str, PathBuf, PathBuf)) {
    let _ = run(name, &laser, &off, RED_DIFFERENCE, true);
    let (found, baseline) = run(name, &laser, &off, Channel::Red, true);
    assert_goals(name, &found, &baseline);
}

/// The goals without it: gauss-fit on `red-line` (`r-(g+b)/2` printed beside it).
fn goals_without_a_laser_off_frame((name, laser, off): (&str, PathBuf, PathBuf)) {
    let _ = run(name, &laser, &off, RED_DIFFERENCE, false);
    let (found, baseline) = run(name, &laser, &off, Channel::RedLine, false);
    assert_goals(name, &found, &baseline);
}

#[test]
fn board_with_the_laser_off_frame() {
    let [board, _] = scenes();
    goals_with_the_laser_off_frame(board);
}

/// Where the line, dim on black ink, runs beside a narrow white gap, the gap's edge was the
/// peak of the `red-line` channel in every method (98.5 % found, 1.5 % off); the channel's cap
/// on the top-hat in a red run's weak ends (`TAIL_RATIO` in `src/red_line.rs`) keeps it below
/// the line.
#[test]
fn board_without_a_laser_off_frame() {
    let [board, _] = scenes();
    goals_without_a_laser_off_frame(board);
}

#[test]
fn wood_with_the_laser_off_frame() {
    let [_, wood] = scenes();
    goals_with_the_laser_off_frame(wood);
}

/// Its two-pixel rows (the line's flank cut by the channel's gate) are what `gauss-fit`'s
/// settled fits of under-sampled stripes are for (`FitRules::Row` in `src/fit.rs`): before
/// them, 7 rows' fits ran out of iterations and the rows gave far dimmer peaks off the line
/// (98.5 % found, 1.46 % off).
#[test]
fn wood_without_a_laser_off_frame() {
    let [_, wood] = scenes();
    goals_without_a_laser_off_frame(wood);
}

/// Per-image pairing in a batch (`{stem/_laser/_off}.{ext}`) subtracts the same frames as
/// naming each frame: the same records, in input order.
#[test]
fn a_batch_pairs_each_photograph_with_its_own_laser_off_frame() {
    let pattern: BackgroundPattern = "{stem/_laser/_off}.{ext}".parse().unwrap();
    let paths: Vec<PathBuf> = scenes().into_iter().map(|(_, laser, _)| laser).collect();
    let paired = options(
        Method::GaussFit,
        Channel::Red,
        Some(Background::Pattern(pattern)),
    );
    let mut batch: Vec<Vec<RowRecord>> = Vec::new();
    detect_batch(&paths, &paired, 2, |index, records| {
        assert_eq!(index, batch.len());
        batch.push(records);
        Ok::<(), laserprof_peak::PeakError>(())
    })
    .unwrap();
    for ((_, laser, off), records) in scenes().into_iter().zip(&batch) {
        let single = detect_file(
            &laser,
            &options(Method::GaussFit, Channel::Red, Some(Background::Frame(off))),
        );
        assert_eq!(records, &single);
        assert!(records.iter().filter(|r| r.status == RowStatus::Ok).count() > 400);
    }
}

/// With `--select all`, `gauss-fit` lists each stripe of a row once and in order of location:
/// on these photographs speckle splits the line's top into several local maxima, and on the
/// textured paper and wood the wide windows of many candidates hold the line, so their fits
/// walked to it (before one peak per stripe, 40-80 % of the rows listed the line two or more
/// times, up to the same location to the bit, and a third or more were out of order).
#[test]
fn every_peak_of_a_row_is_a_stripe_of_its_own_and_in_order() {
    for (name, laser, _) in scenes() {
        for channel in [Channel::Red, RED_DIFFERENCE, Channel::RedLine] {
            let mut peak_options = options(Method::GaussFit, channel, None);
            peak_options.detector.selection = laserprof_peak::Selection::All;
            let records = detect_file(&laser, &peak_options);
            let mut peaks = 0;
            for record in &records {
                let at: Vec<f64> = record.peaks.iter().map(|p| p.location).collect();
                assert_eq!(record.peaks_found, at.len(), "{name} {channel} {record:?}");
                for pair in at.windows(2) {
                    assert!(
                        pair[1] - pair[0] >= 1.0,
                        "{name} {channel} row {:?}: {at:?}",
                        record.row
                    );
                }
                peaks += at.len();
            }
            println!(
                "{name}, {channel}, gauss-fit, every peak: {peaks} in {} rows",
                records.len()
            );
        }
    }
}
