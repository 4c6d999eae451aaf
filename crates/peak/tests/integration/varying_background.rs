//! Accuracy on stripes from a generator written here, independent of laserprof-sim: the
//! pixel-integrated Gaussian by composite Simpson quadrature (no erf), on a background that
//! varies across the stripe (slope and curvature), with 8-bit rounding, Gaussian read noise and
//! clipping. The Cramér–Rao bound is computed from the Fisher information of this model over
//! the whole row, every parameter unknown.
//!
//! The table of every method:
//! `cargo test -p laserprof-peak --test integration varying_background:: -- --ignored --nocapture`

#![allow(clippy::unwrap_used)] // Test code: a failed unwrap is a failed test.

use laserprof_peak::{DetectorOptions, Method, detect};
use nalgebra::DMatrix;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Samples per row.
const ROW: usize = 64;
/// Simpson panels per pixel: the quadrature error is below 1e-9 of the peak for sigma >= 1.
const PANELS: usize = 32;
/// Background of every row: level, slope (DN/px) and curvature (DN/px^2) about the stripe.
const LEVEL: f64 = 30.0;
const SLOPE: f64 = 0.25;
const CURVATURE: f64 = 0.005;
/// The 8-bit noise case: read noise (DN), beam height, width.
const NOISE: f64 = 3.0;
const HEIGHT: f64 = 200.0;

/// The beam `exp(-x^2 / (2 sigma^2))` integrated over `[offset - 0.5, offset + 0.5]` by
/// composite Simpson.
fn pixel(offset: f64, sigma: f64) -> f64 {
    let h = 1.0 / PANELS as f64;
    let f = |x: f64| (-x * x / (2.0 * sigma * sigma)).exp();
    let mut sum = f(offset - 0.5) + f(offset + 0.5);
    for k in 1..PANELS {
        let x = offset - 0.5 + k as f64 * h;
        sum += if k % 2 == 1 { 4.0 } else { 2.0 } * f(x);
    }
    sum * h / 3.0
}

/// The background at sample `i` for a stripe centred at `centre`; `sign` flips slope and
/// curvature.
fn background(i: usize, centre: f64, sign: f64) -> f64 {
    let d = i as f64 - centre;
    LEVEL + sign * (SLOPE * d + CURVATURE * d * d)
}

/// A noise-free row.
fn clean_row(centre: f64, sigma: f64, height: f64, sign: f64) -> Vec<f64> {
    (0..ROW)
        .map(|i| background(i, centre, sign) + height * pixel(i as f64 - centre, sigma))
        .collect()
}

fn options(method: Method, saturation: Option<f64>) -> DetectorOptions {
    DetectorOptions {
        method,
        width: 5,
        threshold: Some(LEVEL + 40.0),
        saturation,
        ..DetectorOptions::default()
    }
}

/// Largest |error| over centres 31.5..32.5 in steps of 0.05 px and both background signs,
/// noise-free and unquantised (16-bit-like).
fn max_bias(method: Method, sigma: f64) -> f64 {
    let mut worst: f64 = 0.0;
    for sign in [1.0, -1.0] {
        for k in 0..=20 {
            let centre = 31.5 + 0.05 * f64::from(k);
            let found = detect(
                &clean_row(centre, sigma, HEIGHT, sign),
                &options(method, None),
            )
            .unwrap();
            assert_eq!(found.peaks.len(), 1, "{method} sigma {sigma} at {centre}");
            worst = worst.max((found.peaks[0].location - centre).abs());
        }
    }
    worst
}

/// RMS error over `trials` noisy 8-bit rows (rounded, clipped to 0..=255), centres spread
/// over a pixel, background signs alternating.
fn noisy_rms(method: Method, height: f64, trials: usize, seed: u64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, NOISE).unwrap();
    let saturation = (height > 255.0).then_some(255.0);
    let mut sum_sq = 0.0;
    for t in 0..trials {
        let centre = 32.0 + (t as f64 * 0.618_034).fract() - 0.5;
        let sign = if t % 2 == 0 { 1.0 } else { -1.0 };
        let y: Vec<f64> = clean_row(centre, 2.0, height, sign)
            .into_iter()
            .map(|v| (v + noise.sample(&mut rng)).round().clamp(0.0, 255.0))
            .collect();
        let found = detect(&y, &options(method, saturation)).unwrap();
        let e = found.peaks.first().map_or(1.0, |p| p.location - centre);
        sum_sq += e * e;
    }
    (sum_sq / trials as f64).sqrt()
}

