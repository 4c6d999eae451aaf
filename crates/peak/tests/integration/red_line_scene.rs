//! The `red-line` channel on a scene made by a generator that is not its model: a red line
//! laser that clips the red at its core and bleeds into green and blue there, colour stored at
//! half the horizontal resolution (4:2:2: each pixel pair shares its chroma, as webcams store
//! it), on bluish white paper with a warm wall along the left edge and a little noise. The
//! truth is the beam's centre in each row; the old way without a laser-off frame
//! (`gauss-fit` on `r-(g+b)/2`) is scored beside it.
//!
//! The figures: `cargo test -p laserprof-peak --test integration red_line_scene:: -- --nocapture`

#![allow(clippy::unwrap_used)] // Test code: a failed unwrap is a failed test.

use std::path::Path;

use laserprof_peak::{Channel, DetectorOptions, Method, PeakOptions, RowSpec, detect_file};

const WIDTH: usize = 240;
const HEIGHT: usize = 80;

/// The beam's centre in row `v`: a gently slanted, slightly curved line.
fn centre(v: usize) -> f64 {
    let t = v as f64;
    120.3 + 0.37 * t - 0.002 * t * t
}

/// A small deterministic noise in -2..=2 DN.
fn noise(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    ((*seed >> 33) % 5) as f64 - 2.0
}

/// Renders the scene into `path` (8-bit RGB PNG).
fn render(path: &Path) {
    let mut seed = 7;
    let mut pixels = vec![0u8; WIDTH * HEIGHT * 3];
    for v in 0..HEIGHT {
        // Full-resolution colour before the camera's clipping and chroma subsampling.
        let mut row: Vec<[f64; 3]> = (0..WIDTH)
            .map(|u| {
                let x = u as f64;
                // Bluish paper; a warm wall fading out over the first 20 columns.
                let warm = 14.0 * (-x / 8.0).exp();
                let mut rgb = [172.0 + warm, 182.0 + 0.3 * warm, 194.0 - warm];
                // The laser: a wide red beam, and a narrower white-ish core that bleeds into
                // green and blue (on a camera's sensor, a red laser this bright does).
                let d = x - centre(v);
                let beam = (-d * d / (2.0 * 1.8 * 1.8)).exp();
                let core = (-d * d / (2.0 * 1.1 * 1.1)).exp();
                rgb[0] += 260.0 * beam;
                rgb[1] += 70.0 * core;
                rgb[2] += 60.0 * core;
                rgb
            })
            .collect();
        for rgb in &mut row {
            for c in rgb.iter_mut() {
                *c = (*c + noise(&mut seed)).clamp(0.0, 255.0);
            }
        }
        // 4:2:2: luma per pixel, chroma (BT.601) averaged over each pixel pair.
        for pair in row.chunks_mut(2) {
            let ycc: Vec<[f64; 3]> = pair.iter().map(|p| to_ycc(*p)).collect();
            let cb = ycc.iter().map(|p| p[1]).sum::<f64>() / ycc.len() as f64;
            let cr = ycc.iter().map(|p| p[2]).sum::<f64>() / ycc.len() as f64;
            for (p, y) in pair.iter_mut().zip(&ycc) {
                *p = from_ycc([y[0], cb, cr]);
            }
        }
        for (u, rgb) in row.iter().enumerate() {
            for c in 0..3 {
                pixels[(v * WIDTH + u) * 3 + c] = rgb[c].round().clamp(0.0, 255.0) as u8;
            }
        }
    }
    image::RgbImage::from_raw(WIDTH as u32, HEIGHT as u32, pixels)
        .unwrap()
        .save(path)
        .unwrap();
}

fn to_ycc([r, g, b]: [f64; 3]) -> [f64; 3] {
    let y = 0.299 * r + 0.587 * g + 0.114 * b;
    [y, 0.564 * (b - y), 0.713 * (r - y)]
}

fn from_ycc([y, cb, cr]: [f64; 3]) -> [f64; 3] {
    let r = y + cr / 0.713;
    let b = y + cb / 0.564;
    [r, (y - 0.299 * r - 0.114 * b) / 0.587, b]
}

/// Found rate (a point within 1 px of the truth), mean error and RMS error of those found.
fn score(path: &Path, channel: Channel, method: Method) -> (f64, f64, f64) {
    let options = PeakOptions {
        detector: DetectorOptions {
            method,
            ..DetectorOptions::default()
        },
        channel,
        rows: RowSpec::All,
        ..PeakOptions::default()
    };
    let errors: Vec<f64> = detect_file(path, &options)
        .iter()
        .filter_map(|r| {
            let v = r.row.unwrap();
            r.peaks
                .first()
                .map(|p| p.location - centre(v))
                .filter(|e| e.abs() <= 1.0)
        })
        .collect();
    let n = errors.len().max(1) as f64;
    let bias = errors.iter().sum::<f64>() / n;
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
    (errors.len() as f64 / HEIGHT as f64, bias, rms)
}

#[test]
fn red_line_finds_a_clipped_white_cored_line_on_bluish_paper_where_the_colour_difference_fails() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scene.png");
    render(&path);
    let red_difference = Channel::Weighted([1.0, -0.5, -0.5]);
    for method in [Method::GaussFit, Method::Com, Method::Parabolic3] {
        for channel in [Channel::RedLine, red_difference] {
            let (found, bias, rms) = score(&path, channel, method);
            println!(
                "{channel}, {}: found {found:.3}, bias {bias:+.3} px, RMS {rms:.3} px",
                method.name()
            );
        }
    }
    let (found, bias, rms) = score(&path, Channel::RedLine, Method::GaussFit);
    assert!(found >= 0.98, "{found}");
    assert!(bias.abs() <= 0.1 && rms <= 0.2, "{bias} {rms}");
    let (old_found, ..) = score(&path, red_difference, Method::GaussFit);
    assert!(old_found < 0.9, "{old_found}");
}
