//! NIST StRD linear regression: the log relative error (LRE) of every certified value.
//!
//! Data: `tests/data/nist-strd` in this crate (public domain; source in its README). Each test
//! prints its LRE table (`cargo test -p laserprof-stats --test integration nist_strd:: -- --nocapture`) and
//! asserts the floor the README states: at least 13 correct digits on every certified value of
//! all eleven data sets (the smallest measured is 13.2, Wampler2's coefficients, so the floor
//! leaves 0.2 digit for a different libm or FMA contraction).

#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use laserprof_stats::{LinearFit, fit_linear, fit_polynomial};
use serde_json::Value;

/// The data folder; its absence fails the test (a check that silently skips checks nothing).
fn data_dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/nist-strd");
    assert!(
        dir.join("certified_values.json").is_file(),
        "NIST StRD data missing from {}",
        dir.display()
    );
    dir
}

/// Data rows (y first, then the x columns) of a `.dat` file, from its certified line range.
fn load(dir: &Path, name: &str, certified: &Value) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(dir.join(format!("{name}.dat"))).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let range = &certified["data_lines"];
    let (first, last) = (
        range[0].as_u64().unwrap() as usize,
        range[1].as_u64().unwrap() as usize,
    );
    lines[first - 1..last]
        .iter()
        .map(|l| {
            l.split_whitespace()
                .map(|v| v.parse::<f64>().unwrap())
                .collect()
        })
        .collect()
}

/// LRE capped at 15 digits; absolute error where the certified value is 0.
fn lre(estimate: f64, certified: f64) -> f64 {
    let err = if certified == 0.0 {
        (estimate - certified).abs()
    } else {
        ((estimate - certified) / certified).abs()
    };
    if err == 0.0 {
        15.0
    } else {
        (-err.log10()).min(15.0)
    }
}

fn num(v: &Value) -> f64 {
    v.as_str().unwrap().parse().unwrap()
}

/// Every certified value's LRE, printed as a table; returns the smallest.
fn score(name: &str, fit: &LinearFit, certified: &Value) -> f64 {
    let mut rows = Vec::new();
    let se = fit.std_errors();
    for (k, param) in certified["params"].as_array().unwrap().iter().enumerate() {
        let pname = param["name"].as_str().unwrap();
        rows.push((
            format!("{pname} estimate"),
            lre(fit.coefficients()[k], num(&param["estimate"])),
        ));
        rows.push((format!("{pname} sd"), lre(se[k], num(&param["sd"]))));
    }
    rows.push((
        "residual sd".into(),
        lre(fit.residual_sd(), num(&certified["residual_sd"])),
    ));
    rows.push((
        "R^2".into(),
        lre(fit.r_squared(), num(&certified["r_squared"])),
    ));
    let anova = &certified["anova"];
    rows.push((
        "SS regression".into(),
        lre(fit.ss_regression(), num(&anova["regression"]["ss"])),
    ));
    rows.push((
        "SS residual".into(),
        lre(fit.ss_residual(), num(&anova["residual"]["ss"])),
    ));
    let f_cert = anova["regression"]["F"].as_str().unwrap();
    let f = (fit.ss_regression() / fit.df_model() as f64) / fit.residual_variance();
    if f_cert == "Infinity" {
        assert_eq!(
            f,
            f64::INFINITY,
            "{name}: F must be infinite for an exact fit"
        );
    } else {
        rows.push(("F".into(), lre(f, f_cert.parse().unwrap())));
    }
    let min = rows.iter().map(|r| r.1).fold(f64::INFINITY, f64::min);
    println!(
        "{name}: min LRE {min:.1} (refinement steps {})",
        fit.refinement_steps()
    );
    for (what, l) in &rows {
        println!("  {what:<16} {l:5.1}");
    }
    min
}

/// Every certified value to at least this many digits (LRE), on every data set.
const LRE_FLOOR: f64 = 13.0;

