//! Geometry costs per ring and per stop: centroids (polygon vs polar), diameters, the fits,
//! the correction of one stop, and a scan of 88 stops sequential vs parallel.
//!
//! `cargo bench -p laserprof-pipe --bench geometry`
#![allow(clippy::unwrap_used)] // benches: a failed unwrap is a failed run

use criterion::{Criterion, criterion_group, criterion_main};
use laserprof_pipe::fit::{fit_circle_taubin, fit_ellipse_halir_flusser};
use laserprof_pipe::ovality::DEFAULT_DIAMETER_DIRECTIONS;
use laserprof_pipe::{
    Attitude, CentroidMethod, CorrectionOptions, RadialSample, SectionGeometry, StopRings,
    ValidRing, correct_stop, correct_stops, correct_stops_par, ring_centroid,
};
use laserprof_sim::pipe::{PipeShape, ScanSpec, SimNoise, simulate_scan};

fn scan() -> Vec<StopRings> {
    let spec = ScanSpec {
        pipe: PipeShape::round(6.0),
        pq: 32.358,
        stops: 88,
        stop_spacing: 1.82,
        start_x: 0.0,
        angular_stops: 200,
        axis_height: 1.0,
        lateral_offset: 0.0,
        meander_amplitude_rad: 0.2,
        meander_period_stops: 44.0,
        roll_amplitude_rad: 0.1,
        bumps: Vec::new(),
        encoder_pulses_per_length: 179.049311,
        noise: SimNoise {
            radius_sigma: 0.0015,
            accel_sigma_g: 0.0,
            seed: 1,
        },
    };
    let conv = |r: &[laserprof_sim::pipe::SimSample]| -> Vec<RadialSample> {
        r.iter()
            .map(|s| RadialSample {
                angle_rad: s.angle_rad,
                radius: s.radius.unwrap_or(0.0),
            })
            .collect()
    };
    simulate_scan(&spec)
        .unwrap()
        .stops
        .iter()
        .map(|s| StopRings {
            rear: conv(&s.rear),
            front: conv(&s.front),
            attitude: Attitude {
                pitch: s.accel.pitch_rad,
                roll: s.accel.roll_rad,
            },
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let stops = scan();
    let ring = ValidRing::new("rear", &stops[10].rear).unwrap();
    let points = ring.points();
    let mut g = c.benchmark_group("ring_200");
    g.bench_function("centroid_polygon", |b| {
        b.iter(|| ring_centroid("r", &ring, CentroidMethod::Polygon).unwrap())
    });
    g.bench_function("centroid_polar", |b| {
        b.iter(|| ring_centroid("r", &ring, CentroidMethod::Polar).unwrap())
    });
    g.bench_function("geometry_180_diameters", |b| {
        b.iter(|| SectionGeometry::of_polygon("r", &points, DEFAULT_DIAMETER_DIRECTIONS).unwrap())
    });
    g.bench_function("fit_circle_taubin", |b| {
        b.iter(|| fit_circle_taubin("r", &points).unwrap())
    });
    g.bench_function("fit_ellipse_halir_flusser", |b| {
        b.iter(|| fit_ellipse_halir_flusser("r", &points).unwrap())
    });
    g.finish();
    let options = CorrectionOptions::default();
    let s = &stops[10];
    c.bench_function("correct_stop_2x200", |b| {
        b.iter(|| correct_stop(&s.rear, &s.front, 32.358, &s.attitude, &options).unwrap())
    });
    let mut g = c.benchmark_group("scan_88_stops");
    g.sample_size(20);
    g.bench_function("sequential", |b| {
        b.iter(|| correct_stops(&stops, 32.358, &options))
    });
    g.bench_function("parallel", |b| {
        b.iter(|| correct_stops_par(&stops, 32.358, &options))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
