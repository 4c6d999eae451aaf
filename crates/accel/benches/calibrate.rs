//! Calibration and tilt throughput. The six-position closed form is the baseline for the LM
//! fits; the sequential tilt map is the baseline for the rayon batch.
//!
//! `cargo bench -p laserprof-accel --bench calibrate`

#![allow(clippy::unwrap_used)] // bench set-up: a failure aborts the bench

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use laserprof_accel::{
    CalibrationModel, Normalisation, Sample, StaticPose, TiltForm, TiltPipeline, average_window,
    calibrate_multi_position, calibrate_six_position,
};
use laserprof_sim::accel::{AccelSensor, random_directions, static_set};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn poses(forces: &[Vector3<f64>], labels: &[String], sensor: &AccelSensor) -> Vec<StaticPose> {
    let sim = static_set(sensor, forces, 200, 100.0, 2).unwrap();
    let samples: Vec<Sample> = sim
        .iter()
        .map(|s| Sample {
            t: s.t,
            v: Vector3::from(s.v),
            pose: None,
            line: 0,
        })
        .collect();
    samples
        .chunks(200)
        .zip(labels)
        .map(|(c, l)| average_window(c, l, &Normalisation::default()).unwrap())
        .collect()
}

fn bench(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let sensor = AccelSensor::random(1e-3, &mut rng);
    let dirs = random_directions(30, &mut rng);
    let labels: Vec<String> = (0..30).map(|i| format!("p{i}")).collect();
    let thirty = poses(&dirs, &labels, &sensor);
    let six_forces = [
        Vector3::x(),
        -Vector3::x(),
        Vector3::y(),
        -Vector3::y(),
        Vector3::z(),
        -Vector3::z(),
    ];
    let six_labels: Vec<String> = ["+x", "-x", "+y", "-y", "+z", "-z"]
        .map(String::from)
        .to_vec();
    let six = poses(&six_forces, &six_labels, &sensor);

    c.bench_function("six_position_closed_form", |b| {
        b.iter(|| calibrate_six_position(black_box(&six)).unwrap())
    });
    c.bench_function("lm_9_parameter_30_poses", |b| {
        b.iter(|| {
            calibrate_multi_position(black_box(&thirty), CalibrationModel::Triangular9).unwrap()
        })
    });
    c.bench_function("lm_12_parameter_30_poses", |b| {
        b.iter(|| calibrate_multi_position(black_box(&thirty), CalibrationModel::Affine12).unwrap())
    });

    let cal = calibrate_multi_position(&thirty, CalibrationModel::Triangular9).unwrap();
    let pipeline = TiltPipeline {
        normalisation: Normalisation::default(),
        calibration: Some(cal),
        alignment: None,
        noise_sd: Vector3::repeat(6.6e-4),
    };
    let raws: Vec<Vector3<f64>> = (0..100_000)
        .map(|i| {
            let a = i as f64 * 1e-4;
            Vector3::new(1.65 + 0.3 * a.sin(), 1.65 + 0.3 * a.cos(), 2.2)
        })
        .collect();
    let mut g = c.benchmark_group("tilt_100k_readings");
    g.sample_size(10);
    g.bench_function("sequential", |b| {
        b.iter(|| {
            raws.iter()
                .map(|r| pipeline.tilt(r, TiltForm::Atan2))
                .collect::<Vec<_>>()
        })
    });
    g.bench_function("rayon_batch", |b| {
        b.iter(|| pipeline.tilt_batch(black_box(&raws), TiltForm::Atan2))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
