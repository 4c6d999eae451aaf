//! The default threshold, from each row's noise: no false peaks on noise, the stripe kept on
//! textured and sloped backgrounds, by every method.

#![allow(clippy::unwrap_used)] // Test code: a failed unwrap is a failed test.

use laserprof_peak::{DetectorOptions, Method, NOISE_THRESHOLD_SIGMAS, detect};
use laserprof_sim::stripes::pixel_integrated_gaussian;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const ROW: usize = 1024;

/// Rounds to the integers of an image of `full_scale` and clips, as a camera would.
fn quantise(v: f64, full_scale: f64) -> f64 {
    v.round().clamp(0.0, full_scale)
}

fn defaults(method: Method) -> DetectorOptions {
    DetectorOptions {
        method,
        ..DetectorOptions::default()
    }
}

#[test]
fn rows_of_pure_noise_give_no_peak_with_the_default_threshold() {
    // (full scale, background, noise SD): 8-bit from below one step to 8 DN, 16-bit from
    // 3 DN to 500 DN.
    let levels = [
        (255.0, 20.0, 0.4),
        (255.0, 20.0, 2.0),
        (255.0, 60.0, 8.0),
        (65535.0, 3000.0, 3.0),
        (65535.0, 3000.0, 40.0),
        (65535.0, 20000.0, 500.0),
    ];
    let rows = 200;
    for (k, &(full_scale, background, sd)) in levels.iter().enumerate() {
        let mut rng = ChaCha8Rng::seed_from_u64(100 + k as u64);
        let noise = Normal::new(0.0, sd).unwrap();
        let profiles: Vec<Vec<f64>> = (0..rows)
            .map(|_| {
                (0..ROW)
                    .map(|_| quantise(background + noise.sample(&mut rng), full_scale))
                    .collect()
            })
            .collect();
        for method in Method::ALL {
            let mut no_peak = 0;
            for y in &profiles {
                let found = detect(y, &defaults(method)).unwrap();
                if found.peaks.is_empty() {
                    no_peak += 1;
                }
                // The threshold stands clear of the background by about the stated margin
                // (one quantum when the noise is below one).
                let margin = found.threshold - background;
                let expected = NOISE_THRESHOLD_SIGMAS * sd.max(1.0);
                assert!(
                    margin > 0.7 * expected && margin < 1.4 * expected,
                    "{method} {full_scale} sd {sd}: threshold {} over {background}",
                    found.threshold
                );
            }
            assert!(
                no_peak * 100 >= rows * 99,
                "{method} at full scale {full_scale}, noise {sd}: no_peak in {no_peak} of {rows} rows"
            );
            // The same rows with the threshold at the background: every local maximum is a
            // peak, so the rows above are a real test of the default.
            let at_background = DetectorOptions {
                threshold: Some(background),
                ..defaults(method)
            };
            let noisy_rows = profiles
                .iter()
                .filter(|y| !detect(y, &at_background).unwrap().peaks.is_empty())
                .count();
            assert!(noisy_rows > rows / 2, "{method} sd {sd}: {noisy_rows}");
        }
    }
}

/// Rows of a stripe (pixel-integrated Gaussian, sigma 2 px, amplitude 150) at a random
/// centre over a sloped, textured background (40 DN + 30 DN of slope + +-30 DN of two
/// waves), Gaussian noise of 3 DN, 8-bit. Returns (profile, true centre).
fn stripes_over_texture(rows: usize, seed: u64) -> Vec<(Vec<f64>, f64)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, 3.0).unwrap();
    (0..rows)
        .map(|_| {
            let centre = rng.random_range(100.0..(ROW as f64 - 100.0));
            let (phase1, phase2): (f64, f64) =
                (rng.random_range(0.0..6.3), rng.random_range(0.0..6.3));
            let slope = rng.random_range(-1.0..1.0) * 30.0 / ROW as f64;
            let y = (0..ROW)
                .map(|i| {
                    let x = i as f64;
                    let background = 40.0
                        + 15.0
                        + slope * (x - ROW as f64 / 2.0)
                        + 20.0 * (x / 170.0 * std::f64::consts::TAU + phase1).sin()
                        + 10.0 * (x / 63.0 * std::f64::consts::TAU + phase2).sin();
                    let stripe = 150.0 * pixel_integrated_gaussian(x - centre, 2.0);
                    quantise(background + stripe + noise.sample(&mut rng), 255.0)
                })
                .collect();
            (y, centre)
        })
        .collect()
}

