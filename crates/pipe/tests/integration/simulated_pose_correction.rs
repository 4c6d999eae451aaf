//! Ground truth by simulation: the dissertation's chapter-4 example and whole scans through the
//! laserprof-sim chapter-4 simulator, back through the pose estimate and the frame chain.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use std::f64::consts::TAU;

use laserprof_pipe::misalignment::erroneous_ovality_pct;
use laserprof_pipe::ovality::DEFAULT_DIAMETER_DIRECTIONS;
use laserprof_pipe::{
    Attitude, CentroidMethod, ChainKind, CorrectionOptions, PoseEstimate, RadialSample,
    SectionGeometry, SectionPoint, correct_stop,
};
use laserprof_sim::pipe::{
    Bump, Hole, OffsetEllipse, PipeShape, RobotPose, ScanSpec, SimNoise, SimSample, Weld,
    simulate_scan, simulate_stop,
};

const PQ: f64 = 32.358;

fn samples(ring: &[SimSample]) -> Vec<RadialSample> {
    ring.iter()
        .map(|s| RadialSample {
            angle_rad: s.angle_rad,
            radius: s.radius.unwrap_or(f64::NAN),
        })
        .collect()
}

fn as_samples(ring: &[(f64, f64)]) -> Vec<RadialSample> {
    ring.iter()
        .map(|&(angle_rad, radius)| RadialSample { angle_rad, radius })
        .collect()
}

#[test]
fn seed_example_through_the_simulator_and_back() {
    let model = OffsetEllipse::new(6.0, PQ, (0.5, 2.0), (3.0, 3.5)).unwrap();
    let rear = as_samples(&model.ring(false, 30));
    let front = as_samples(&model.ring(true, 30));
    let pose = PoseEstimate::from_rings(&rear, &front, PQ, CentroidMethod::Polar).unwrap();
    let close = |a: f64, b: f64| (a - b).abs() < 5e-7;
    assert!(
        close(pose.theta_h.to_degrees(), 4.417932),
        "{}",
        pose.theta_h.to_degrees()
    );
    assert!(
        close(pose.theta_v.to_degrees(), 2.654125),
        "{}",
        pose.theta_v.to_degrees()
    );
    assert!(close(pose.phi.to_degrees(), 30.963757));
    assert!(close(pose.rear_offset.z, 0.5) && close(pose.rear_offset.y, 2.0));
    assert!(close(pose.front_offset.z, 3.0) && close(pose.front_offset.y, 3.5));
    // The dissertation's polygon form of Green's theorem with its 30 points is off by a few 0.01
    // deg.
    let poly = PoseEstimate::from_rings(&rear, &front, PQ, CentroidMethod::Polygon).unwrap();
    let err_h = (poly.theta_h - pose.theta_h).to_degrees().abs();
    assert!(err_h > 0.01 && err_h < 0.1, "{err_h}");
}

