//! The batch of stop corrections (sequential and parallel agree, one record per stop) and an
//! independent check of the per-ring Kline-McClintock uncertainty against laserprof-stats.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use laserprof_pipe::{
    Attitude, CorrectionOptions, Error, RadialSample, StopRings, correct_stops, correct_stops_par,
};
use laserprof_sim::pipe::{Bump, PipeShape, ScanSpec, SimNoise, SimSample, simulate_scan};

fn samples(ring: &[SimSample]) -> Vec<RadialSample> {
    ring.iter()
        .map(|s| RadialSample {
            angle_rad: s.angle_rad,
            radius: s.radius.unwrap_or(0.0),
        })
        .collect()
}

#[test]
fn parallel_batch_equals_sequential_and_keeps_failed_stops_in_place() {
    let spec = ScanSpec {
        pipe: PipeShape::round(6.0),
        pq: 32.358,
        stops: 12,
        stop_spacing: 3.0,
        start_x: 0.0,
        angular_stops: 100,
        axis_height: 1.5,
        lateral_offset: 0.2,
        meander_amplitude_rad: 0.15,
        meander_period_stops: 12.0,
        roll_amplitude_rad: 0.1,
        bumps: vec![Bump {
            x: 20.0,
            height: 1.0,
            length: 6.0,
        }],
        encoder_pulses_per_length: 179.049311,
        noise: SimNoise {
            radius_sigma: 0.002,
            accel_sigma_g: 0.001,
            seed: 11,
        },
    };
    let scan = simulate_scan(&spec).unwrap();
    let mut stops: Vec<StopRings> = scan
        .stops
        .iter()
        .map(|s| StopRings {
            rear: samples(&s.rear),
            front: samples(&s.front),
            attitude: Attitude {
                pitch: s.accel.pitch_rad,
                roll: s.accel.roll_rad,
            },
        })
        .collect();
    // An all-zero rear ring at the fifth stop.
    for s in &mut stops[4].rear {
        s.radius = 0.0;
    }
    let options = CorrectionOptions::default();
    let seq = correct_stops(&stops, spec.pq, &options);
    let par = correct_stops_par(&stops, spec.pq, &options);
    assert_eq!(seq.len(), 12);
    assert_eq!(par.len(), 12);
    for (i, (a, b)) in seq.iter().zip(&par).enumerate() {
        match (a, b) {
            (Ok(a), Ok(b)) => assert_eq!(a, b, "stop {i}"),
            (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
            _ => panic!("stop {i}: sequential and parallel disagree"),
        }
    }
    assert!(
        matches!(&seq[4], Err(Error::TooFewPoints { what, found: 0, .. }) if what == "rear ring")
    );
    assert_eq!(seq.iter().filter(|r| r.is_err()).count(), 1);
    // With noise of 0.002 in, the pose is still recovered to a few hundredths of a degree.
    for (r, s) in seq.iter().zip(&scan.stops) {
        if let Ok(c) = r {
            assert!((c.pose.theta_h - s.theta_h).to_degrees().abs() < 0.02);
            assert!((c.pose.theta_v - s.theta_v).to_degrees().abs() < 0.02);
        }
    }
}

#[test]
fn ring_ovality_uncertainty_agrees_with_laserprof_stats_kline_mcclintock() {
    let equation = "q = 100*(dmax - dmean)/dmean";
    for (d_max, d_mean, u) in [
        (12.040, 12.000, 0.001446),
        (12.5, 12.1, 0.01),
        (6.01, 6.0, 1e-4),
    ] {
        let (q, u_q) = laserprof_stats::propagate::kline_mcclintock(
            equation,
            &[("dmax", d_max, u), ("dmean", d_mean, u)],
        )
        .unwrap();
        let ours = laserprof_pipe::scan::ovality_uncertainty_pct(d_max, d_mean, u);
        assert!((ours - u_q).abs() < 1e-12 * u_q.max(1.0), "{ours} vs {u_q}");
        let q_pipe = laserprof_pipe::ovality::astm_ovality_max_based_pct(d_max, d_mean);
        assert!((q - q_pipe).abs() < 1e-12);
    }
    // The dissertation's chapter 7: U_q = 0.017070 % at Dmean 12.000, Dmax 12.040, U = 0.001446 in.
    let u = laserprof_pipe::scan::ovality_uncertainty_pct(12.040, 12.000, 0.001446);
    assert!((u - 0.017070).abs() < 5e-7, "{u}");
}
