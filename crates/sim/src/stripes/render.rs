//! Rendering a stripe image: the beam, its reflection, speckle, the background and its
//! texture, sensor noise and clipping.

use std::f64::consts::PI;
use std::ops::Range;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::noise::{SensorNoise, Speckle};
use super::profile::pixel_integrated_gaussian;
use super::raster::{RgbRaster, check_size};
use super::style::{BackgroundTexture, BeamShape, StripeStyle};
use crate::SimError;

/// Beyond `PROFILE_WINDOW_SIGMAS * sigma + 1` px from the centre the renderer leaves the beam out:
/// the neglected light there is below `erfc(12 / sqrt 2) ~ 2e-33` of the row's total.
pub const PROFILE_WINDOW_SIGMAS: f64 = 12.0;

/// One plane wave of the background texture, `cos(ku u + kv v + phase)`.
struct TextureWave {
    ku: f64,
    kv: f64,
    phase: f64,
}

/// Renders a stripe image: the laser line's centre in row `v` is `centres[v]` (`None`: no laser
/// in that row), its look is `style`, its noise stream is `ChaCha8Rng::seed_from_u64(seed)`.
///
/// See the module documentation for the pixel-integration, noise and clipping model. The same
/// arguments give the same raster on every platform.
///
/// # Errors
/// [`SimError::InvalidParameter`] when the size is out of range, `centres.len() != height`, a
/// centre is not finite, or the style is invalid ([`StripeStyle::validate`]).
pub fn render_stripe(
    width: usize,
    height: usize,
    centres: &[Option<f64>],
    style: &StripeStyle,
    seed: u64,
) -> Result<RgbRaster, SimError> {
    check_size(width, height)?;
    style.validate()?;
    if centres.len() != height {
        return Err(SimError::InvalidParameter(format!(
            "{} centres for an image of {height} rows: expected one per row",
            centres.len()
        )));
    }
    if let Some(row) = centres
        .iter()
        .position(|c| c.is_some_and(|c| !c.is_finite()))
    {
        return Err(SimError::InvalidParameter(format!(
            "centre of row {row} is not finite"
        )));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let waves = texture_waves(style.texture.as_ref(), &mut rng);
    let speckle = Speckle::of(style)?;
    let texture_amplitude = style.texture.map_or(0.0, |t| t.amplitude);
    // Texture by rows of cos/sin tables: cos(a + b) = cos a cos b - sin a sin b keeps the
    // per-pixel cost to a few multiplications.
    let wave_u: Vec<Vec<(f64, f64)>> = waves
        .iter()
        .map(|w| (0..width).map(|u| (w.ku * u as f64).sin_cos()).collect())
        .collect();

    let mut raster = RgbRaster::filled(width, height, style.full_scale, 0.0)?;
    let mut laser = vec![0.0; width];
    let crosstalk = [1.0, style.crosstalk_green, style.crosstalk_blue];
    let sensor_noise = SensorNoise::of(style);
    for (v, centre) in centres.iter().enumerate() {
        laser.fill(0.0);
        let mut lit = 0..0;
        if let Some(c) = *centre {
            lit = match style.beam {
                BeamShape::Gaussian => add_beam(&mut laser, c, style.sigma_px, style.amplitude),
                BeamShape::TopHat { half_width_px } => add_top_hat(
                    &mut laser,
                    c,
                    half_width_px,
                    style.sigma_px,
                    style.amplitude,
                ),
            };
            if let Some(r) = &style.reflection
                && r.rows.contains(&v)
            {
                let reflected = add_beam(
                    &mut laser,
                    c + r.offset_px,
                    r.sigma_px,
                    style.amplitude * r.relative_amplitude,
                );
                lit = union(lit, reflected);
            }
            if let Some(speckle) = &speckle {
                speckle.apply(&mut laser[lit.clone()], &mut rng);
            }
        }
        let wave_v: Vec<(f64, f64)> = waves
            .iter()
            .map(|w| (w.kv * v as f64 + w.phase).sin_cos())
            .collect();
        let row = &mut raster.as_mut_slice()[v * width * 3..(v + 1) * width * 3];
        for (u, pixel) in row.chunks_exact_mut(3).enumerate() {
            let d = u as f64 - width as f64 / 2.0;
            let mut ambient =
                style.background + style.background_slope * d + style.background_curvature * d * d;
            if !waves.is_empty() {
                let sum: f64 = wave_u
                    .iter()
                    .zip(&wave_v)
                    .map(|(wu, &(sin_b, cos_b))| {
                        let (sin_a, cos_a) = wu[u];
                        cos_a * cos_b - sin_a * sin_b
                    })
                    .sum();
                ambient += texture_amplitude * sum / waves.len() as f64;
            }
            for (sample, gain) in pixel.iter_mut().zip(crosstalk) {
                let mut s = ambient + gain * laser[u];
                if let Some(noise) = &sensor_noise {
                    s = noise.add(s, &mut rng);
                }
                *sample = s.clamp(0.0, style.full_scale);
            }
        }
    }
    Ok(raster)
}

fn texture_waves(texture: Option<&BackgroundTexture>, rng: &mut ChaCha8Rng) -> Vec<TextureWave> {
    let Some(texture) = texture else {
        return Vec::new();
    };
    (0..3)
        .map(|_| {
            let direction = rng.random_range(0.0..2.0 * PI);
            let wavelength = texture.wavelength_px * rng.random_range(0.7..1.4);
            let k = 2.0 * PI / wavelength;
            TextureWave {
                ku: k * direction.cos(),
                kv: k * direction.sin(),
                phase: rng.random_range(0.0..2.0 * PI),
            }
        })
        .collect()
}

/// Adds `amplitude * pixel_integrated_gaussian(u - centre, sigma)` to `row` over the window where
/// it is not negligible; returns that window.
fn add_beam(row: &mut [f64], centre: f64, sigma: f64, amplitude: f64) -> Range<usize> {
    let reach = PROFILE_WINDOW_SIGMAS * sigma + 1.0;
    let lo = (centre - reach).ceil().max(0.0);
    let hi = (centre + reach).floor() + 1.0;
    if hi <= 0.0 || lo >= row.len() as f64 {
        return 0..0;
    }
    // Both bounds are now within [0, len] and integral-valued.
    let range = lo as usize..(hi as usize).min(row.len());
    for (u, value) in row.iter_mut().enumerate().take(range.end).skip(range.start) {
        *value += amplitude * pixel_integrated_gaussian(u as f64 - centre, sigma);
    }
    range
}

/// Sub-samples per pixel of a beam rendered by box-filtering (the top-hat).
const SUPERSAMPLING: usize = 8;

/// Adds the top-hat of half-width `half_width` blurred by a Gaussian of `sigma`,
/// `amplitude [Phi((x - centre + a) / sigma) - Phi((x - centre - a) / sigma)]`, sampled at
/// `SUPERSAMPLING` points per pixel and averaged; returns the window written.
fn add_top_hat(
    row: &mut [f64],
    centre: f64,
    half_width: f64,
    sigma: f64,
    amplitude: f64,
) -> Range<usize> {
    let reach = half_width + PROFILE_WINDOW_SIGMAS * sigma + 1.0;
    let lo = (centre - reach).ceil().max(0.0);
    let hi = (centre + reach).floor() + 1.0;
    if hi <= 0.0 || lo >= row.len() as f64 {
        return 0..0;
    }
    let range = lo as usize..(hi as usize).min(row.len());
    let scale = sigma * std::f64::consts::SQRT_2;
    for (u, value) in row.iter_mut().enumerate().take(range.end).skip(range.start) {
        let sum: f64 = (0..SUPERSAMPLING)
            .map(|k| {
                let x = u as f64 - 0.5 + (k as f64 + 0.5) / SUPERSAMPLING as f64 - centre;
                // Phi(a) - Phi(b) = (erf(a / sqrt 2) - erf(b / sqrt 2)) / 2.
                0.5 * (libm::erf((x + half_width) / scale) - libm::erf((x - half_width) / scale))
            })
            .sum();
        *value += amplitude * sum / SUPERSAMPLING as f64;
    }
    range
}

fn union(a: Range<usize>, b: Range<usize>) -> Range<usize> {
    if a.is_empty() {
        b
    } else if b.is_empty() {
        a
    } else {
        a.start.min(b.start)..a.end.max(b.end)
    }
}

#[cfg(test)]
mod tests {
    use super::super::profile::{StripeLine, stripe_profile};
    use super::super::style::Reflection;
    use super::*;

    fn wide_style(sigma_px: f64) -> StripeStyle {
        StripeStyle {
            sigma_px,
            amplitude: 180.0,
            background: 12.0,
            ..StripeStyle::default()
        }
    }

    /// On a noise-free, unclipped row the intensity-weighted centroid of (value - background) is
    /// the true centre to within exp(-2 pi^2 sigma^2) / pi (Poisson summation: the box of the
    /// pixel kills every other alias term); at sigma 2 that is ~1e-35, so only rounding remains.
    #[test]
    fn truth_centre_is_the_row_centroid() {
        let line = StripeLine {
            x0: 150.3137,
            slope: 0.071,
            curvature: -2.3e-4,
        };
        let (w, h) = (300, 64);
        let centres = line.centres(h);
        let raster = render_stripe(w, h, &centres, &wide_style(2.0), 3).unwrap();
        for (v, centre) in centres.iter().enumerate() {
            let row = raster.channel_row(0, v);
            let (mut m0, mut m1) = (0.0, 0.0);
            for (u, x) in row.iter().enumerate() {
                m0 += x - 12.0;
                m1 += u as f64 * (x - 12.0);
            }
            let c = centre.unwrap();
            assert!((m1 / m0 - c).abs() < 1e-10, "row {v}: {} vs {c}", m1 / m0);
            // Every row is exactly the 1-D profile at its centre.
            assert_eq!(row, stripe_profile(w, c, 2.0, 180.0, 12.0).unwrap());
        }
        // Green and blue hold only the background without crosstalk.
        assert!(raster.channel_row(1, 5).iter().all(|&x| x == 12.0));
    }

    #[test]
    fn saturation_gives_flat_tops() {
        let style = StripeStyle {
            sigma_px: 2.0,
            amplitude: 600.0,
            background: 10.0,
            ..StripeStyle::default()
        };
        let raster = render_stripe(100, 1, &[Some(50.3)], &style, 0).unwrap();
        let row = raster.channel_row(0, 0);
        let clipped: Vec<usize> = (0..100).filter(|&u| row[u] == 255.0).collect();
        let over: Vec<usize> = (0..100)
            .filter(|&u| 10.0 + 600.0 * pixel_integrated_gaussian(u as f64 - 50.3, 2.0) >= 255.0)
            .collect();
        assert_eq!(clipped, over);
        assert!(clipped.len() >= 5, "{clipped:?}");
        assert_eq!(clipped.last().unwrap() - clipped[0] + 1, clipped.len());
        let mid = (clipped[0] + clipped.last().unwrap()) as f64 / 2.0;
        assert!((mid - 50.3).abs() <= 0.5);
        assert!(row.iter().all(|&x| (0.0..=255.0).contains(&x)));
    }

    #[test]
    fn noise_speckle_texture_and_crosstalk_have_their_stated_statistics() {
        let (w, h) = (400, 200);
        // Read noise alone, on a flat background.
        let read_only = StripeStyle {
            amplitude: 0.0,
            background: 50.0,
            read_noise: 3.0,
            ..StripeStyle::default()
        };
        let r = render_stripe(w, h, &vec![None; h], &read_only, 5).unwrap();
        let (mean, sd) = mean_sd(r.as_slice());
        // 240,000 samples: the standard errors are 0.006 (mean) and 0.3 % (sd).
        assert!((mean - 50.0).abs() < 0.03, "{mean}");
        assert!((sd / 3.0 - 1.0).abs() < 0.015, "{sd}");
        // Shot noise: variance gain * signal.
        let shot = StripeStyle {
            shot_noise_gain: 0.8,
            read_noise: 0.0,
            ..read_only.clone()
        };
        let (_, sd) = mean_sd(
            render_stripe(w, h, &vec![None; h], &shot, 6)
                .unwrap()
                .as_slice(),
        );
        assert!((sd / (0.8f64 * 50.0).sqrt() - 1.0).abs() < 0.015, "{sd}");
        // Speckle: the ratio to the clean stripe has mean 1 and sd = contrast in the core.
        let clean = StripeStyle {
            sigma_px: 3.0,
            crosstalk_green: 0.1,
            crosstalk_blue: 0.03,
            ..StripeStyle::default()
        };
        let speckled = StripeStyle {
            speckle_contrast: 0.25,
            amplitude: 100.0,
            ..clean.clone()
        };
        let clean = StripeStyle {
            amplitude: 100.0,
            ..clean
        };
        let centres = vec![Some(200.0); h];
        let a = render_stripe(w, h, &centres, &clean, 7).unwrap();
        let b = render_stripe(w, h, &centres, &speckled, 7).unwrap();
        let mut ratios = Vec::new();
        for v in 0..h {
            for u in 197..=203 {
                let (pa, pb) = (a.pixel(u, v).unwrap(), b.pixel(u, v).unwrap());
                ratios.push((pb[0] - 10.0) / (pa[0] - 10.0));
                // Green carries the same speckled light times its crosstalk.
                assert!(((pb[1] - 10.0) - 0.1 * (pb[0] - 10.0)).abs() < 1e-9);
            }
        }
        let (m, sd) = mean_sd(&ratios);
        assert!((m - 1.0).abs() < 0.015, "speckle mean {m}");
        assert!((sd / 0.25 - 1.0).abs() < 0.06, "speckle sd {sd}");
        // Crosstalk on the clean image.
        let p = a.pixel(200, 0).unwrap();
        assert!(((p[2] - 10.0) / (p[0] - 10.0) - 0.03).abs() < 1e-12);
        // Texture: bounded by its amplitude, smooth, not flat.
        let textured = StripeStyle {
            amplitude: 0.0,
            background: 100.0,
            texture: Some(BackgroundTexture {
                amplitude: 10.0,
                wavelength_px: 150.0,
            }),
            ..StripeStyle::default()
        };
        let t = render_stripe(w, h, &vec![None; h], &textured, 8).unwrap();
        let red: Vec<f64> = t.as_slice().iter().step_by(3).copied().collect();
        let (lo, hi) = red
            .iter()
            .fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
        assert!(lo >= 90.0 && hi <= 110.0 && hi - lo > 4.0, "{lo} {hi}");
        let max_step = red
            .windows(2)
            .map(|p| (p[1] - p[0]).abs())
            .fold(0.0, f64::max);
        // Slope at most 10 * 2 pi / (0.7 * 150) ~ 0.6 DN/px (row ends excepted: 100 DN).
        assert!(
            red.chunks(w)
                .all(|row| row.windows(2).all(|p| (p[1] - p[0]).abs() < 0.7)),
            "{max_step}"
        );
    }

    fn mean_sd(x: &[f64]) -> (f64, f64) {
        let n = x.len() as f64;
        let mean = x.iter().sum::<f64>() / n;
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, var.sqrt())
    }

    #[test]
    fn reflection_adds_a_weaker_offset_stripe_over_its_rows_only() {
        let style = StripeStyle {
            reflection: Some(Reflection {
                offset_px: -30.0,
                relative_amplitude: 0.35,
                sigma_px: 2.5,
                rows: 2..5,
            }),
            ..StripeStyle::default()
        };
        let mut centres = vec![Some(60.0); 8];
        centres[3] = None;
        let r = render_stripe(100, 8, &centres, &style, 0).unwrap();
        for v in 0..8 {
            let row = r.channel_row(0, v);
            let expected = match v {
                3 => 10.0,
                2 | 4 => 10.0 + 200.0 * 0.35 * pixel_integrated_gaussian(0.0, 2.5),
                _ => 10.0,
            };
            assert!((row[30] - expected).abs() < 1e-9, "row {v}: {}", row[30]);
        }
    }

    #[test]
    fn top_hat_is_symmetric_flat_topped_and_centred() {
        let style = StripeStyle {
            beam: BeamShape::TopHat { half_width_px: 3.0 },
            sigma_px: 0.8,
            amplitude: 150.0,
            background: 0.0,
            ..StripeStyle::default()
        };
        let raster = render_stripe(80, 1, &[Some(40.3)], &style, 0).unwrap();
        let row = raster.channel_row(0, 0);
        // Flat in the middle of the top, at the amplitude.
        assert!(
            (row[40] - 150.0).abs() < 0.5 && (row[41] - 150.0).abs() < 0.5,
            "{row:?}"
        );
        // Its centroid is the centre (symmetric profile), to the 8x sampling's accuracy.
        let (m0, m1) = row
            .iter()
            .enumerate()
            .fold((0.0, 0.0), |(a, b), (u, &v)| (a + v, b + u as f64 * v));
        assert!((m1 / m0 - 40.3).abs() < 1e-3, "{}", m1 / m0);
        // The whole beam holds 2 a A of light.
        assert!((m0 - 2.0 * 3.0 * 150.0).abs() < 1e-6 * m0, "{m0}");
    }

    #[test]
    fn ambient_gradient_is_linear_plus_quadratic_about_the_middle_column() {
        let style = StripeStyle {
            amplitude: 0.0,
            background: 50.0,
            background_slope: 0.25,
            background_curvature: -1e-3,
            ..StripeStyle::default()
        };
        let raster = render_stripe(100, 2, &[None, None], &style, 0).unwrap();
        let row = raster.channel_row(0, 1);
        for (u, &v) in row.iter().enumerate() {
            let d = u as f64 - 50.0;
            assert!(
                (v - (50.0 + 0.25 * d - 1e-3 * d * d)).abs() < 1e-12,
                "u {u}: {v}"
            );
        }
    }

    #[test]
    fn bad_parameters_are_errors() {
        assert!(stripe_profile(5, 2.0, 0.0, 1.0, 0.0).is_err());
        assert!(stripe_profile(5, f64::NAN, 1.0, 1.0, 0.0).is_err());
        assert!(pixel_integrated_gaussian(0.0, -1.0).is_nan());
        let style = StripeStyle::default();
        assert!(render_stripe(10, 4, &[Some(1.0); 3], &style, 0).is_err());
        assert!(render_stripe(0, 4, &[], &style, 0).is_err());
        assert!(render_stripe(10, 2, &[Some(1.0), Some(f64::INFINITY)], &style, 0).is_err());
        let bad = StripeStyle {
            read_noise: -1.0,
            ..StripeStyle::default()
        };
        let err = render_stripe(10, 1, &[None], &bad, 0).unwrap_err();
        assert!(err.to_string().contains("read_noise"), "{err}");
        let bad = StripeStyle {
            beam: BeamShape::TopHat {
                half_width_px: -1.0,
            },
            ..StripeStyle::default()
        };
        let err = render_stripe(10, 1, &[None], &bad, 0).unwrap_err();
        assert!(err.to_string().contains("half_width_px"), "{err}");
    }
}