#[test]
fn seed_example_corrected_in_a_round_pipe() {
    // The dissertation's 4.2.7-4.2.8 example: roll 10 deg, pipe pitch 7.5 deg.
    let mut pipe = PipeShape::round(6.0);
    pipe.grade_rad = 7.5f64.to_radians();
    let seed_pose = RobotPose::from_seed_offsets(PQ, (0.5, 2.0), (3.0, 3.5));
    // Roll the whole robot about the pipe axis until its accelerometer reads the dissertation's
    // theta_R = 10 deg: in a round pipe its rings and offsets are unchanged.
    let up = nalgebra::Vector3::new(pipe.grade_rad.sin(), pipe.grade_rad.cos(), 0.0);
    let roll_of = |beta: f64| {
        let turn = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::x_axis(), beta);
        let u = (turn.matrix() * seed_pose.axes).transpose() * up;
        u.z.atan2(u.y)
    };
    let target = 10f64.to_radians();
    let (mut b0, mut b1) = (0.0, -target);
    for _ in 0..30 {
        let (f0, f1) = (roll_of(b0) - target, roll_of(b1) - target);
        if f1.abs() < 1e-15 || f1 == f0 {
            break;
        }
        (b0, b1) = (b1, b1 - f1 * (b1 - b0) / (f1 - f0));
    }
    let turn = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::x_axis(), b1);
    let rolled = RobotPose {
        rear_point: turn * seed_pose.rear_point,
        axes: turn.matrix() * seed_pose.axes,
    };
    let stop = simulate_stop(&pipe, &rolled, PQ, 200, &SimNoise::default()).unwrap();
    assert!(
        (stop.accel.roll_rad.to_degrees() - 10.0).abs() < 1e-9,
        "{}",
        stop.accel.roll_rad.to_degrees()
    );
    let close =
        |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12;
    assert!(close(stop.rear_offset, (0.5, 2.0)) && close(stop.front_offset, (3.0, 3.5)));
    let attitude = Attitude {
        pitch: stop.accel.pitch_rad,
        roll: stop.accel.roll_rad,
    };
    let c = correct_stop(
        &samples(&stop.rear),
        &samples(&stop.front),
        PQ,
        &attitude,
        &CorrectionOptions::default(),
    )
    .unwrap();
    assert!((c.pose.theta_h - stop.theta_h).abs() < 1e-12);
    assert!((c.pose.theta_v - stop.theta_v).abs() < 1e-12);
    assert!((c.chain.pipe_pitch - 7.5f64.to_radians()).abs() < 1e-12);
    // Uncorrected: the ellipse of Eq. 3.12, ovality as Eq. 3.18 predicts (max-based with the
    // mean of the diameters differs from (A - B)/(A + B) at second order in the ellipticity).
    let predicted = erroneous_ovality_pct(stop.theta_h, stop.theta_v);
    let q_unc = c.rear.uncorrected.ovality.max_based_pct;
    assert!(
        (q_unc - predicted).abs() < 0.05 * predicted,
        "{q_unc} vs {predicted}"
    );
    // Corrected: round to the discretisation of 200 points.
    for ring in [&c.rear, &c.front] {
        let q = ring.corrected.ovality.max_based_pct;
        assert!(q.abs() < 1e-3, "{q}");
        // Every point on the wall in the pipe frame, at its true axial position.
        for (p, &i) in ring.pipe_points.iter().zip(&ring.sample_indices) {
            let truth = match ring.head {
                laserprof_pipe::Head::Rear => stop.rear[i].wall_point,
                laserprof_pipe::Head::Front => stop.front[i].wall_point,
            };
            assert!((p.y.hypot(p.z) - 6.0).abs() < 1e-9);
            let x_truth = truth[0];
            let x = c.axial_distance(p, stop.rear_axial);
            assert!((x - x_truth).abs() < 1e-9, "{x} vs {x_truth}");
            assert!((p.y.atan2(p.z) - truth[1].atan2(truth[2])).abs() < 1e-9);
        }
    }
    // Up in the gravity frame is +y''': the crown of the pipe is at the top.
    let crown = c
        .rear
        .gravity_points
        .iter()
        .map(|p| p.y)
        .fold(f64::MIN, f64::max);
    assert!(crown > 5.9);
}

/// The benchmark pipe: 12 in, 0.34 % oval, a weld at the crown, three holes.
fn test_pipe() -> PipeShape {
    PipeShape {
        radius: 6.0,
        ovality_pct: 0.34,
        major_axis_rad: 0.3,
        weld: Some(Weld {
            angle_rad: TAU / 4.0,
            half_width_rad: 15f64.to_radians(),
            height: 0.03,
        }),
        holes: vec![
            Hole {
                x: 40.0,
                angle_rad: -1.2,
                radius: 0.4,
            },
            Hole {
                x: 80.0,
                angle_rad: 2.5,
                radius: 0.3,
            },
            Hole {
                x: 120.0,
                angle_rad: 0.2,
                radius: 0.4,
            },
        ],
        grade_rad: 0.01,
    }
}

fn true_section(pipe: &PipeShape) -> SectionGeometry {
    let pts: Vec<_> = (0..7200)
        .map(|i| {
            let a = TAU * f64::from(i) / 7200.0;
            SectionPoint::from_polar(a, pipe.wall_radius(a))
        })
        .collect();
    SectionGeometry::of_polygon("truth", &pts, DEFAULT_DIAMETER_DIRECTIONS).unwrap()
}

