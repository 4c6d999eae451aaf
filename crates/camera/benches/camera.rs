//! Cost of the full pinhole model's steps on the 640x480 sim test camera: decoding one PNG view
//! (the baseline), finding its 9x6 corners (saddle and gradient refinement), and calibrating 20
//! views (Zhang + LM, 132 parameters, 2160 residuals).
#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use laserprof_camera::{
    BoardGeometry, BoardSize, CalibrationOptions, ChannelImage, ColourChannel, CornerOptions,
    Refinement, View, calibrate_intrinsics, find_corners,
};
use laserprof_sim::chessboard::{
    Look, ViewEncoding, render_set, test_board_9x6, vga_test_camera, vga_test_poses,
};
use nalgebra::Vector2;

fn bench(c: &mut Criterion) {
    let k = vga_test_camera();
    let board = test_board_9x6();
    let range = vga_test_poses();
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
    let img =
        ChannelImage::from_dynamic(&image::load_from_memory(png).unwrap(), ColourChannel::Luma);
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
        b.iter(|| {
            calibrate_intrinsics(&views, &geom, 640, 480, &CalibrationOptions::default()).unwrap()
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