#[test]
fn every_method_finds_a_stripe_over_a_textured_sloped_background_with_the_defaults() {
    let rows = 300;
    let profiles = stripes_over_texture(rows, 5);
    for method in Method::ALL {
        let within = |options: &DetectorOptions| {
            profiles
                .iter()
                .filter(|(y, centre)| {
                    let found = detect(y, options).unwrap();
                    found
                        .peaks
                        .first()
                        .is_some_and(|p| (p.location - centre).abs() < 0.5)
                })
                .count()
        };
        let found = within(&defaults(method));
        assert!(
            found * 100 >= rows * 99,
            "{method}: within 0.5 px in {found} of {rows} rows"
        );
        if method == Method::Com {
            // The former default, threshold 0, gives com one run as long as the row.
            let zero = within(&DetectorOptions {
                threshold: Some(0.0),
                ..defaults(method)
            });
            assert!(zero * 10 < rows, "com at threshold 0: {zero} of {rows}");
        }
    }
}

#[test]
fn a_stripe_of_ten_times_the_noise_is_kept() {
    let rows = 300;
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let sd = 3.0;
    let noise = Normal::new(0.0, sd).unwrap();
    let profiles: Vec<(Vec<f64>, f64)> = (0..rows)
        .map(|_| {
            let centre = rng.random_range(50.0..(ROW as f64 - 50.0));
            let y = (0..ROW)
                .map(|i| {
                    let stripe = 10.0 * sd * pixel_integrated_gaussian(i as f64 - centre, 2.0);
                    quantise(30.0 + stripe + noise.sample(&mut rng), 255.0)
                })
                .collect();
            (y, centre)
        })
        .collect();
    for method in Method::ALL {
        // The same rows searched at the background level: what the method itself finds.
        let at_background = profiles
            .iter()
            .filter(|(y, centre)| {
                let options = DetectorOptions {
                    threshold: Some(30.0),
                    ..defaults(method)
                };
                detect(y, &options)
                    .unwrap()
                    .peaks
                    .first()
                    .is_some_and(|p| (p.location - centre).abs() < 1.5)
            })
            .count();
        let kept = profiles
            .iter()
            .filter(|(y, centre)| {
                detect(y, &defaults(method))
                    .unwrap()
                    .peaks
                    .first()
                    .is_some_and(|p| (p.location - centre).abs() < 1.5)
            })
            .count();
        // The default threshold loses no stripe the method finds (blais-rioux's own zero
        // crossing misses a few at this signal-to-noise ratio).
        assert!(
            kept + rows / 100 >= at_background && kept * 100 >= rows * 97,
            "{method}: stripe kept in {kept} of {rows} rows, {at_background} at the background"
        );
    }
}

#[test]
fn valleys_get_the_threshold_below_the_background() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let noise = Normal::new(0.0, 2.0).unwrap();
    let y: Vec<f64> = (0..ROW)
        .map(|i| {
            let line = 120.0 * pixel_integrated_gaussian(i as f64 - 400.3, 2.0);
            quantise(200.0 - line + noise.sample(&mut rng), 255.0)
        })
        .collect();
    let options = DetectorOptions {
        polarity: laserprof_peak::Polarity::Valleys,
        ..DetectorOptions::default()
    };
    let found = detect(&y, &options).unwrap();
    assert!(
        found.threshold < 200.0 - 5.0 && found.threshold > 200.0 - 20.0,
        "{}",
        found.threshold
    );
    assert_eq!(found.peaks_found, 1);
    assert!((found.peaks[0].location - 400.3).abs() < 0.2);
}
