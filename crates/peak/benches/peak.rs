//! Criterion benches: what decoding only the needed rows buys, and the detectors' cost per row.
//!
//! `cargo bench -p laserprof-peak --bench peak`

#![allow(clippy::unwrap_used)] // Bench setup: a failed unwrap is a failed bench.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use laserprof_peak::{Channel, DetectorOptions, Method, RowSpec, detect, read_decoded, read_rows};
use laserprof_sim::encode::{ImageFormat, encode_raster};
use laserprof_sim::stripes::{StripeLine, StripeStyle, render_stripe};

/// A 1024 x 768 RGB stripe image like the dissertation's, noise 2 DN.
fn write_image(dir: &Path, name: &str, format: ImageFormat) -> std::path::PathBuf {
    let line = StripeLine {
        x0: 500.3,
        slope: 0.05,
        curvature: 1e-4,
    };
    let style = StripeStyle {
        read_noise: 2.0,
        ..StripeStyle::default()
    };
    let raster = render_stripe(1024, 768, &line.centres(768), &style, 3).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, encode_raster(&raster, format).unwrap()).unwrap();
    path
}

fn decoding(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let png = write_image(dir.path(), "a.png", ImageFormat::Png8);
    let bmp = write_image(dir.path(), "a.bmp", ImageFormat::Bmp);
    let mut group = c.benchmark_group("centre_row_1024x768");
    group.sample_size(30);
    for (name, path) in [("png8", &png), ("bmp", &bmp)] {
        group.bench_function(format!("{name}_rows_needed_only"), |b| {
            b.iter(|| read_rows(black_box(path), Channel::Red, &RowSpec::Centre, 0).unwrap())
        });
        group.bench_function(format!("{name}_full_decode"), |b| {
            b.iter(|| read_decoded(black_box(path), Channel::Red, &RowSpec::Centre, 0).unwrap())
        });
    }
    group.bench_function("png8_first_row_rows_needed_only", |b| {
        b.iter(|| read_rows(black_box(&png), Channel::Red, &RowSpec::List(vec![0]), 0).unwrap())
    });
    group.finish();
}

fn detectors(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let png = write_image(dir.path(), "a.png", ImageFormat::Png8);
    let rows = read_rows(&png, Channel::Red, &RowSpec::Centre, 0).unwrap();
    let row = rows.rows[0].1.as_ref().unwrap().clone();
    let mut group = c.benchmark_group("detector_1024_px_row");
    for method in Method::ALL {
        let opts = DetectorOptions {
            method,
            threshold: Some(40.0),
            saturation: Some(255.0),
            ..DetectorOptions::default()
        };
        group.bench_function(method.name(), |b| {
            b.iter(|| detect(black_box(&row), &opts).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, decoding, detectors);
criterion_main!(benches);
