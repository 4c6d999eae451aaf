//! Cost of the full pinhole model's steps on the 640x480 sim test camera: decoding one PNG view
//! (the baseline), finding its 9x6 corners (saddle and gradient refinement), and calibrating 20
//! views (Zhang + LM, 132 parameters, 2160 residuals).
#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use laserprof_jig::camera::corners::{
    BoardSize, Channel, CornerOptions, GrayImage, Refinement, find_corners,
};
use laserprof_jig::camera::intrinsics::{BoardGeometry, CalibrationOptions, View, calibrate};
use laserprof_sim::camera::{BrownConrady, Intrinsics};
use laserprof_sim::chessboard::{Board, Look, PoseRange, ViewEncoding, render_set};
use nalgebra::Vector2;

fn bench(c: &mut Criterion) {
    let k = Intrinsics {
        fx: 620.0,
        fy: 615.0,
        cx: 325.5,
        cy: 236.0,
        distortion: BrownConrady {
            k1: -0.18,
            k2: 0.06,
            p1: 0.0008,
            p2: -0.0006,
            k3: 0.0,
        },
        width: 640,
        height: 480,
    };
    let board = Board {
        cols: 9,
        rows: 6,
        square: 20.0,
        margin: 12.0,
    };
    let range = PoseRange {
        depth: (330.0, 480.0),
        max_tilt_deg: 40.0,
        max_roll_deg: 25.0,
        border_px: 8.0,
    };
    let (files, truth) = render_set(
        &k,
        &board,
        None,
        &Look::default(),
        &range,
        (20, 0),
        ViewEncoding::Png,
        3,
        &|| {},
    )
    .unwrap();
    let png = &files[0].1;
    let size = BoardSize { cols: 9, rows: 6 };
    c.bench_function("decode one 640x480 PNG (baseline)", |b| {
        b.iter(|| image::load_from_memory(png).unwrap())
    });
    let img = GrayImage::from_dynamic(&image::load_from_memory(png).unwrap(), Channel::Luma);
    for method in [Refinement::Saddle, Refinement::Gradient] {
        let opts = CornerOptions {
            refinement: method,
            ..CornerOptions::default()
        };
        c.bench_function(&format!("find 9x6 corners ({method:?})"), |b| {
            b.iter(|| find_corners(&img, size, &opts).unwrap())
        });
    }
    let views: Vec<View> = truth
        .views
        .iter()
        .map(|v| View {
            name: v.image.clone(),
            corners: v.corners.iter().map(|p| Vector2::new(p[0], p[1])).collect(),
        })
        .collect();
    let geom = BoardGeometry { size, square: 20.0 };
    c.bench_function("calibrate 20 views (opencv5)", |b| {
        b.iter(|| calibrate(&views, &geom, 640, 480, &CalibrationOptions::default()).unwrap())
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
