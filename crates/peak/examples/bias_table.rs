//! Prints the bias and noise tables of BENCHMARKS.md (`## laserprof-peak`).
//!
//! `cargo run --release -p laserprof-peak --example bias_table`
//!
//! Bias: max |location - truth| over 51 sub-pixel offsets 0, 0.01, ..., 0.5 (the bias is odd in
//! the offset) on noise-free pixel-integrated Gaussians (laserprof-sim's `stripe_profile`),
//! amplitude 200, background 10, threshold 30. Noise: RMS error over seeded trials at sigma 2,
//! amplitude 200, noise 3 DN, rounded to 8 bits, against the Cramér–Rao bound.

#![allow(clippy::unwrap_used)] // A study, not library code: a failed unwrap is a failed study.

use laserprof_peak::{DetectorOptions, Method, detect};
use laserprof_sim::stripes::stripe_profile;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn methods() -> Vec<(String, DetectorOptions)> {
    let base = DetectorOptions {
        threshold: Some(30.0),
        saturation: Some(255.0),
        ..DetectorOptions::default()
    };
    let mut out: Vec<(String, DetectorOptions)> = [3, 5, 7, 9, 11]
        .into_iter()
        .map(|width| {
            (
                format!("ni, width {width}"),
                DetectorOptions {
                    width,
                    fallback: false,
                    ..base.clone()
                },
            )
        })
        .collect();
    for method in Method::ALL.into_iter().filter(|m| *m != Method::Ni) {
        out.push((
            method.name().to_string(),
            DetectorOptions {
                method,
                ..base.clone()
            },
        ));
    }
    out
}

/// Max |bias| of `opts` on `profile(centre)`; `None` when some offset finds no single peak.
fn max_bias(profile: &dyn Fn(f64) -> Vec<f64>, opts: &DetectorOptions) -> Option<f64> {
    let mut worst: f64 = 0.0;
    for k in 0..=50 {
        let centre = 64.0 + 0.01 * f64::from(k);
        let found = detect(&profile(centre), opts).unwrap();
        if found.peaks.len() != 1 {
            return None;
        }
        worst = worst.max((found.peaks[0].location - centre).abs());
    }
    Some(worst)
}

fn cell(v: Option<f64>) -> String {
    v.map_or("no peak".to_string(), |b| {
        if b < 1e-4 {
            format!("{b:.1e}")
        } else {
            format!("{b:.4}")
        }
    })
}

fn main() {
    let sigmas = [1.0, 1.5, 2.0, 3.0];
    println!(
        "| method | sigma 1 | sigma 1.5 | sigma 2 | sigma 3 | saturated (sigma 2, A 600, clip 255) |"
    );
    println!("|---|---|---|---|---|---|");
    for (name, opts) in methods() {
        let mut row = format!("| {name} |");
        for sigma in sigmas {
            let profile = move |c: f64| stripe_profile(128, c, sigma, 200.0, 10.0).unwrap();
            row.push_str(&format!(" {} |", cell(max_bias(&profile, &opts))));
        }
        let clipped = |c: f64| -> Vec<f64> {
            stripe_profile(128, c, 2.0, 600.0, 10.0)
                .unwrap()
                .into_iter()
                .map(|v| v.min(255.0))
                .collect()
        };
        row.push_str(&format!(" {} |", cell(max_bias(&clipped, &opts))));
        println!("{row}");
    }

    // Noise: sigma 2, amplitude 200, background 10, noise 3 DN, 8-bit.
    let (sigma, amplitude, noise) = (2.0, 200.0, 3.0);
    let crb = (2.0 * sigma * noise * noise / (std::f64::consts::PI.sqrt() * amplitude * amplitude))
        .sqrt();
    // The bound of the pixel-integrated profile itself: Fisher information sum (dm/dx0)^2 / noise^2.
    let e = 1e-5;
    let up = stripe_profile(128, 64.0 + e, sigma, amplitude, 10.0).unwrap();
    let down = stripe_profile(128, 64.0 - e, sigma, amplitude, 10.0).unwrap();
    let info: f64 = up
        .iter()
        .zip(&down)
        .map(|(a, b)| ((a - b) / (2.0 * e)).powi(2))
        .sum::<f64>()
        / (noise * noise);
    let crb_integrated = info.powf(-0.5);
    let trials = 4000;
    println!();
    println!(
        "Cramér–Rao bound (Hagen et al. 2007): {crb:.5} px; of the pixel-integrated profile: {crb_integrated:.5} px; {trials} trials"
    );
    println!();
    println!("| method | RMS error (px) | RMS / CRB | mean error (px) |");
    println!("|---|---|---|---|");
    let normal = Normal::new(0.0, noise).unwrap();
    for (name, opts) in methods() {
        let mut rng = ChaCha8Rng::seed_from_u64(2026);
        let (mut sum, mut sum_sq, mut n) = (0.0, 0.0, 0usize);
        for t in 0..trials {
            let centre = 64.0 + (f64::from(t) * 0.618_034).fract() - 0.5;
            let y: Vec<f64> = stripe_profile(128, centre, sigma, amplitude, 10.0)
                .unwrap()
                .into_iter()
                .map(|v| (v + normal.sample(&mut rng)).round().clamp(0.0, 255.0))
                .collect();
            let found = detect(&y, &opts).unwrap();
            if let Some(p) = found.peaks.first() {
                let err = p.location - centre;
                sum += err;
                sum_sq += err * err;
                n += 1;
            }
        }
        let rms = (sum_sq / n as f64).sqrt();
        let missed = trials as usize - n;
        let note = if missed > 0 {
            format!(" ({missed} trials without a peak)")
        } else {
            String::new()
        };
        println!(
            "| {name} | {rms:.5} | {:.3} | {:+.5}{note} |",
            rms / crb,
            sum / n as f64
        );
    }
}