/// Per-ring results of a simulated scan.
struct RingError {
    theta_h_deg: f64,
    theta_v_deg: f64,
    uncorrected_err_pct: f64,
    predicted_pct: f64,
    corrected_err_pct: f64,
    seed_chain_err_pct: f64,
    distance_err_uncorrected: f64,
    distance_err_corrected: f64,
    wireframe_err: f64,
}

fn scan_spec(stops: usize, angular_stops: usize) -> ScanSpec {
    ScanSpec {
        pipe: test_pipe(),
        pq: PQ,
        stops,
        stop_spacing: 160.0 / stops as f64,
        start_x: 20.0,
        angular_stops,
        axis_height: 1.0,
        lateral_offset: 0.0,
        meander_amplitude_rad: 20f64.to_radians(),
        meander_period_stops: stops as f64 / 2.0,
        roll_amplitude_rad: 8f64.to_radians(),
        bumps: vec![
            Bump {
                x: 60.0,
                height: 0.5,
                length: 8.0,
            },
            Bump {
                x: 110.0,
                height: 1.25,
                length: 10.0,
            },
        ],
        encoder_pulses_per_length: 179.049311,
        noise: SimNoise::default(),
    }
}

fn run_scan(spec: &ScanSpec) -> Vec<RingError> {
    let truth = true_section(&spec.pipe);
    let q_true = truth.ovality.max_based_pct;
    let scan = simulate_scan(spec).unwrap();
    let mut out = Vec::new();
    for stop in &scan.stops {
        let attitude = Attitude {
            pitch: stop.accel.pitch_rad,
            roll: stop.accel.roll_rad,
        };
        let (rear, front) = (samples(&stop.rear), samples(&stop.front));
        let exact =
            correct_stop(&rear, &front, PQ, &attitude, &CorrectionOptions::default()).unwrap();
        let seed_chain = correct_stop(
            &rear,
            &front,
            PQ,
            &attitude,
            &CorrectionOptions {
                chain: ChainKind::Seed,
                ..CorrectionOptions::default()
            },
        )
        .unwrap();
        let encoder_distance =
            stop.encoder_count as f64 / spec.encoder_pulses_per_length + scan.stops[0].rear_axial;
        for (ring, seed_ring, sim) in [
            (&exact.rear, &seed_chain.rear, &stop.rear),
            (&exact.front, &seed_chain.front, &stop.front),
        ] {
            let head_x = match ring.head {
                laserprof_pipe::Head::Rear => 0.0,
                laserprof_pipe::Head::Front => PQ,
            };
            let (mut du, mut dc, mut wf) = (0.0f64, 0.0f64, 0.0f64);
            for (p, &i) in ring.pipe_points.iter().zip(&ring.sample_indices) {
                let w = sim[i].wall_point;
                // Uncorrected: the ring placed square to the pipe at the odometer's distance
                // (plus |PQ| for the front head), as a profiler without pose correction does.
                du = du.max((encoder_distance + head_x - w[0]).abs());
                let x = exact.axial_distance(p, encoder_distance);
                dc = dc.max((x - w[0]).abs());
                wf = wf
                    .max(((x - w[0]).powi(2) + (p.y - w[1]).powi(2) + (p.z - w[2]).powi(2)).sqrt());
            }
            out.push(RingError {
                theta_h_deg: stop.theta_h.to_degrees(),
                theta_v_deg: stop.theta_v.to_degrees(),
                uncorrected_err_pct: ring.uncorrected.ovality.max_based_pct - q_true,
                predicted_pct: erroneous_ovality_pct(stop.theta_h, stop.theta_v),
                corrected_err_pct: ring.corrected.ovality.max_based_pct - q_true,
                seed_chain_err_pct: seed_ring.corrected.ovality.max_based_pct - q_true,
                distance_err_uncorrected: du,
                distance_err_corrected: dc,
                wireframe_err: wf,
            });
        }
    }
    out
}

