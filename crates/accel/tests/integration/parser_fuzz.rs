//! The text parsers of laserprof-accel fed random and mutated input: readings files, the
//! dissertation's matrix and calibration files give data or an error naming their source, and
//! never panic; a calibration file that loads gives angles without panicking.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use std::sync::OnceLock;

use laserprof_accel::{
    CalibrationFile, CalibrationModel, Normalisation, ReadingSetup, ReadingUnit, SeedMatrix,
    StaticPose, TiltForm, TiltPipeline, average_window, calibrate_multi_position,
    parse_readings_csv,
};
use laserprof_sim::accel::{AccelSensor, random_directions, static_set};
use nalgebra::Vector3;
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::support;
use support::mutation::{mutated, random_text};

const SOURCE: &str = "fuzzed-input.csv";

const READINGS: &str = "# a comment\nt,vx,vy,vz,pose\n0,0.01,0.02,0.99,a\n0.01,0.0,0.0,1.0,a\n\
0.02,0.1,0,0.98,b\n0.03,-0.1,0.2,0.97,b\n";

/// A calibration file of a simulated sensor (12 poses), as JSON.
fn calibration_json() -> &'static str {
    static JSON: OnceLock<String> = OnceLock::new();
    JSON.get_or_init(|| {
        let mut rng = ChaCha8Rng::seed_from_u64(31);
        let sensor = AccelSensor::random(1e-3, &mut rng);
        let dirs = random_directions(12, &mut rng);
        let sim = static_set(&sensor, &dirs, 20, 100.0, 32).unwrap();
        let norm = Normalisation::default();
        let poses: Vec<StaticPose> = sim
            .chunks(20)
            .enumerate()
            .map(|(i, chunk)| {
                let samples: Vec<_> = chunk
                    .iter()
                    .enumerate()
                    .map(|(j, s)| laserprof_accel::Sample {
                        t: s.t,
                        v: Vector3::from(s.v),
                        pose: None,
                        line: j as u64 + 2,
                    })
                    .collect();
                average_window(&samples, &format!("p{i}"), &norm).unwrap()
            })
            .collect();
        let cal = calibrate_multi_position(&poses, CalibrationModel::Triangular9).unwrap();
        let setup = ReadingSetup {
            unit: ReadingUnit::Volts,
            normalisation: norm,
        };
        CalibrationFile::new("test", setup, cal).to_json().unwrap()
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn readings_give_finite_samples_or_an_error_naming_the_source(
        text in prop_oneof![mutated(READINGS), random_text()]
    ) {
        for unit in [ReadingUnit::Volts, ReadingUnit::Counts] {
            match parse_readings_csv(&text, SOURCE, unit) {
                Ok(samples) => {
                    prop_assert!(!samples.is_empty());
                    for s in samples {
                        prop_assert!(s.v.iter().all(|x| x.is_finite()));
                        prop_assert!(s.line >= 1);
                    }
                }
                Err(e) => {
                    let message = e.to_string();
                    prop_assert!(message.contains(SOURCE), "{message}");
                }
            }
        }
    }

    #[test]
    fn seed_matrices_parse_or_say_why(
        text in prop_oneof![
            mutated("0.9922,-0.1233,-0.0182;0.1232,0.9924,-5.5546e-3;0.0191,3.0409e-3,1.0225"),
            random_text(),
        ]
    ) {
        match SeedMatrix::parse(&text) {
            Ok(m) => prop_assert!(m.matrix().iter().all(|x| x.is_finite())),
            Err(e) => prop_assert!(e.to_string().contains("matrix"), "{e}"),
        }
    }

    #[test]
    fn calibration_files_load_or_name_the_file(text in mutated(calibration_json())) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("fuzzed-calibration.json");
        std::fs::write(&path, &text).unwrap();
        match CalibrationFile::load(&path) {
            Ok(file) => {
                // What loads is usable: angles of a level reading, without a panic.
                let pipeline = TiltPipeline {
                    normalisation: file.reading.normalisation,
                    calibration: Some(file.calibration),
                    alignment: file.alignment,
                    noise_sd: Vector3::repeat(1e-3),
                };
                let tilt = pipeline.tilt(&Vector3::new(0.0, 0.0, 1.0), TiltForm::Atan2);
                for angle in [tilt.pitch, tilt.roll].into_iter().flatten() {
                    prop_assert!(!angle.value_rad.is_infinite(), "{angle:?}");
                }
            }
            Err(e) => {
                let message = e.to_string();
                prop_assert!(message.contains("fuzzed-calibration.json"), "{message}");
            }
        }
    }
}
