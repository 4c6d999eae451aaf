//! Ground truth by simulation: calibration coverage, tilt accuracy, alignment, and the
//! dissertation's own numbers.

#![allow(clippy::unwrap_used)] // test helpers: a failure is the test's verdict

use laserprof_accel::{
    AccelError, CalibrationModel, DetectionParams, Normalisation, Reference, Sample, SeedMatrix,
    StaticPose, TiltAxis, TiltForm, TiltPipeline, align_level, align_references, average_window,
    calibrate_multi_position, detect_static_intervals, reference_direction,
};
use laserprof_sim::accel::{
    AccelSample, AccelSensor, continuous_log, random_attitudes, random_directions, specific_force,
    static_set,
};
use nalgebra::{Rotation3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const SAMPLES_PER_POSE: usize = 200;

fn to_samples(sim: &[AccelSample]) -> Vec<Sample> {
    sim.iter()
        .enumerate()
        .map(|(i, s)| Sample {
            t: s.t,
            v: Vector3::from(s.v),
            pose: Some(format!("p{}", s.pose)),
            line: i as u64 + 2,
        })
        .collect()
}

fn poses_of(sim: &[AccelSample], norm: &Normalisation) -> Vec<StaticPose> {
    let samples = to_samples(sim);
    samples
        .chunks(SAMPLES_PER_POSE)
        .enumerate()
        .map(|(i, c)| average_window(c, &format!("p{i}"), norm).unwrap())
        .collect()
}

/// Over `trials` seeded trials (30 poses, 1 mg noise, 14-bit ADC, 200 samples per pose): the
/// per-parameter and joint coverage of |estimate - truth| <= 3 SE, and per parameter the RMS of
/// the z-scores (estimate - truth) / SE.
fn coverage(trials: u64) -> (Vec<f64>, f64, Vec<f64>) {
    let mut per = [0usize; 9];
    let mut z2 = [0.0; 9];
    let mut joint = 0usize;
    for trial in 0..trials {
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + trial);
        let sensor = AccelSensor::random(1e-3, &mut rng);
        let dirs = random_directions(30, &mut rng);
        let sim = static_set(&sensor, &dirs, SAMPLES_PER_POSE, 100.0, 5000 + trial).unwrap();
        let poses = poses_of(&sim, &Normalisation::default());
        let cal = calibrate_multi_position(&poses, CalibrationModel::Triangular9).unwrap();
        let truth: Vec<f64> = sensor
            .bias_v
            .iter()
            .copied()
            .chain(sensor.sensitivity_v_per_g.iter().map(|s| 1.0 / s))
            .chain(sensor.misalignment.iter().copied())
            .collect();
        let mut all = true;
        for (i, p) in cal.parameters.iter().enumerate() {
            let ok = (p.value - truth[i]).abs() <= 3.0 * p.se;
            z2[i] += ((p.value - truth[i]) / p.se).powi(2);
            per[i] += usize::from(ok);
            all &= ok;
        }
        joint += usize::from(all);
    }
    let n = trials as f64;
    let rms_z: Vec<f64> = z2.iter().map(|s| (s / n).sqrt()).collect();
    eprintln!("{trials} trials: RMS of (estimate - truth)/SE per parameter {rms_z:.3?}");
    (
        per.iter().map(|&c| c as f64 / n).collect(),
        joint as f64 / n,
        rms_z,
    )
}

/// The 200-trial study of BENCHMARKS.md (about 0.3 s, so it runs by default):
/// `cargo test -p laserprof-accel --test integration sim_recovery::within_3_se -- --nocapture`
#[test]
fn calibration_recovers_truth_within_3_se_in_200_trials() {
    let (per, joint, _) = coverage(200);
    eprintln!("200 trials: per-parameter coverage {per:?}, joint (all 9 at once) {joint}");
    assert!(per.iter().all(|&c| c >= 0.95), "{per:?}");
    assert!(joint >= 0.95, "{joint}");
}

/// Coverage alone would pass with standard errors twice too large; the RMS of the z-scores is 1
/// when they are right. Its sampling SD over n trials is about sqrt(1 / 2n): 0.05 at 200 trials,
/// where one parameter of nine reaches 1.20 (BENCHMARKS.md), 0.022 at the 1000 here, so
/// 0.85-1.15 is about seven of them either way (1.5 s):
/// `cargo test -p laserprof-accel --test integration sim_recovery::honest -- --nocapture`
#[test]
fn standard_errors_are_honest_rms_z_within_0_85_to_1_15_over_1000_trials() {
    let (_, _, rms_z) = coverage(1000);
    assert!(
        rms_z.iter().all(|z| (0.85..=1.15).contains(z)),
        "RMS of the z-scores per parameter: {rms_z:.3?}"
    );
}

