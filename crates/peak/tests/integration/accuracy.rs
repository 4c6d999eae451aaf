//! Accuracy of the detectors against laserprof-sim's stripes: pixel-integrated Gaussians, and
//! the harder renderings (ambient gradients, a top-hat beam that is no detector's model,
//! speckle).

#![allow(clippy::unwrap_used)] // Test code: a failed unwrap is a failed test.

use laserprof_peak::{DetectorOptions, Method, detect};
use laserprof_sim::stripes::{
    BeamShape, StripeStyle, render_stripe, sampled_stripe_profile, stripe_profile,
};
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

/// Rows of one rendered 1024-column image of a vertical line at centres `300.5 + k / rows`
/// (one row per sub-pixel offset), and those centres.
fn rendered_rows(style: &StripeStyle, rows: usize, seed: u64) -> (Vec<Vec<f64>>, Vec<f64>) {
    let centres: Vec<f64> = (0..rows).map(|k| 300.5 + k as f64 / rows as f64).collect();
    let some: Vec<Option<f64>> = centres.iter().copied().map(Some).collect();
    let raster = render_stripe(1024, rows, &some, style, seed).unwrap();
    let rows = (0..rows).map(|v| raster.channel_row(0, v)).collect();
    (rows, centres)
}

/// Largest and RMS |location - truth| of `method` over the rendered rows.
fn rendered_errors(method: Method, style: &StripeStyle, rows: usize, seed: u64) -> (f64, f64) {
    let (rows, centres) = rendered_rows(style, rows, seed);
    let opts = DetectorOptions {
        saturation: Some(style.full_scale),
        threshold: Some(style.background + 0.3 * style.amplitude),
        ..options(method, 5)
    };
    let errors: Vec<f64> = rows
        .iter()
        .zip(&centres)
        .map(|(row, c)| {
            detect(row, &opts)
                .unwrap()
                .peaks
                .first()
                .map_or(1.0, |p| p.location - c)
        })
        .collect();
    let max = errors.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    (max, rms)
}

/// The ambient gradient of laserprof-sim: 0.25 DN/px at the middle column and a curvature that
/// changes it by 0.1 DN/px over the 200 columns to the stripe.
fn sloped_style() -> StripeStyle {
    StripeStyle {
        background: 80.0,
        background_slope: 0.25,
        background_curvature: -2.5e-4,
        full_scale: 1e6,
        ..StripeStyle::default()
    }
}

#[test]
#[ignore = "prints the figures of every method on laserprof-sim's harder stripes"]
fn print_rendered_figures() {
    let top_hat = StripeStyle {
        beam: BeamShape::TopHat { half_width_px: 2.0 },
        sigma_px: 1.0,
        ..sloped_style()
    };
    let speckled = StripeStyle {
        speckle_contrast: 0.1,
        read_noise: 3.0,
        ..sloped_style()
    };
    println!("| method | sloped, max bias | top-hat, max bias | speckle 0.1 + noise 3, RMS |");
    for method in Method::ALL {
        let sloped = rendered_errors(method, &sloped_style(), 40, 0).0;
        let hat = rendered_errors(method, &top_hat, 40, 0).0;
        let speckle = rendered_errors(method, &speckled, 2000, 5).1;
        println!("| {method} | {sloped:.4} | {hat:.4} | {speckle:.4} |");
    }
}

#[test]
#[ignore = "prints the cost per 1024-sample row (test profile: no timing is asserted)"]
fn print_cost_per_row() {
    let style = StripeStyle {
        read_noise: 3.0,
        ..StripeStyle::default()
    };
    let (rows, _) = rendered_rows(&style, 768, 3);
    let opts = DetectorOptions {
        threshold: Some(60.0),
        ..options(Method::GaussFit, 5)
    };
    let started = std::time::Instant::now();
    let mut sum = 0.0;
    for row in &rows {
        sum += detect(row, &opts).unwrap().peaks[0].location;
    }
    let fit = started.elapsed().as_secs_f64() / rows.len() as f64;
    // OpenCV-style argmax + 3-point parabola over the whole row.
    let started = std::time::Instant::now();
    for row in &rows {
        let c = (1..row.len() - 1)
            .max_by(|&a, &b| row[a].total_cmp(&row[b]))
            .unwrap();
        let (l, m, r) = (row[c - 1], row[c], row[c + 1]);
        sum += c as f64 + 0.5 * (l - r) / (l - 2.0 * m + r);
    }
    let parabola = started.elapsed().as_secs_f64() / rows.len() as f64;
    println!(
        "gauss-fit {:.2} us/row, argmax + parabola {:.2} us/row ({sum:.0})",
        fit * 1e6,
        parabola * 1e6
    );
}

#[test]
fn gauss_fit_is_unbiased_on_rendered_ambient_gradients() {
    let bias = rendered_errors(Method::GaussFit, &sloped_style(), 21, 0).0;
    assert!(bias <= 0.005, "{bias}");
    // A detector without a background model is moved by the gradient.
    assert!(rendered_errors(Method::Gauss3, &sloped_style(), 21, 0).0 > 0.005);
}

#[test]
fn a_top_hat_beam_biases_gauss_fit_a_little_and_the_centroid_more() {
    // Not the fitter's model: a flat top of 4 px blurred by sigma 1, box-filtered from 8x.
    let top_hat = StripeStyle {
        beam: BeamShape::TopHat { half_width_px: 2.0 },
        sigma_px: 1.0,
        ..sloped_style()
    };
    let fit = rendered_errors(Method::GaussFit, &top_hat, 21, 0).0;
    let com = rendered_errors(Method::Com, &top_hat, 21, 0).0;
    // Measured 0.0011 px: the wrong model shows (far above the 1e-8 of an exact one) but stays
    // within the certification's 0.005 px; the centre of mass over the sloped background is off
    // by a tenth of a pixel.
    assert!(fit > 1e-4 && fit <= 0.005, "{fit}");
    assert!(com > 10.0 * fit, "{com} vs {fit}");
}

#[test]
fn gauss_fit_beats_the_centroid_and_ni_under_speckle() {
    let speckled = StripeStyle {
        speckle_contrast: 0.1,
        read_noise: 3.0,
        ..sloped_style()
    };
    let fit = rendered_errors(Method::GaussFit, &speckled, 300, 5).1;
    for method in [Method::Com, Method::Ni] {
        let other = rendered_errors(method, &speckled, 300, 5).1;
        assert!(fit < other, "gauss-fit {fit} vs {method} {other}");
    }
}