#[test]
fn simulated_scan_corrected_ovality_within_0_01_pct_on_every_ring() {
    let spec = scan_spec(24, 200);
    let rings = run_scan(&spec);
    assert_eq!(rings.len(), 48);
    let worst = rings
        .iter()
        .map(|r| r.corrected_err_pct.abs())
        .fold(0.0, f64::max);
    assert!(worst < 0.01, "worst corrected ovality error {worst} %");
    // The uncorrected error grows with the misalignment as chapter 3 predicts.
    let big = rings
        .iter()
        .max_by(|a, b| a.predicted_pct.total_cmp(&b.predicted_pct))
        .unwrap();
    assert!(big.theta_h_deg.abs() > 19.0, "{}", big.theta_h_deg);
    assert!(big.uncorrected_err_pct > 2.5, "{}", big.uncorrected_err_pct);
    // Defect distances: metres of error become micro-inches.
    let du = rings
        .iter()
        .map(|r| r.distance_err_uncorrected)
        .fold(0.0, f64::max);
    let dc = rings
        .iter()
        .map(|r| r.distance_err_corrected)
        .fold(0.0, f64::max);
    let wf = rings.iter().map(|r| r.wireframe_err).fold(0.0, f64::max);
    assert!(du > 1.0 && dc < 0.01 && wf < 0.01, "{du} {dc} {wf}");
}

/// The corrected max-based ovality errors of a scan with the dissertation's camera-laser error as
/// radius noise (0.001446 in) and accelerometer noise of 0.001 g (seed 2026): mean, sample
/// standard deviation and largest absolute value, percent.
fn noisy_corrected_errors(spec: &ScanSpec) -> (f64, f64, f64, usize) {
    let mut noisy = spec.clone();
    noisy.noise = SimNoise {
        radius_sigma: 0.001446,
        accel_sigma_g: 0.001,
        seed: 2026,
    };
    let rings = run_scan(&noisy);
    let n = rings.len() as f64;
    let mean = rings.iter().map(|r| r.corrected_err_pct).sum::<f64>() / n;
    let max_abs = rings
        .iter()
        .map(|r| r.corrected_err_pct.abs())
        .fold(0.0, f64::max);
    let sd = (rings
        .iter()
        .map(|r| (r.corrected_err_pct - mean).powi(2))
        .sum::<f64>()
        / (n - 1.0))
        .sqrt();
    (mean, sd, max_abs, rings.len())
}

/// The Kline-McClintock uncertainty of the corrected ovality for the dissertation's camera-laser
/// error, percent (BENCHMARKS.md and `ovality_uncertainty_pct`).
const KLINE_MCCLINTOCK_PCT: f64 = 0.017;

/// What BENCHMARKS.md says of the noisy scan, in its own words rather than its figures, on a
/// 24-stop scan: the scatter of the corrected ovality error is within the Kline-McClintock estimate, no ring is
/// off by more than three of it, and the mean is biased up (D_max is the largest of 180 noisy
/// diameters) but by less than one.
#[test]
fn noisy_scan_corrected_ovality_scatters_within_the_kline_mcclintock_estimate() {
    let (mean, sd, max_abs, n) = noisy_corrected_errors(&scan_spec(24, 200));
    assert_eq!(n, 48);
    assert!(mean > 0.0 && mean < KLINE_MCCLINTOCK_PCT, "mean {mean} %");
    assert!(sd < KLINE_MCCLINTOCK_PCT, "sd {sd} %");
    assert!(
        max_abs < 3.0 * KLINE_MCCLINTOCK_PCT,
        "max |err| {max_abs} %"
    );
}

/// `|value - stated| <= tolerance`, or a message naming the figure.
fn assert_figure(name: &str, value: f64, stated: f64, tolerance: f64) {
    assert!(
        (value - stated).abs() <= tolerance,
        "{name}: {value} against the stated {stated} (+/- {tolerance})"
    );
}