/// The Cramér–Rao bound of the centre for this model over the whole row: the Fisher
/// information `J^T J / sigma_n^2` of `(x0, s, h, b0, b1, b2)` by finite differences of the
/// generator, inverted through the QR factor of `J`; `sigma_n^2` is the read noise plus the
/// rounding's 1/12 DN^2.
fn cramer_rao(centre: f64, sigma: f64, height: f64, sign: f64) -> f64 {
    let model = |p: &[f64; 6]| -> Vec<f64> {
        (0..ROW)
            .map(|i| {
                let d = i as f64 - centre;
                p[2] * pixel(i as f64 - p[0], p[1]) + p[3] + p[4] * d + p[5] * d * d
            })
            .collect()
    };
    let p0 = [centre, sigma, height, LEVEL, sign * SLOPE, sign * CURVATURE];
    let mut j = DMatrix::zeros(ROW, 6);
    for k in 0..6 {
        let step = 1e-5 * p0[k].abs().max(1e-2);
        let (mut up, mut down) = (p0, p0);
        up[k] += step;
        down[k] -= step;
        let (mu, md) = (model(&up), model(&down));
        for i in 0..ROW {
            j[(i, k)] = (mu[i] - md[i]) / (2.0 * step);
        }
    }
    let r = j.qr().r();
    let r_inv = r.try_inverse().unwrap();
    // (J^T J)^-1 = R^-1 R^-T: the (0, 0) entry is the squared norm of R^-1's first row.
    let variance = r_inv.row(0).norm_squared();
    (variance * (NOISE * NOISE + 1.0 / 12.0)).sqrt()
}

/// The bound averaged (in variance) over the centres and signs the noisy trials use.
fn mean_cramer_rao(height: f64) -> f64 {
    let variances: Vec<f64> = (0..20)
        .map(|t| {
            let centre = 32.0 + (t as f64 * 0.618_034).fract() - 0.5;
            let sign = if t % 2 == 0 { 1.0 } else { -1.0 };
            cramer_rao(centre, 2.0, height, sign).powi(2)
        })
        .collect();
    (variances.iter().sum::<f64>() / variances.len() as f64).sqrt()
}

#[test]
#[ignore = "prints the accuracy table of every method; run with --ignored --nocapture"]
fn print_accuracy_table() {
    let crb = mean_cramer_rao(HEIGHT);
    println!("CRB sigma 2, A {HEIGHT}, noise {NOISE}: {crb:.5} px");
    println!(
        "| method | max bias sigma 1 | 1.5 | 2 | 3 | RMS / CRB (sigma 2, A 200, noise 3) | RMS saturated (A 400) |"
    );
    println!("|---|---|---|---|---|---|---|");
    for method in Method::ALL {
        let biases: Vec<String> = [1.0, 1.5, 2.0, 3.0]
            .iter()
            .map(|&s| match max_bias(method, s) {
                b if b >= 1e-4 => format!("{b:.4}"),
                b => format!("{b:.1e}"),
            })
            .collect();
        let rms = noisy_rms(method, HEIGHT, 4000, 7);
        let saturated = noisy_rms(method, 400.0, 4000, 8);
        println!(
            "| {method} | {} | {:.3} | {saturated:.4} |",
            biases.join(" | "),
            rms / crb
        );
    }
}

#[test]
fn gauss_fit_bias_is_within_five_thousandths_of_a_pixel_on_varying_backgrounds() {
    for sigma in [1.0, 1.5, 2.0, 3.0] {
        let bias = max_bias(Method::GaussFit, sigma);
        assert!(bias <= 0.005, "sigma {sigma}: {bias}");
    }
    // The constant-background methods are not: the slope moves them by more.
    assert!(max_bias(Method::Gauss3, 2.0) > 0.005);
}

#[test]
fn gauss_fit_noise_is_within_ten_percent_of_the_cramer_rao_bound() {
    // 3000 trials: the RMS estimate's relative standard error is about 1/sqrt(6000) = 1.3%.
    let crb = mean_cramer_rao(HEIGHT);
    let rms = noisy_rms(Method::GaussFit, HEIGHT, 3000, 20_261_216);
    assert!(rms <= 1.1 * crb, "rms {rms} vs CRB {crb}");
    // No unbiased estimator beats the bound by more than sampling error.
    assert!(rms >= 0.95 * crb, "rms {rms} vs CRB {crb}");
}

#[test]
fn gauss_fit_locates_saturated_stripes_within_three_hundredths_of_a_pixel() {
    // Amplitude 400 clipped at 255: about five samples of the top are clipped.
    let rms = noisy_rms(Method::GaussFit, 400.0, 2000, 20_261_217);
    assert!(rms <= 0.03, "rms {rms}");
}