/// RMS pitch and roll error (deg) over random attitudes within +/-60 deg, with and without
/// the calibration, for one seeded sensor.
fn tilt_errors(seed: u64, attitudes: usize) -> (f64, f64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let sensor = AccelSensor::random(1e-3, &mut rng);
    let dirs = random_directions(30, &mut rng);
    let sim = static_set(&sensor, &dirs, SAMPLES_PER_POSE, 100.0, seed + 1).unwrap();
    let poses = poses_of(&sim, &Normalisation::default());
    let cal = calibrate_multi_position(&poses, CalibrationModel::Triangular9).unwrap();
    let calibrated = TiltPipeline {
        normalisation: Normalisation::default(),
        calibration: Some(cal),
        alignment: None,
        noise_sd: Vector3::zeros(),
    };
    // Without calibration: the datasheet's nominal zero-g 1.65 V and 0.66 V/g in Eq. 6.3.
    let nominal = TiltPipeline {
        normalisation: Normalisation::new([0.99; 3], [2.31; 3], None).unwrap(),
        calibration: None,
        alignment: None,
        noise_sd: Vector3::zeros(),
    };
    let atts = random_attitudes(attitudes, 60f64.to_radians(), &mut rng);
    let forces: Vec<Vector3<f64>> = atts.iter().map(|&(p, r)| specific_force(p, r)).collect();
    let sim = static_set(&sensor, &forces, SAMPLES_PER_POSE, 100.0, seed + 2).unwrap();
    let means: Vec<Vector3<f64>> = poses_of(&sim, &Normalisation::default())
        .iter()
        .map(StaticPose::mean_vector)
        .collect();
    let rms = |pipeline: &TiltPipeline| {
        let tilts = pipeline.tilt_batch(&means, TiltForm::Atan2);
        let mut ss = 0.0;
        for (t, &(p, r)) in tilts.iter().zip(&atts) {
            ss += (t.pitch.unwrap().value_rad - p).to_degrees().powi(2);
            ss += (t.roll.unwrap().value_rad - r).to_degrees().powi(2);
        }
        (ss / (2 * atts.len()) as f64).sqrt()
    };
    (rms(&calibrated), rms(&nominal))
}

#[test]
fn calibrated_tilt_is_within_0_05_deg_rms() {
    for seed in [11, 12, 13] {
        let (with, without) = tilt_errors(seed, 100);
        eprintln!("seed {seed}: RMS tilt error {with:.4} deg calibrated, {without:.3} deg nominal");
        assert!(with <= 0.05, "{with}");
        assert!(without > 10.0 * with);
    }
}

fn window_mean(
    sensor: &AccelSensor,
    g: Vector3<f64>,
    n: usize,
    seed: u64,
    norm: &Normalisation,
) -> Vector3<f64> {
    let sim = static_set(sensor, &[g], n, 100.0, seed).unwrap();
    average_window(&to_samples(&sim), "w", norm)
        .unwrap()
        .mean_vector()
}

/// Angle of the rotation between two rotation matrices, deg (robust near zero).
fn rotation_error_deg(a: &nalgebra::Matrix3<f64>, b: &nalgebra::Matrix3<f64>) -> f64 {
    (2.0 * ((a - b).norm() / 8f64.sqrt()).min(1.0).asin()).to_degrees()
}