/// The table in BENCHMARKS.md, printed and held to the figures it states (each to one unit of
/// its last printed digit), 1.4 s in the test profile:
/// `cargo test -p laserprof-pipe --test integration simulated_pose_correction::benchmark_figures -- --nocapture`.
#[test]
fn pose_correction_table_holds_the_benchmark_figures() {
    let spec = scan_spec(88, 200);
    let rings = run_scan(&spec);
    let truth = true_section(&spec.pipe);
    println!(
        "true section: max-based ovality {:.5} %, min-based {:.5} %",
        truth.ovality.max_based_pct, truth.ovality.min_based_pct
    );
    assert_figure(
        "true max-based ovality",
        truth.ovality.max_based_pct,
        0.31995,
        1e-5,
    );
    assert_figure(
        "true min-based ovality",
        truth.ovality.min_based_pct,
        0.35989,
        1e-5,
    );
    println!(
        "| ring | theta_h deg | theta_v deg | predicted q_e % | uncorrected err % | corrected err % (exact chain) | corrected err % (seed chain) | distance err uncorr. in | distance err corr. in | wireframe err in |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (i, r) in rings.iter().enumerate().step_by(8) {
        println!(
            "| {} | {:.3} | {:.3} | {:.4} | {:.4} | {:.2e} | {:.2e} | {:.3} | {:.1e} | {:.1e} |",
            i,
            r.theta_h_deg,
            r.theta_v_deg,
            r.predicted_pct,
            r.uncorrected_err_pct,
            r.corrected_err_pct,
            r.seed_chain_err_pct,
            r.distance_err_uncorrected,
            r.distance_err_corrected,
            r.wireframe_err
        );
    }
    let (mean_err, sd, max_abs, n) = noisy_corrected_errors(&spec);
    println!(
        "noisy: corrected error mean {mean_err:.4} %, sd {sd:.4} %, max |err| {max_abs:.4} % over {n} rings"
    );
    let max = |f: &dyn Fn(&RingError) -> f64| rings.iter().map(f).fold(0.0, f64::max);
    let maxima = [
        max(&|r| r.theta_h_deg.abs()),
        max(&|r| r.theta_v_deg.abs()),
        max(&|r| r.predicted_pct),
        max(&|r| r.uncorrected_err_pct.abs()),
        max(&|r| r.corrected_err_pct.abs()),
        max(&|r| r.seed_chain_err_pct.abs()),
        max(&|r| r.distance_err_uncorrected),
        max(&|r| r.distance_err_corrected),
        max(&|r| r.wireframe_err),
    ];
    println!(
        "| max over {} rings | {:.3} | {:.3} | {:.4} | {:.4} | {:.2e} | {:.2e} | {:.3} | {:.1e} | {:.1e} |",
        rings.len(),
        maxima[0],
        maxima[1],
        maxima[2],
        maxima[3],
        maxima[4],
        maxima[5],
        maxima[6],
        maxima[7],
        maxima[8],
    );
    // The "max over 176 rings" row of BENCHMARKS.md.
    assert_eq!(rings.len(), 176);
    for (name, value, stated, tolerance) in [
        ("max |theta_h| deg", maxima[0], 20.000, 1e-3),
        ("max |theta_v| deg", maxima[1], 3.175, 1e-3),
        ("max predicted q_e %", maxima[2], 3.1091, 1e-4),
        ("max |uncorrected err| %", maxima[3], 3.1421, 1e-4),
        (
            "max |corrected err| % (exact chain)",
            maxima[4],
            3.85e-5,
            1e-7,
        ),
        (
            "max |corrected err| % (seed chain)",
            maxima[5],
            2.80e-1,
            1e-3,
        ),
        ("max distance err uncorrected in", maxima[6], 4.206, 1e-3),
        ("max distance err corrected in", maxima[7], 2.7e-3, 1e-4),
        ("max wireframe err in", maxima[8], 3.7e-3, 1e-4),
    ] {
        assert_figure(name, value, stated, tolerance);
    }
    // Its words: "corrected ovality is within 3.9e-5 % of the truth on every ring".
    assert!(maxima[4] < 3.9e-5, "{}", maxima[4]);
    // The noisy paragraph: mean +0.0169 %, sd 0.0094 %, largest 0.0408 % over the 176 rings.
    assert_eq!(n, 176);
    assert_figure("noisy mean corrected err %", mean_err, 0.0169, 1e-4);
    assert_figure("noisy sd of corrected err %", sd, 0.0094, 1e-4);
    assert_figure("noisy max |corrected err| %", max_abs, 0.0408, 1e-4);
}
