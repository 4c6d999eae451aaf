//! Fitting cost per head: `poly:3` (the dissertation's model, the baseline), `pinhole1d:1` (LM with
//! the exact leave-one-out refits) and `auto` (all eight candidates), on 27 jig points of the
//! seed-like front head.
#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use laserprof_jig::{CalibrationInput, JigPoint, ModelSpec, Unit, calibrate, fit_model};
use laserprof_sim::jig::seed_like_heads;

fn points() -> Vec<JigPoint> {
    let [front, _] = seed_like_heads().unwrap();
    (0..27)
        .map(|i| {
            let d = 4.5 + 2.75 * f64::from(i) / 26.0;
            JigPoint {
                image: None,
                pixel: front.column_at_row(d, 384.0).unwrap(),
                distance: d + 3e-4 * (f64::from(i) * 2.3).sin(),
            }
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let pts = points();
    let px: Vec<f64> = pts.iter().map(|p| p.pixel).collect();
    let ds: Vec<f64> = pts.iter().map(|p| p.distance).collect();
    c.bench_function("fit poly:3 (+27 LOO refits)", |b| {
        b.iter(|| fit_model(ModelSpec::Poly(3), &px, &ds, Some(1024)).unwrap())
    });
    c.bench_function("fit pinhole1d:1 (+27 LOO refits)", |b| {
        b.iter(|| fit_model(ModelSpec::Pinhole1d(1), &px, &ds, Some(1024)).unwrap())
    });
    let input = CalibrationInput {
        head: "front".into(),
        unit: Unit::In,
        points: pts,
        row: Some(384.0),
        image_width: Some(1024),
        peak_settings: serde_json::Value::Null,
        created: String::new(),
        tool_version: String::new(),
    };
    c.bench_function("calibrate auto (8 candidates)", |b| {
        b.iter(|| calibrate(&input, ModelSpec::Auto).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