/// Level + one reference tilted 30 deg about y, 10 000 samples per window (about 1 s at the
/// the dissertation's 11 kHz), ideal sensor with 1 mg noise and the 14-bit ADC, 20 seeded
/// mountings. `cargo test -p laserprof-accel --test integration sim_recovery::alignment -- --nocapture` prints
/// the distribution recorded in BENCHMARKS.md.
#[test]
fn alignment_from_level_and_one_tilt_is_within_0_01_deg() {
    let norm = Normalisation::new([0.99; 3], [2.31; 3], None).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(404);
    let mut full = Vec::new();
    let mut level_only = Vec::new();
    for seed in 0..20u64 {
        let [roll, pitch, yaw] = [0; 3].map(|_| rand::Rng::random_range(&mut rng, -5.0f64..5.0));
        let truth =
            Rotation3::from_euler_angles(roll.to_radians(), pitch.to_radians(), yaw.to_radians());
        let mut sensor = AccelSensor::ideal(1e-3);
        sensor.mounting = [0, 1, 2].map(|r| [0, 1, 2].map(|c| truth.matrix()[(r, c)]));
        let level = window_mean(&sensor, Vector3::z(), 10_000, seed, &norm);
        let tilted_dir = reference_direction(30f64.to_radians(), TiltAxis::Y);
        let tilted = window_mean(&sensor, tilted_dir, 10_000, seed + 100, &norm);
        let a = align_references(&[
            Reference {
                measured: level,
                robot: Vector3::z(),
                weight: 1.0,
            },
            Reference {
                measured: tilted,
                robot: tilted_dir,
                weight: 1.0,
            },
        ])
        .unwrap();
        full.push(rotation_error_deg(&a.matrix3(), truth.matrix()));
        // Level alone: the two observable angles, yaw unobservable.
        let l = align_level(&level).unwrap();
        assert!(l.mount_yaw_deg.is_none());
        level_only.push(
            (l.mount_roll_deg.unwrap() - roll)
                .abs()
                .max((l.mount_pitch_deg.unwrap() - pitch).abs()),
        );
    }
    full.sort_by(f64::total_cmp);
    level_only.sort_by(f64::total_cmp);
    eprintln!(
        "alignment error over 20 mountings: full rotation median {:.5} max {:.5} deg; level-only pitch/roll median {:.5} max {:.5} deg",
        full[10], full[19], level_only[10], level_only[19]
    );
    assert!(full[19] < 0.01, "{full:?}");
    assert!(level_only[19] < 0.01, "{level_only:?}");
}

#[test]
fn seed_matrix_reproduces_the_seed_angles_and_defect() {
    let seed = SeedMatrix::parse(
        "0.9922,-0.1233,-0.0182;0.1232,0.9924,-5.5546e-3;0.0191,3.0409e-3,1.0225",
    )
    .unwrap();
    assert!((seed.defect().column_norms[2] - 1.0227).abs() < 5e-5);
    // The level reading the dissertation solved Eq. 6.4 for: v M = (0, 0, -1).
    let level = seed.matrix().transpose().try_inverse().unwrap() * Vector3::new(0.0, 0.0, -1.0);
    let vp = seed.apply(&level);
    assert!((vp - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
    // Eq. 6.9/6.10 as the dissertation writes them, on V': 90 deg each when level.
    let theta_y = (vp.x / vp.x.hypot(vp.z)).acos().to_degrees();
    let theta_x = (vp.y / vp.y.hypot(vp.z)).acos().to_degrees();
    assert!((theta_y - 90.0).abs() < 1e-9 && (theta_x - 90.0).abs() < 1e-9);
    // The same through the library, both forms.
    let pipeline = TiltPipeline {
        normalisation: Normalisation::default(),
        calibration: None,
        alignment: Some(seed.alignment()),
        noise_sd: Vector3::zeros(),
    };
    let s = pipeline.tilt(&level, TiltForm::Seed);
    assert!((s.pitch.unwrap().value_rad.to_degrees() - theta_y).abs() < 1e-9);
    assert!((s.roll.unwrap().value_rad.to_degrees() - theta_x).abs() < 1e-9);
    let a = pipeline.tilt(&level, TiltForm::Atan2);
    assert!(a.pitch.unwrap().value_rad.abs() < 1e-12 && a.roll.unwrap().value_rad.abs() < 1e-12);
    // A reading 10 deg nose-down through the dissertation's matrix: Eq. 6.9 gives 80 deg, atan2 10
    // deg.
    let g = specific_force(10f64.to_radians(), 0.0);
    let v = seed.matrix().transpose().try_inverse().unwrap() * -g;
    let theta = (seed.apply(&v).x / seed.apply(&v).x.hypot(seed.apply(&v).z))
        .acos()
        .to_degrees();
    assert!((theta - 80.0).abs() < 1e-9);
    assert!(
        (pipeline
            .tilt(&v, TiltForm::Seed)
            .pitch
            .unwrap()
            .value_rad
            .to_degrees()
            - 80.0)
            .abs()
            < 1e-9
    );
    assert!(
        (pipeline
            .tilt(&v, TiltForm::Atan2)
            .pitch
            .unwrap()
            .value_rad
            .to_degrees()
            - 10.0)
            .abs()
            < 1e-9
    );
}

#[test]
fn continuous_log_is_segmented_and_calibrated() {
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let sensor = AccelSensor::random(1e-3, &mut rng);
    let dirs = random_directions(20, &mut rng);
    let log = continuous_log(&sensor, &dirs, 3.0, 1.5, 100.0, 78).unwrap();
    let samples = to_samples(&log);
    let d = detect_static_intervals(&samples, &DetectionParams::default()).unwrap();
    assert_eq!(d.intervals.len(), 20, "{:?}", d.trials);
    // Every detected interval lies inside one static stretch.
    for r in &d.intervals {
        assert!(log[r.clone()].iter().all(|s| !s.moving));
    }
    let poses: Vec<StaticPose> = d
        .intervals
        .iter()
        .enumerate()
        .map(|(i, r)| {
            average_window(
                &samples[r.clone()],
                &format!("interval-{i}"),
                &Normalisation::default(),
            )
            .unwrap()
        })
        .collect();
    let cal = calibrate_multi_position(&poses, CalibrationModel::Triangular9).unwrap();
    assert!((Vector3::from(cal.bias) - Vector3::from(sensor.bias_v)).norm() < 1e-3);
    assert!(cal.residual_rms_g < 2e-4);
}

#[test]
fn aic_prefers_the_9_parameter_model() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let sensor = AccelSensor::random(1e-3, &mut rng);
    let dirs = random_directions(30, &mut rng);
    let poses = poses_of(
        &static_set(&sensor, &dirs, SAMPLES_PER_POSE, 100.0, 6).unwrap(),
        &Normalisation::default(),
    );
    let nine = calibrate_multi_position(&poses, CalibrationModel::Triangular9).unwrap();
    let twelve = calibrate_multi_position(&poses, CalibrationModel::Affine12).unwrap();
    assert_eq!(twelve.rank, 9);
    // Same fit (up to convergence), 3 more nominal parameters: AIC differs by about 6.
    assert!((nine.residual_rms_g - twelve.residual_rms_g).abs() < 1e-3 * nine.residual_rms_g);
    assert!(nine.aic < twelve.aic);
    assert!((twelve.aic - nine.aic - 6.0).abs() < 0.1);
}

#[test]
fn poses_in_one_plane_are_refused() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let sensor = AccelSensor::random(1e-3, &mut rng);
    // Rotating about x only: every pose has Gx = 0.
    let dirs: Vec<Vector3<f64>> = (0..20)
        .map(|i| specific_force(0.0, i as f64 * 0.3))
        .collect();
    let poses = poses_of(
        &static_set(&sensor, &dirs, SAMPLES_PER_POSE, 100.0, 1).unwrap(),
        &Normalisation::default(),
    );
    let e = calibrate_multi_position(&poses, CalibrationModel::Triangular9).unwrap_err();
    assert!(matches!(e, AccelError::Degenerate(_)), "{e}");
}

