//! Criterion benches of the ring extraction: a 960 x 720 ring frame, 1080 rays, decoded and
//! extracted, and decoded only (the difference is the extraction's own cost).
//!
//! `cargo bench -p laserprof-peak --bench rings`

#![allow(clippy::unwrap_used)] // Bench setup: a failed unwrap is a failed bench.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use laserprof_peak::rings::{RingOptions, extract_rings_file};
use laserprof_peak::{Channel, RowSpec, read_rows};
use laserprof_sim::encode::{ImageFormat, encode_raster};
use laserprof_sim::rings::{RingScene, render_ring};

fn rings(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ring.png");
    let frame = render_ring(&RingScene::standard(), 1).unwrap();
    std::fs::write(
        &path,
        encode_raster(&frame.image, ImageFormat::Png8).unwrap(),
    )
    .unwrap();
    let mut group = c.benchmark_group("ring_960x720");
    group.sample_size(20);
    group.bench_function("decode_all_rows_red", |b| {
        b.iter(|| read_rows(black_box(&path), Channel::Red, &RowSpec::All, 0).unwrap())
    });
    let estimated = RingOptions::default();
    group.bench_function("decode_and_1080_rays_estimated_centre", |b| {
        b.iter(|| extract_rings_file(black_box(&path), &estimated))
    });
    let given = RingOptions {
        centre: Some((479.5, 359.5)),
        ..RingOptions::default()
    };
    group.bench_function("decode_and_1080_rays_given_centre", |b| {
        b.iter(|| extract_rings_file(black_box(&path), &given))
    });
    group.finish();
}

criterion_group!(benches, rings);
criterion_main!(benches);
