//! Ground truth by simulation: accelerometer readings of known robot attitudes, through a
//! simulated sensor with datasheet-size errors mounted askew, a multi-position calibration and
//! a reference alignment, back to this crate's pitch and roll.

#![allow(clippy::unwrap_used)] // a failure is the test's verdict

use std::path::Path;

use laserprof_accel::{
    CalibrationModel, Normalisation, Reference, TiltPipeline, align_references, average_window,
    calibrate_multi_position,
};
use laserprof_pipe::Attitude;
use laserprof_pipe::accel::{StopReading, robot_vector_from_accel, stop_attitudes};
use laserprof_pipe::scan_layout::StopInfo;
use laserprof_sim::accel::{AccelSensor, random_directions, specific_force, static_set};
use nalgebra::{Rotation3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const SAMPLES: usize = 200;

fn stop(n: u32) -> StopInfo {
    StopInfo {
        stop: n,
        increment_in: 0.5,
        distance_in: 0.5 * f64::from(n),
        roll_deg: 0.0,
        pitch_deg: 0.0,
        u_roll_deg: None,
        u_pitch_deg: None,
    }
}

/// A calibrated, aligned pipeline for a random sensor mounted 2-3 deg askew.
fn pipeline(sensor: &AccelSensor, rng: &mut ChaCha8Rng) -> TiltPipeline {
    let norm = Normalisation::default();
    let dirs = random_directions(30, rng);
    let sim = static_set(sensor, &dirs, SAMPLES, 100.0, 7).unwrap();
    let poses: Vec<_> = sim
        .chunks(SAMPLES)
        .map(|c| {
            let samples: Vec<laserprof_accel::Sample> = c
                .iter()
                .enumerate()
                .map(|(i, s)| laserprof_accel::Sample {
                    t: s.t,
                    v: Vector3::from(s.v),
                    pose: None,
                    line: i as u64 + 2,
                })
                .collect();
            average_window(&samples, "pose", &norm).unwrap()
        })
        .collect();
    let cal = calibrate_multi_position(&poses, CalibrationModel::Triangular9).unwrap();
    let calibrated = TiltPipeline {
        normalisation: norm,
        noise_sd: Vector3::from(cal.reading_noise_sd),
        calibration: Some(cal),
        alignment: None,
    };
    // Reference attitudes (accel's convention): level, nose down 15 deg, left side up 15 deg.
    let refs: Vec<Reference> = [(0.0, 0.0), (15f64, 0.0), (0.0, 15f64)]
        .iter()
        .enumerate()
        .map(|(i, &(p, r))| {
            let robot = specific_force(p.to_radians(), r.to_radians());
            let sim = static_set(sensor, &[robot], SAMPLES, 100.0, 100 + i as u64).unwrap();
            let mean =
                sim.iter().map(|s| Vector3::from(s.v)).sum::<Vector3<f64>>() / SAMPLES as f64;
            Reference {
                measured: calibrated.specific_force(&mean).0,
                robot,
                weight: 1.0,
            }
        })
        .collect();
    TiltPipeline {
        alignment: Some(align_references(&refs).unwrap()),
        ..calibrated
    }
}

#[test]
fn calibrated_aligned_readings_give_the_true_pitch_and_roll() {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let mut sensor = AccelSensor::random(1e-3, &mut rng);
    let mount = Rotation3::from_euler_angles(0.04, -0.05, 0.3);
    let m = mount.matrix();
    sensor.mounting = std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]));
    let pipeline = pipeline(&sensor, &mut rng);
    // True attitudes in this crate's convention (nose up, CCW from behind): a pipe robot's
    // range, up to 20 deg of pitch and 30 deg of roll.
    let truth: Vec<Attitude> = (0..12)
        .map(|i| {
            let f = f64::from(i);
            Attitude {
                pitch: (20.0 * (0.7 * f).sin()).to_radians(),
                roll: (30.0 * (0.4 * f + 1.0).cos()).to_radians(),
            }
        })
        .collect();
    let stops: Vec<StopInfo> = (1..=12).map(stop).collect();
    let mut readings = Vec::new();
    for (s, a) in stops.iter().zip(&truth) {
        // The specific force in accel's frame: this crate's up vector, y up -> z up, z right
        // -> -y (left).
        let up = a.up_in_robot();
        let g = Vector3::new(up.x, -up.z, up.y);
        assert!((robot_vector_from_accel(&g) - up).norm() < 1e-15);
        for _ in 0..50 {
            readings.push(StopReading {
                stop: s.stop,
                v: Vector3::from(sensor.read(&g, &mut rng)),
                line: readings.len() + 2,
            });
        }
    }
    let got = stop_attitudes(&pipeline, &stops, &readings, Path::new("sim")).unwrap();
    let mut worst: f64 = 0.0;
    for (g, a) in got.iter().zip(&truth) {
        let g = g.as_ref().unwrap();
        assert_eq!(g.readings, 50);
        let dp = (g.attitude.pitch - a.pitch).to_degrees().abs();
        let dr = (g.attitude.roll - a.roll).to_degrees().abs();
        worst = worst.max(dp).max(dr);
        // 1 mg of noise over 50 readings: ~0.008 deg per angle from noise.
        assert!(g.u_pitch.to_degrees() > 0.001 && g.u_pitch.to_degrees() < 0.05);
    }
    eprintln!("worst pitch/roll error {worst:.4} deg");
    // laserprof-accel's own study: calibrated tilt within 0.05 deg RMS over +/-60 deg; the
    // alignment from three 200-sample references adds ~0.01 deg. 0.1 deg is a bound such data
    // meets and a frame or sign slip (degrees or tens of degrees) does not.
    assert!(worst < 0.1, "{worst}");
}

#[test]
fn unknown_stops_and_stops_without_readings() {
    let pipeline = TiltPipeline {
        normalisation: Normalisation::default(),
        calibration: None,
        alignment: None,
        noise_sd: Vector3::repeat(1e-3),
    };
    let stops = [stop(1), stop(2)];
    let level = |stop, line| StopReading {
        stop,
        v: Vector3::new(0.0, 0.0, 1.0),
        line,
    };
    let e = stop_attitudes(
        &pipeline,
        &stops,
        &[level(1, 2), level(5, 3)],
        Path::new("r.csv"),
    )
    .unwrap_err();
    assert!(e.to_string().contains("r.csv:3: stop 5"), "{e}");
    let got = stop_attitudes(
        &pipeline,
        &stops,
        &[level(1, 2), level(1, 3)],
        Path::new("r.csv"),
    )
    .unwrap();
    let first = got[0].as_ref().unwrap();
    assert_eq!(first.attitude, Attitude::default());
    // Two readings halve the noise variance.
    assert!((first.u_roll - 1e-3 / 2f64.sqrt()).abs() < 1e-12);
    assert!(
        got[1]
            .as_ref()
            .unwrap_err()
            .contains("stop 2: no accelerometer readings")
    );
}
