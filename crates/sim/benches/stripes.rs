//! Criterion benches of the stripe renderer and the encoders, per 1024 x 768 RGB image.
//!
//! `cargo bench -p laserprof-sim --bench stripes`. The baseline in each run is `png8` encoding
//! of the same raster, the step every `laserprof-sim stripes` image pays anyway.

#![allow(clippy::unwrap_used)] // Bench setup: a failed unwrap is a failed bench.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use laserprof_sim::encode::{ImageFormat, encode_raster};
use laserprof_sim::stripes::{
    BackgroundTexture, Reflection, StripeLine, StripeStyle, render_stripe,
};

const W: usize = 1024;
const H: usize = 768;

fn styles() -> [(&'static str, StripeStyle); 3] {
    let noisy = StripeStyle {
        read_noise: 2.0,
        ..StripeStyle::default()
    };
    let everything = StripeStyle {
        texture: Some(BackgroundTexture {
            amplitude: 8.0,
            wavelength_px: 300.0,
        }),
        shot_noise_gain: 0.5,
        speckle_contrast: 0.2,
        reflection: Some(Reflection {
            offset_px: 40.0,
            relative_amplitude: 0.4,
            sigma_px: 2.0,
            rows: 256..512,
        }),
        crosstalk_green: 0.03,
        crosstalk_blue: 0.01,
        ..noisy.clone()
    };
    [
        ("noise_free", StripeStyle::default()),
        ("read_noise", noisy),
        ("everything", everything),
    ]
}

fn rendering(c: &mut Criterion) {
    let centres = StripeLine {
        x0: 500.3,
        slope: 0.05,
        curvature: 1e-4,
    }
    .centres(H);
    let mut group = c.benchmark_group("stripes_1024x768");
    group.sample_size(20);
    for (name, style) in styles() {
        group.bench_function(format!("render_{name}"), |b| {
            b.iter(|| render_stripe(W, H, black_box(&centres), &style, 1).unwrap())
        });
    }
    let raster = render_stripe(W, H, &centres, &styles()[1].1, 1).unwrap();
    for (name, format) in [
        ("png8", ImageFormat::Png8),
        ("png16", ImageFormat::Png16),
        ("jpeg90", ImageFormat::Jpeg { quality: 90 }),
        ("bmp", ImageFormat::Bmp),
        ("exr", ImageFormat::Exr),
    ] {
        group.bench_function(format!("encode_{name}"), |b| {
            b.iter(|| encode_raster(black_box(&raster), format).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, rendering);
criterion_main!(benches);
