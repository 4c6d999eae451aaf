//! Criterion bench: the cost per row of `gauss-fit`'s own Levenberg–Marquardt (Householder QR
//! of the window's Jacobian, one buffer per fit) against the workspace's general solver,
//! `laserprof_stats::nls`, on the same pixel-integrated Gaussian rows, the same model
//! (quadratic background over +-5 sigma), window and starting point.
//!
//! `cargo bench -p laserprof-peak --bench gauss_fit -- --warm-up-time 1 --measurement-time 3`
//!
//! Each iteration fits every row of the batch; divide by [`ROWS`] for the time per row. The
//! `specialised` case is the detector as the tools run it (candidate search, start, fit); the
//! `stats_nls` case repeats the same start and window and fits with
//! `laserprof_stats::nls::levenberg_marquardt`, so the difference is the solver's.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Bench setup: a failed unwrap is a failed bench.

use std::f64::consts::{PI, SQRT_2};
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use laserprof_peak::{DetectorOptions, Method, Selection, detect};
use laserprof_sim::stripes::stripe_profile;
use laserprof_stats::nls::{Evaluation, NlsOptions, levenberg_marquardt};
use libm::erf;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Rows per batch.
const ROWS: usize = 64;
/// Samples per row: a stripe of sigma 2 px with room for its window on both sides.
const ROW_LEN: usize = 64;

/// Noisy rows (read noise 2 DN) of a sigma-2 px stripe of amplitude 200 on 10 DN, centres spread
/// over a pixel.
fn rows() -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let noise = Normal::new(0.0, 2.0).unwrap();
    (0..ROWS)
        .map(|k| {
            let centre = 31.0 + k as f64 / ROWS as f64;
            let mut row = stripe_profile(ROW_LEN, centre, 2.0, 200.0, 10.0).unwrap();
            row.iter_mut().for_each(|v| *v += noise.sample(&mut rng));
            row
        })
        .collect()
}

/// The same model as `gauss-fit`: the beam integrated over pixel `i`, and its derivatives in
/// `x0` and `s`, per unit height.
fn pixel_integral(i: f64, x0: f64, s: f64) -> (f64, f64, f64) {
    let zp = (i + 0.5 - x0) / s;
    let zm = (i - 0.5 - x0) / s;
    let g = s * (PI / 2.0).sqrt() * (erf(zp / SQRT_2) - erf(zm / SQRT_2));
    let ep = (-0.5 * zp * zp).exp();
    let em = (-0.5 * zm * zm).exp();
    (g, em - ep, zm * em - zp * ep + g / s)
}

/// `gauss-fit`'s start (the interpolated half-maximum crossings around the highest sample),
/// window (+-5 start widths) and model (a quadratic background over the window), then
/// `laserprof_stats::nls`: the centre found.
fn nls_fit(y: &[f64]) -> f64 {
    let n = y.len();
    let c = (0..n).max_by(|&a, &b| y[a].total_cmp(&y[b])).unwrap();
    let reach = 64.min(n);
    let lo = c.saturating_sub(reach);
    let hi = (c + reach).min(n - 1);
    let floor = y[lo..=hi].iter().copied().fold(f64::INFINITY, f64::min);
    let half = 0.5 * (y[c] + floor);
    let (mut left, mut right) = (c, c);
    while left > lo && y[left - 1] > half {
        left -= 1;
    }
    while right < hi && y[right + 1] > half {
        right += 1;
    }
    let x_left = left as f64 - (y[left] - half) / (y[left] - y[left - 1]);
    let x_right = right as f64 + (y[right] - half) / (y[right] - y[right + 1]);
    let sigma = (x_right - x_left) / (8.0 * std::f64::consts::LN_2).sqrt();
    let s0 = (sigma * sigma - 1.0 / 12.0).max(0.25).sqrt();
    let half_window = (5.0 * s0).ceil() as usize;
    let scale = 1.0 / half_window as f64;
    let xs: Vec<f64> = (c - half_window..=c + half_window)
        .map(|i| i as f64)
        .collect();
    let ys: Vec<f64> = xs.iter().map(|&x| y[x as usize]).collect();
    let (first, last) = (ys[0], ys[ys.len() - 1]);
    let slope = (last - first) / 2.0;
    let b0 = 0.5 * (first + last);
    let x0 = 0.5 * (x_left + x_right);
    let h0 = (y[c] - b0) / pixel_integral(c as f64, x0, s0).0;
    let start = [x0, s0, h0, b0, slope, 0.0];
    let fit = levenberg_marquardt(&start, &NlsOptions::default(), |p| {
        let mut e = Evaluation::zeros(xs.len(), 6);
        for (k, (&x, &yk)) in xs.iter().zip(&ys).enumerate() {
            let (g, d_x0, d_s) = pixel_integral(x, p[0], p[1]);
            let u = (x - c as f64) * scale;
            e.residuals[k] = p[2] * g + p[3] + p[4] * u + p[5] * u * u - yk;
            e.jacobian[6 * k..6 * k + 6].copy_from_slice(&[
                p[2] * d_x0,
                p[2] * d_s,
                g,
                1.0,
                u,
                u * u,
            ]);
        }
        Ok::<_, laserprof_stats::StatsError>(e)
    })
    .expect("the fit converges on a clean stripe");
    fit.params[0]
}

fn specialised_fit(y: &[f64], options: &DetectorOptions) -> f64 {
    detect(y, options).unwrap().peaks[0].location
}

fn solvers(c: &mut Criterion) {
    let rows = rows();
    let options = DetectorOptions {
        method: Method::GaussFit,
        selection: Selection::MaxAmplitude,
        threshold: Some(40.0),
        ..DetectorOptions::default()
    };
    // One candidate per row (so one fit each), and both solvers find the same minimum.
    for row in &rows {
        assert_eq!(detect(row, &options).unwrap().peaks_found, 1);
        let (a, b) = (specialised_fit(row, &options), nls_fit(row));
        assert!((a - b).abs() < 1e-6, "specialised {a} vs nls {b}");
    }
    let mut group = c.benchmark_group(format!("gauss_fit_{ROWS}_rows"));
    group.bench_function("specialised", |b| {
        b.iter(|| {
            rows.iter()
                .map(|row| specialised_fit(black_box(row), &options))
                .sum::<f64>()
        })
    });
    group.bench_function("stats_nls", |b| {
        b.iter(|| rows.iter().map(|row| nls_fit(black_box(row))).sum::<f64>())
    });
    group.finish();
}

criterion_group!(benches, solvers);
criterion_main!(benches);
