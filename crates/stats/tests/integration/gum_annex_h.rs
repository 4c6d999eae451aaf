//! GUM (JCGM 100:2008) annex H examples, values as printed in the GUM.
#![allow(clippy::unwrap_used)]

use laserprof_stats::{Input, InputSet, Model, PropagationOptions, fit_polynomial, propagate};

fn close(got: f64, want: f64, tol: f64) -> bool {
    (got - want).abs() <= tol
}

/// H.1 end gauge: l = 50000838 nm, u_c = 31.7 nm first order, 33.9 nm with second order.
#[test]
fn h1_end_gauge_first_and_second_order() {
    let model = Model::parse(&["l = ls + d - ls*(dalpha*theta + alpha_s*dtheta)"]).unwrap();
    let inputs = InputSet::new(vec![
        Input::new("ls", 50_000_623.0, 25.0),
        Input::new("d", 215.0, 9.7),
        Input::new("alpha_s", 11.5e-6, 1.2e-6),
        Input::new("theta", -0.1, 0.41),
        Input::new("dalpha", 0.0, 0.58e-6),
        Input::new("dtheta", 0.0, 0.029),
    ])
    .unwrap();
    let opts = PropagationOptions {
        second_order: true,
        ..PropagationOptions::default()
    };
    let r = propagate(&model, &inputs, &opts).unwrap();
    let l = &r.outputs[0];
    assert!(close(l.value, 50_000_838.0, 0.5), "{}", l.value);
    assert!(close(l.u, 31.7, 0.05), "{}", l.u);
    let u2 = l.u_second_order.unwrap();
    assert!(close(u2, 33.9, 0.05), "{u2}");
    // GUM H.1.6: the second-order terms are (ls u(dalpha) u(theta))^2 + (ls u(alpha_s) u(dtheta))^2.
    let extra =
        (50_000_623.0f64 * 0.58e-6 * 0.41).powi(2) + (50_000_623.0f64 * 1.2e-6 * 0.029).powi(2);
    let theta_ls_term = (0.1f64 * 25.0 * 0.58e-6).powi(2); // d2l/dls ddalpha = -theta
    assert!(close(
        u2 * u2 - l.u * l.u,
        extra + theta_ls_term,
        1e-9 * extra
    ));
    // Sensitivity of ls is 1 - (dalpha*theta + alpha_s*dtheta) = 1.
    let c_ls = &l.contributions[0];
    assert_eq!(c_ls.input, "ls");
    assert!(close(c_ls.sensitivity, 1.0, 1e-15));
}

/// H.2 simultaneous resistance, reactance and impedance from five sets of V, I, phi.
#[test]
fn h2_resistance_reactance_impedance_from_raw_samples() {
    let v = [5.007, 4.994, 5.005, 4.990, 4.999];
    let i = [19.663e-3, 19.639e-3, 19.640e-3, 19.685e-3, 19.678e-3];
    let phi = [1.0456, 1.0438, 1.0468, 1.0428, 1.0433];
    let inputs = InputSet::from_samples(&[("V", &v), ("I", &i), ("phi", &phi)]).unwrap();
    let model = Model::parse(&["R = V/I*cos(phi)", "X = V/I*sin(phi)", "Z = V/I"]).unwrap();
    let r = propagate(&model, &inputs, &PropagationOptions::default()).unwrap();
    let want = [(127.732, 0.0711), (219.847, 0.2956), (254.260, 0.2363)];
    for (out, (value, u)) in r.outputs.iter().zip(want) {
        assert!(close(out.value, value, 5e-4), "{}: {}", out.name, out.value);
        assert!(close(out.u, u, 5e-5), "{}: {}", out.name, out.u);
    }
    assert!(
        close(r.correlation[0][1], -0.588, 5e-4),
        "{}",
        r.correlation[0][1]
    );
    assert!(
        close(r.correlation[0][2], -0.485, 5e-4),
        "{}",
        r.correlation[0][2]
    );
    assert!(
        close(r.correlation[1][2], 0.993, 5e-4),
        "{}",
        r.correlation[1][2]
    );
    assert_eq!(r.correlation[1][0], r.correlation[0][1]);
    // Each input has n - 1 = 4 dof, and so has each output (GUM H.2.4), not the
    // Welch-Satterthwaite value, which the correlations would drive below 1 for R.
    assert_eq!(inputs.inputs()[0].dof, 4.0);
    for out in &r.outputs {
        assert_eq!(out.dof_eff, 4.0);
        assert!(close(out.k, 2.7764451052, 1e-9));
    }
}

/// H.3 thermometer calibration: b = y1 + y2 (t - 20 C), predicted at 30 C.
#[test]
fn h3_thermometer_calibration_prediction_at_30c() {
    let t = [
        21.521, 22.012, 22.512, 23.003, 23.507, 23.999, 24.513, 25.002, 25.503, 26.010, 26.511,
    ];
    let b = [
        -0.171, -0.169, -0.166, -0.159, -0.164, -0.165, -0.156, -0.157, -0.159, -0.161, -0.160,
    ];
    let dt: Vec<f64> = t.iter().map(|v| v - 20.0).collect();
    let fit = fit_polynomial(&dt, &b, 1, true).unwrap();
    let se = fit.std_errors();
    assert!(close(fit.coefficients()[0], -0.171204, 5e-7));
    assert!(close(se[0], 0.0028776, 5e-8));
    assert!(close(fit.coefficients()[1], 0.00218270, 5e-9));
    assert!(close(se[1], 0.00066794, 5e-9));
    let cov = fit.covariance();
    assert!(close(cov[1] / (se[0] * se[1]), -0.930, 5e-4));
    assert!(close(fit.residual_sd(), 0.0034976, 5e-8));
    assert_eq!(fit.df_residual(), 9);
    let at30 = fit.predict(&[10.0], 0.95).unwrap();
    assert!(close(at30.mean, -0.14938, 5e-6), "{}", at30.mean);
    assert!(close(at30.mean_se, 0.00414, 5e-6), "{}", at30.mean_se);
    // The same uncertainty by propagating through y1 + y2 (30 - 20) with r(y1, y2).
    let mut inputs = InputSet::new(vec![
        Input::new("y1", fit.coefficients()[0], se[0]),
        Input::new("y2", fit.coefficients()[1], se[1]),
    ])
    .unwrap();
    inputs
        .correlate("y1", "y2", cov[1] / (se[0] * se[1]))
        .unwrap();
    let model = Model::parse(&["b30 = y1 + y2*(30 - 20)"]).unwrap();
    let r = propagate(&model, &inputs, &PropagationOptions::default()).unwrap();
    assert!(close(r.outputs[0].u, at30.mean_se, 1e-12));
}
