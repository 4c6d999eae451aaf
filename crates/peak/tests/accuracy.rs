//! Accuracy of the detectors against laserprof-sim's pixel-integrated Gaussian stripes.

#![allow(clippy::unwrap_used)] // Test code: a failed unwrap is a failed test.

use laserprof_peak::{DetectorOptions, Method, detect};
use laserprof_sim::stripes::{sampled_stripe_profile, stripe_profile};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn options(method: Method, width: usize) -> DetectorOptions {
    DetectorOptions {
        method,
        width,
        threshold: Some(30.0),
        ..DetectorOptions::default()
    }
}

/// Largest |location - truth| over sub-pixel offsets 0, 0.05, ..., 0.5 (the bias is odd in
/// the offset, so [0, 0.5] covers [-0.5, 0.5]).
fn max_bias(profile: impl Fn(f64) -> Vec<f64>, opts: &DetectorOptions) -> f64 {
    (0..=10)
        .map(|k| {
            let centre = 32.0 + 0.05 * f64::from(k);
            let found = detect(&profile(centre), opts).unwrap();
            assert_eq!(found.peaks.len(), 1, "{:?} at {centre}", opts.method);
            (found.peaks[0].location - centre).abs()
        })
        .fold(0.0, f64::max)
}

#[test]
fn gauss_fit_bias_is_below_a_hundredth_of_a_pixel_on_integrated_gaussians() {
    for sigma in [1.0, 1.5, 2.0, 3.0] {
        let bias = max_bias(
            |c| stripe_profile(64, c, sigma, 200.0, 10.0).unwrap(),
            &options(Method::GaussFit, 5),
        );
        // The model is exact, so the bias is at the solver's tolerance; 0.01 px is the accuracy a head's certification needs.
        assert!(bias <= 0.01, "sigma {sigma}: {bias}");
        assert!(bias < 1e-6, "sigma {sigma}: {bias}");
    }
}

#[test]
fn point_sampled_biases_match_the_published_figures() {
    // Published max biases of the point-sampled estimators on sampled Gaussians.
    let sampled =
        |sigma: f64| move |c: f64| sampled_stripe_profile(64, c, sigma, 200.0, 0.0).unwrap();
    let cases = [
        (Method::Parabolic3, 3, 1.0, 0.048),
        (Method::Parabolic3, 3, 2.0, 0.012),
        (Method::Ni, 5, 1.0, 0.149),
        (Method::Ni, 5, 2.0, 0.043),
        (Method::Ni, 7, 2.0, 0.095),
    ];
    for (method, width, sigma, published) in cases {
        let bias = max_bias(sampled(sigma), &options(method, width));
        assert!(
            (bias - published).abs() < 0.0015,
            "{method} width {width} sigma {sigma}: {bias} vs {published}"
        );
    }
    let gauss3 = max_bias(sampled(1.0), &options(Method::Gauss3, 3));
    assert!(gauss3 < 1e-12, "{gauss3}");
}

#[test]
fn clipped_stripes_stay_unbiased_with_gauss_fit_but_not_with_the_parabola() {
    let clipped = |c: f64| -> Vec<f64> {
        stripe_profile(64, c, 2.0, 600.0, 10.0)
            .unwrap()
            .into_iter()
            .map(|v| v.min(255.0))
            .collect()
    };
    let opts = DetectorOptions {
        saturation: Some(255.0),
        ..options(Method::GaussFit, 5)
    };
    assert!(max_bias(clipped, &opts) < 1e-6);
    assert!(max_bias(clipped, &options(Method::Parabolic3, 3)) > 0.1);
}

/// The Cramér–Rao bound (Hagen, Kupinski & Dereniak, Appl. Opt. 46:5374, 2007): std >= sqrt(2 sigma sigma_n^2 / (sqrt(pi) A^2)).
fn cramer_rao(sigma: f64, amplitude: f64, noise: f64) -> f64 {
    (2.0 * sigma * noise * noise / (std::f64::consts::PI.sqrt() * amplitude * amplitude)).sqrt()
}

/// RMS location error of `method` over `trials` seeded 8-bit noisy stripes (sigma 2 px,
/// amplitude 200, background 10, noise 3 DN, rounded and clipped to 0..=255).
fn noisy_rms(method: Method, trials: usize, seed: u64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, 3.0).unwrap();
    let mut sum_sq = 0.0;
    for t in 0..trials {
        let centre = 32.0 + (t as f64 * 0.618_034).fract() - 0.5;
        let y: Vec<f64> = stripe_profile(64, centre, 2.0, 200.0, 10.0)
            .unwrap()
            .into_iter()
            .map(|v| (v + noise.sample(&mut rng)).round().clamp(0.0, 255.0))
            .collect();
        let found = detect(&y, &options(method, 5)).unwrap();
        let e = found.peaks[0].location - centre;
        sum_sq += e * e;
    }
    (sum_sq / trials as f64).sqrt()
}

#[test]
fn gauss_fit_noise_is_within_thirty_percent_of_the_cramer_rao_bound() {
    // 1500 trials: the RMS estimate's relative standard error is about 1/sqrt(2 * 1500) = 2%,
    // so the 1.3x margin is 10 standard errors away from the bound itself.
    let crb = cramer_rao(2.0, 200.0, 3.0);
    let rms = noisy_rms(Method::GaussFit, 1500, 20_261_213);
    assert!(rms <= 1.3 * crb, "rms {rms} vs CRB {crb}");
    // No unbiased estimator beats the bound by more than sampling error.
    assert!(rms >= 0.9 * crb, "rms {rms} vs CRB {crb}");
}
