//! Averaging N frames of the simulated camera lowers the noise of the laser's location by
//! sqrt(N).
//!
//! The spread is measured per row across repeated captures (each row's own mean removed, so the
//! speckle, which is the same in every frame, does not count) and pooled over 150 rows: with 8
//! captures per N that is 1050 degrees of freedom, a relative standard error of about 2 % on
//! each standard deviation and 3 % on a ratio of two, so the 20 % tolerance sits more than six
//! standard errors away. The seed is fixed, so the figures are the same on every run.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Test helpers: a failed unwrap is a failed test.

use laserprof_capture::average::grab_average;
use laserprof_capture::check::LaserCheck;
use laserprof_capture::{FrameSource, SourceSpec, open};

const CAPTURES: usize = 8;
const ROWS: std::ops::Range<u32> = 100..700;
const ROW_STEP: usize = 4;

/// Pooled standard deviation (px) of the laser's column over `CAPTURES` means of `n` frames.
fn location_sd(source: &mut dyn FrameSource, n: usize) -> f64 {
    let rows: Vec<u32> = ROWS.step_by(ROW_STEP).collect();
    let mut locations = vec![Vec::new(); rows.len()];
    for _ in 0..CAPTURES {
        let frame = grab_average(source, n).unwrap();
        for (row, found) in rows.iter().zip(&mut locations) {
            let check = LaserCheck::of(&frame, *row, "sim").unwrap();
            found.push(check.location.expect("the laser is on every row"));
        }
    }
    let mut squares = 0.0;
    for found in &locations {
        let mean = found.iter().sum::<f64>() / found.len() as f64;
        squares += found.iter().map(|x| (x - mean).powi(2)).sum::<f64>();
    }
    (squares / (rows.len() * (CAPTURES - 1)) as f64).sqrt()
}

#[test]
fn averaging_n_frames_divides_the_location_noise_by_sqrt_n() {
    let spec = SourceSpec::parse("sim:layout=grey,seed=11").unwrap();
    let mut source = open(&spec).unwrap();
    source.move_to(6.0).unwrap();
    let single = location_sd(&mut *source, 1);
    eprintln!("N = 1: location SD {single:.4} px");
    assert!(
        single > 0.005,
        "the simulated camera must be noisy: {single}"
    );
    for n in [4, 16] {
        let sd = location_sd(&mut *source, n);
        let gain = single / sd;
        let expected = (n as f64).sqrt();
        eprintln!("N = {n}: location SD {sd:.4} px, gain {gain:.2} (sqrt N = {expected})");
        assert!(
            (gain / expected - 1.0).abs() < 0.2,
            "N = {n}: gain {gain:.3}, expected {expected} within 20 %"
        );
    }
}