fn run(name: &str) {
    let dir = data_dir();
    let all: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("certified_values.json")).unwrap())
            .unwrap();
    let certified = &all[name];
    let rows = load(&dir, name, certified);
    let y: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let params = certified["params"].as_array().unwrap();
    let model = certified["model"].as_str().unwrap();
    let fit = if name == "Longley" {
        let cols: Vec<Vec<f64>> = (1..=6)
            .map(|j| rows.iter().map(|r| r[j]).collect())
            .collect();
        let names = ["x1", "x2", "x3", "x4", "x5", "x6"];
        let columns: Vec<(&str, &[f64])> = names
            .iter()
            .zip(&cols)
            .map(|(n, c)| (*n, c.as_slice()))
            .collect();
        fit_linear(&columns, &y, true).unwrap()
    } else {
        let x: Vec<f64> = rows.iter().map(|r| r[1]).collect();
        let intercept = params[0]["name"].as_str() == Some("B0");
        let degree = params.len() - usize::from(intercept);
        assert!(model.contains("x"), "{model}");
        fit_polynomial(&x, &y, degree, intercept).unwrap()
    };
    let min = score(name, &fit, certified);
    assert!(
        min >= LRE_FLOOR,
        "{name}: min LRE {min:.2} below {LRE_FLOOR}"
    );
}

#[test]
fn norris() {
    run("Norris");
}
#[test]
fn pontius() {
    run("Pontius");
}
#[test]
fn noint1() {
    run("NoInt1");
}
#[test]
fn noint2() {
    run("NoInt2");
}
#[test]
fn longley() {
    run("Longley");
}
#[test]
fn filip() {
    run("Filip");
}
#[test]
fn wampler1() {
    run("Wampler1");
}
#[test]
fn wampler2() {
    run("Wampler2");
}
#[test]
fn wampler3() {
    run("Wampler3");
}
#[test]
fn wampler4() {
    run("Wampler4");
}
#[test]
fn wampler5() {
    run("Wampler5");
}

/// The design choice measured: Filip and Wampler4 with the centred-x working basis (the
/// `fit_polynomial` path) against the same refinement on powers of raw x given as columns
/// (`fit_linear`, which only centres each column on its mean), and against a plain faer
/// column-pivoted QR of the raw Vandermonde without refinement. Prints min LRE per route.
#[test]
fn filip_and_wampler4_routes_compared() {
    use faer::Mat;
    use faer::linalg::solvers::SolveLstsq;
    let dir = data_dir();
    let all: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("certified_values.json")).unwrap())
            .unwrap();
    for name in ["Filip", "Wampler4"] {
        let certified = &all[name];
        let rows = load(&dir, name, certified);
        let y: Vec<f64> = rows.iter().map(|r| r[0]).collect();
        let x: Vec<f64> = rows.iter().map(|r| r[1]).collect();
        let params = certified["params"].as_array().unwrap();
        let degree = params.len() - 1;
        let coef_lre = |b: &[f64]| {
            params
                .iter()
                .zip(b)
                .map(|(p, &v)| lre(v, num(&p["estimate"])))
                .fold(f64::INFINITY, f64::min)
        };
        let centred = fit_polynomial(&x, &y, degree, true).unwrap();
        let powers: Vec<Vec<f64>> = (1..=degree)
            .map(|k| x.iter().map(|v| v.powi(k as i32)).collect())
            .collect();
        let names: Vec<String> = (1..=degree).map(|k| format!("x{k}")).collect();
        let columns: Vec<(&str, &[f64])> = names
            .iter()
            .zip(&powers)
            .map(|(n, c)| (n.as_str(), c.as_slice()))
            .collect();
        let raw = fit_linear(&columns, &y, true);
        let a = Mat::<f64>::from_fn(x.len(), degree + 1, |i, k| x[i].powi(k as i32));
        let rhs = Mat::<f64>::from_fn(y.len(), 1, |i, _| y[i]);
        let plain = a.col_piv_qr().solve_lstsq(&rhs);
        let plain: Vec<f64> = (0..=degree).map(|k| plain[(k, 0)]).collect();
        let centred_lre = coef_lre(centred.coefficients());
        let raw_lre = raw
            .as_ref()
            .map_or(f64::NAN, |f| coef_lre(f.coefficients()));
        let plain_lre = coef_lre(&plain);
        println!(
            "{name}: coefficient min LRE: centred-x refined {centred_lre:.1}, raw-power columns \
             refined {}, plain faer QR {plain_lre:.1}",
            raw.as_ref()
                .map_or_else(|e| format!("not fitted ({e})"), |_| format!("{raw_lre:.1}"))
        );
        assert!(centred_lre >= plain_lre);
        // The rank tolerance keeps all terms even on the raw-power route (Filip's raw
        // Vandermonde has cond 1.8e15).
        assert!(
            raw.is_ok(),
            "{name}: raw-power columns must keep every term"
        );
        assert!(raw_lre >= 7.0 && centred_lre >= raw_lre);
    }
}
