//! Cross-check against statsmodels 0.15 (`OLS(...).fit()`, pseudo-inverse by SVD, its influence measures
//! and `get_prediction`): every field both report agrees to 1e-9 relative. The fixtures come
//! from `fixtures/make_statsmodels_fixtures.py` (seeded; run once, committed). The designs
//! there have cond(X) <= ~4e3, where statsmodels itself is good to 1e-9; an ill-conditioned
//! case (cond 6.5e6) is checked against 50-digit mpmath values instead, to 1e-12.
#![allow(clippy::unwrap_used, clippy::panic)]

use laserprof_stats::fit_polynomial;
use serde_json::Value;

const REL: f64 = 1e-9;

struct Checker {
    case: String,
    worst: f64,
    compared: usize,
}

impl Checker {
    fn check(&mut self, field: &str, ours: f64, theirs: &Value) {
        let theirs = theirs
            .as_f64()
            .unwrap_or_else(|| panic!("{}: {field} not a number", self.case));
        let scale = ours.abs().max(theirs.abs());
        // Below 1e-300 (tail probabilities of huge t or F) both are underflow: scipy returns
        // 0 where statrs returns a subnormal.
        let rel = if scale < 1e-300 {
            0.0
        } else {
            (ours - theirs).abs() / scale
        };
        self.worst = self.worst.max(rel);
        self.compared += 1;
        assert!(
            rel <= REL,
            "{}: {field}: ours {ours:e}, statsmodels {theirs:e}, relative difference {rel:e}",
            self.case
        );
    }
}

#[test]
fn every_shared_field_agrees_with_statsmodels() {
    let text = include_str!("../fixtures/statsmodels_cases.json");
    let all: Value = serde_json::from_str(text).unwrap();
    let mut total = 0;
    let mut worst_overall: f64 = 0.0;
    for case in all["cases"].as_array().unwrap() {
        let name = case["name"].as_str().unwrap().to_string();
        let nums = |k: &str| -> Vec<f64> {
            case[k]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect()
        };
        let (x, y) = (nums("x"), nums("y"));
        let degree = case["degree"].as_u64().unwrap() as usize;
        let intercept = case["intercept"].as_bool().unwrap();
        let confidence = case["confidence"].as_f64().unwrap();
        let at: Vec<Vec<f64>> = nums("predict_at").into_iter().map(|v| vec![v]).collect();
        let fit = fit_polynomial(&x, &y, degree, intercept).unwrap();
        let t = fit.table(confidence, &at).unwrap();
        let e = &case["expected"];
        let mut c = Checker {
            case: name,
            worst: 0.0,
            compared: 0,
        };
        assert_eq!(t.n as u64, e["n"].as_u64().unwrap());
        assert_eq!(t.df_model as u64, e["df_model"].as_u64().unwrap());
        assert_eq!(t.df_residual as u64, e["df_residual"].as_u64().unwrap());
        for (ours, theirs) in t
            .coefficients
            .iter()
            .zip(e["coefficients"].as_array().unwrap())
        {
            c.check("estimate", ours.estimate, &theirs["estimate"]);
            c.check("std_error", ours.std_error, &theirs["std_error"]);
            c.check("t", ours.t, &theirs["t"]);
            c.check("p", ours.p, &theirs["p"]);
            c.check("ci_low", ours.ci_low, &theirs["ci_low"]);
            c.check("ci_high", ours.ci_high, &theirs["ci_high"]);
        }
        let scalars: [(&str, f64); 20] = [
            ("r_squared", t.r_squared),
            ("adj_r_squared", t.adj_r_squared),
            ("residual_sd", t.residual_sd),
            ("ss_regression", t.ss_regression),
            ("ss_residual", t.ss_residual),
            ("ss_total", t.ss_total),
            ("f", t.f),
            ("f_p", t.f_p),
            ("t_crit", t.t_crit),
            ("f_crit", t.f_crit),
            ("log_likelihood", t.log_likelihood),
            ("aic", t.aic),
            ("bic", t.bic),
            ("condition_number", t.condition_number),
            ("durbin_watson", t.durbin_watson),
            ("jarque_bera", t.jarque_bera),
            ("jarque_bera_p", t.jarque_bera_p),
            ("skew", t.skew),
            ("kurtosis", t.kurtosis),
            ("n", t.n as f64),
        ];
        for (field, ours) in scalars {
            c.check(field, ours, &e[field]);
        }
        for (ours, theirs) in t
            .predictions
            .iter()
            .zip(e["predictions"].as_array().unwrap())
        {
            c.check("prediction x", ours.x[0], &theirs["x"]);
            c.check("mean", ours.mean, &theirs["mean"]);
            c.check("mean_se", ours.mean_se, &theirs["mean_se"]);
            c.check("ci_low", ours.ci_low, &theirs["ci_low"]);
            c.check("ci_high", ours.ci_high, &theirs["ci_high"]);
            c.check("pi_low", ours.pi_low, &theirs["pi_low"]);
            c.check("pi_high", ours.pi_high, &theirs["pi_high"]);
        }
        if let Some(obs) = e.get("observations") {
            for (ours, theirs) in t.observations.iter().zip(obs.as_array().unwrap()) {
                c.check("fitted", ours.fitted, &theirs["fitted"]);
                c.check("residual", ours.residual, &theirs["residual"]);
                c.check("leverage", ours.leverage, &theirs["leverage"]);
                c.check("studentized", ours.studentized, &theirs["studentized"]);
                c.check("cooks_d", ours.cooks_d, &theirs["cooks_d"]);
            }
        }
        println!(
            "{}: {} values, worst relative difference {:.1e}",
            c.case, c.compared, c.worst
        );
        total += c.compared;
        worst_overall = worst_overall.max(c.worst);
    }
    println!("{total} values compared, worst relative difference {worst_overall:.1e}");
    assert!(total > 5000);
}

#[test]
fn ill_conditioned_case_matches_50_digit_reference() {
    let all: Value =
        serde_json::from_str(include_str!("../fixtures/statsmodels_cases.json")).unwrap();
    for case in all["mpmath"].as_array().unwrap() {
        let nums = |k: &str| -> Vec<f64> {
            case[k]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect()
        };
        let degree = case["degree"].as_u64().unwrap() as usize;
        let fit = fit_polynomial(&nums("x"), &nums("y"), degree, true).unwrap();
        let mut c = Checker {
            case: case["name"].as_str().unwrap().into(),
            worst: 0.0,
            compared: 0,
        };
        let se = fit.std_errors();
        for k in 0..=degree {
            c.check("estimate", fit.coefficients()[k], &case["estimate"][k]);
            c.check("std_error", se[k], &case["std_error"][k]);
        }
        c.check("residual_sd", fit.residual_sd(), &case["residual_sd"]);
        for (i, x0) in nums("predict_at").iter().enumerate() {
            let p = fit.predict(&[*x0], 0.95).unwrap();
            c.check("mean_se", p.mean_se, &case["mean_se"][i]);
        }
        println!("{}: worst relative difference {:.1e}", c.case, c.worst);
        assert!(c.worst < 1e-12, "{}: {:e}", c.case, c.worst);
    }
}
