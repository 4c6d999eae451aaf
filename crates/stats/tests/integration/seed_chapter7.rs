//! The dissertation's chapter-7 figures (its statistics of certification).
#![allow(clippy::unwrap_used)]

use laserprof_stats::{dist, fit_polynomial, kline_mcclintock};

/// 27 calibration points on the dissertation's Table 7.2 cubic with residuals built orthogonal to
/// the cubic's design and scaled so that SS_res = 0.001524 exactly (to rounding).
fn seed_like_calibration() -> (Vec<f64>, Vec<f64>) {
    let x: Vec<f64> = (0..27).map(|i| 80.0 + 23.0 * i as f64).collect();
    let wiggle: Vec<f64> = (0..27)
        .map(|i| ((i * 17 % 11) as f64 - 5.0) / 5.0)
        .collect();
    // The residuals of a fit of the wiggle are orthogonal to 1, x, x^2, x^3.
    let e = fit_polynomial(&x, &wiggle, 3, true)
        .unwrap()
        .residuals()
        .to_vec();
    let scale = (0.001524 / e.iter().map(|v| v * v).sum::<f64>()).sqrt();
    let y = x
        .iter()
        .zip(&e)
        .map(|(&v, r)| 3.096 + 6.148e-3 * v - 7.254e-6 * v * v + 1.696e-8 * v * v * v + scale * r)
        .collect();
    (x, y)
}

#[test]
fn camera_laser_average_error_eq_7_5() {
    let (x, y) = seed_like_calibration();
    let fit = fit_polynomial(&x, &y, 3, true).unwrap();
    assert!((fit.ss_residual() - 0.001524).abs() < 1e-15);
    // sqrt(0.001524)/27 = 0.0014459 in; the standard error of regression sits beside it.
    assert!((fit.seed_average_error() - 0.0014459).abs() < 5e-8);
    assert!((fit.residual_sd() - (0.001524f64 / 23.0).sqrt()).abs() < 1e-15);
    let table = fit.table(0.99, &[]).unwrap();
    assert_eq!(table.seed_average_error, fit.seed_average_error());
    // The fitted cubic is the dissertation's to the digits of Table 7.2.
    let want = [3.096, 6.148e-3, -7.254e-6, 1.696e-8];
    for (b, w) in fit.coefficients().iter().zip(want) {
        assert!(((b - w) / w).abs() < 1e-9, "{b} vs {w}");
    }
}

#[test]
fn table_7_2_critical_values_need_27_residual_dof() {
    assert!((dist::t_quantile(0.995, 27.0).unwrap() - 2.7707).abs() < 5e-5);
    assert!((dist::f_quantile(0.99, 3.0, 27.0).unwrap() - 4.6009).abs() < 5e-5);
    // The table's "DOF 24" would give other values (scipy: 2.796939504774, 4.718050807496).
    assert!((dist::t_quantile(0.995, 24.0).unwrap() - 2.796939504774).abs() < 5e-12);
    assert!((dist::f_quantile(0.99, 3.0, 24.0).unwrap() - 4.718050807496).abs() < 5e-12);
}

#[test]
fn ovality_uncertainty_eq_7_11() {
    let (_, u) = kline_mcclintock(
        "q = 100*(Dmax - Dmean)/Dmean",
        &[("Dmax", 12.040, 0.001446), ("Dmean", 12.000, 0.001446)],
    )
    .unwrap();
    assert!((u - 0.017070).abs() < 5e-7, "{u}");
    // The dissertation's 13 bump scans reported 0.01703-0.01704 %: smaller Dmax - Dmean spread
    // there.
    let (_, u_round) = kline_mcclintock(
        "q = 100*(Dmax - Dmean)/Dmean",
        &[("Dmax", 12.004, 0.001446), ("Dmean", 12.000, 0.001446)],
    )
    .unwrap();
    assert!((u_round - 0.01704).abs() < 1e-5, "{u_round}");
}