/// The propagated calibration uncertainty of an angle matches the actual scatter of the angle
/// over seeded calibrations: RMS of (error / u) near 1 for a noise-free reading.
#[test]
fn propagated_calibration_uncertainty_matches_the_scatter() {
    let (pitch, roll) = (25f64.to_radians(), -40f64.to_radians());
    let g = specific_force(pitch, roll);
    let (mut zp, mut zr) = (0.0, 0.0);
    let trials = 100;
    for trial in 0..trials {
        let mut rng = ChaCha8Rng::seed_from_u64(9000 + trial);
        let sensor = AccelSensor::random(1e-3, &mut rng);
        let dirs = random_directions(30, &mut rng);
        let sim = static_set(&sensor, &dirs, SAMPLES_PER_POSE, 100.0, 7000 + trial).unwrap();
        let cal = calibrate_multi_position(
            &poses_of(&sim, &Normalisation::default()),
            CalibrationModel::Triangular9,
        )
        .unwrap();
        let exact =
            Vector3::from(sensor.bias_v) + sensor.calibration_matrix().try_inverse().unwrap() * g;
        let pipeline = TiltPipeline {
            normalisation: Normalisation::default(),
            calibration: Some(cal),
            alignment: None,
            noise_sd: Vector3::zeros(),
        };
        let t = pipeline.tilt(&exact, TiltForm::Atan2);
        let (p, r) = (t.pitch.unwrap(), t.roll.unwrap());
        zp += ((p.value_rad - pitch) / p.u_rad).powi(2);
        zr += ((r.value_rad - roll) / r.u_rad).powi(2);
    }
    let (zp, zr) = ((zp / trials as f64).sqrt(), (zr / trials as f64).sqrt());
    eprintln!("RMS (error / propagated u) over {trials} calibrations: pitch {zp:.3}, roll {zr:.3}");
    assert!(
        (0.75..1.3).contains(&zp) && (0.75..1.3).contains(&zr),
        "{zp} {zr}"
    );
}
