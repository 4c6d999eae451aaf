//! Model files are checked on load: each inconsistent field is refused with the file and the
//! field named; and no model, read or built in memory, certifies PASS on a figure that is not
//! finite.
#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::sync::LazyLock;

use laserprof_jig::{
    CalibrationInput, JigModel, JigPoint, ModelParams, ModelSpec, Unit, calibrate, certify,
};
use proptest::prelude::*;
use serde_json::{Value, json};

/// A head whose pinhole1d and cubic fits both PASS at 0.002 in: the crate doc's ideal head with
/// a small alternating wobble on the distances.
fn fitted(spec: ModelSpec) -> JigModel {
    let points: Vec<JigPoint> = (0..12)
        .map(|i| {
            let d = 4.5 + 0.25 * f64::from(i);
            let wobble = 1e-4 * if i % 2 == 0 { 1.0 } else { -1.0 };
            JigPoint {
                image: Some(format!("jig_{i:02}.png")),
                pixel: (120.0 * d - 200.0) / (1.0 - 0.02 * d),
                distance: d + wobble,
            }
        })
        .collect();
    let input = CalibrationInput {
        head: "front".into(),
        unit: Unit::In,
        points,
        row: Some(384.0),
        image_width: Some(1024),
        peak_settings: Value::Null,
        created: "2026-01-01T00:00:00Z".into(),
        tool_version: "test".into(),
    };
    calibrate(&input, spec).unwrap().model
}

fn model_json(spec: ModelSpec) -> Value {
    serde_json::from_str(&fitted(spec).to_json_string().unwrap()).unwrap()
}

/// Writes `value` as `head.json` in a fresh temporary folder and loads it: the error message.
fn load_error(value: &Value) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("head.json");
    std::fs::write(&path, serde_json::to_string_pretty(value).unwrap()).unwrap();
    let err = JigModel::from_json_file(&path).unwrap_err().to_string();
    assert!(err.contains("head.json"), "the file is named: {err}");
    err
}

fn assert_refused(value: &Value, field: &str) {
    let err = load_error(value);
    assert!(err.contains(field), "expected {field:?} in: {err}");
}

#[test]
fn the_unmodified_files_load() {
    for spec in [ModelSpec::Poly(3), ModelSpec::Pinhole1d(1)] {
        let model = fitted(spec);
        let text = model.to_json_string().unwrap();
        let back = JigModel::from_json_str(&text, Path::new("m.json")).unwrap();
        assert_eq!(back, model);
    }
}

#[test]
fn a_cubic_with_two_coefficients_is_refused() {
    let mut m = model_json(ModelSpec::Poly(3));
    m["model"]["parameters"]["coefficients"] = json!([1.0, 2.0]);
    assert_refused(
        &m,
        "model.parameters.coefficients holds 2 values, poly:3 needs 4",
    );
    let mut m = model_json(ModelSpec::Poly(3));
    m["model"]["parameters"]["raw_coefficients"] = json!([1.0, 2.0, 3.0, 4.0, 5.0]);
    assert_refused(&m, "model.parameters.raw_coefficients holds 5 values");
}

#[test]
fn a_degree_outside_1_to_9_is_refused() {
    let mut m = model_json(ModelSpec::Poly(3));
    m["model"]["parameters"]["degree"] = json!(0);
    assert_refused(&m, "model.parameters.degree is 0, expected 1..=9");
}

#[test]
fn too_many_distortion_terms_are_refused() {
    let mut m = model_json(ModelSpec::Pinhole1d(1));
    m["model"]["parameters"]["distortion"] = json!([0.0, 0.0, 0.0, 0.0]);
    assert_refused(
        &m,
        "model.parameters.distortion holds 4 terms, expected 0..=3",
    );
}

#[test]
fn a_zero_or_negative_pixel_scale_is_refused() {
    for scale in [0.0, -2.0] {
        let mut m = model_json(ModelSpec::Poly(3));
        m["model"]["parameters"]["pixel_scale"] = json!(scale);
        assert_refused(&m, "model.parameters.pixel_scale");
        let mut m = model_json(ModelSpec::Pinhole1d(1));
        m["model"]["parameters"]["pixel_scale"] = json!(scale);
        assert_refused(&m, "expected a finite positive number of pixels");
    }
}

#[test]
fn a_covariance_of_the_wrong_size_is_refused() {
    let mut m = model_json(ModelSpec::Poly(3));
    m["covariance"].as_array_mut().unwrap().pop();
    assert_refused(&m, "covariance must be 4x4 for poly:3");
    let mut m = model_json(ModelSpec::Poly(3));
    m["covariance"][1].as_array_mut().unwrap().push(json!(0.0));
    assert_refused(&m, "covariance must be 4x4");
}

#[test]
fn an_asymmetric_covariance_is_refused() {
    let mut m = model_json(ModelSpec::Poly(3));
    let c01 = m["covariance"][0][1].as_f64().unwrap();
    let c00 = m["covariance"][0][0].as_f64().unwrap();
    m["covariance"][0][1] = json!(c01 + c00);
    assert_refused(&m, "covariance is not symmetric: [1][0]");
}

#[test]
fn an_indefinite_covariance_is_refused() {
    let mut m = model_json(ModelSpec::Pinhole1d(1));
    let c00 = m["covariance"][0][0].as_f64().unwrap();
    m["covariance"][0][0] = json!(-c00);
    assert_refused(&m, "covariance is not positive semi-definite");
}

#[test]
fn an_empty_calibration_list_is_refused() {
    let mut m = model_json(ModelSpec::Poly(3));
    m["calibration"] = json!([]);
    assert_refused(&m, "calibration is empty");
    let mut m = model_json(ModelSpec::Poly(3));
    m["calibration"].as_array_mut().unwrap().pop();
    assert_refused(
        &m,
        "statistics.n is 12, but the calibration list holds 11 points",
    );
}

#[test]
fn a_valid_range_out_of_order_is_refused() {
    let mut m = model_json(ModelSpec::Poly(3));
    let (lo, hi) = (
        m["valid_range"]["pixel_min"].clone(),
        m["valid_range"]["pixel_max"].clone(),
    );
    m["valid_range"]["pixel_min"] = hi;
    m["valid_range"]["pixel_max"] = lo;
    assert_refused(&m, "valid_range: pixel_min");
    let mut m = model_json(ModelSpec::Poly(3));
    m["valid_range"]["distance_min"] = json!(100.0);
    assert_refused(&m, "valid_range: distance_min 100 must not exceed");
}

#[test]
fn parameter_names_that_do_not_match_the_kind_are_refused() {
    let mut m = model_json(ModelSpec::Pinhole1d(1));
    m["parameter_names"] = json!(["a", "b", "c"]);
    assert_refused(&m, "parameter_names is [\"a\", \"b\", \"c\"], expected");
}

#[test]
fn non_finite_numbers_are_refused() {
    // JSON has no NaN or infinity: serde_json writes them as null, and a literal too large for
    // an f64 does not parse.
    let mut m = model_json(ModelSpec::Poly(3));
    m["calibration"][3]["residual"] = Value::Null;
    assert_refused(&m, "calibration[3].residual is null");
    let mut m = model_json(ModelSpec::Pinhole1d(1));
    m["model"]["parameters"]["c"] = Value::Null;
    assert_refused(&m, "model.parameters.c is null");
    let mut m = model_json(ModelSpec::Poly(3));
    m["statistics"]["residual_sd"] = Value::Null;
    assert_refused(&m, "statistics.residual_sd is null");
    let mut m = model_json(ModelSpec::Poly(3));
    m["model"]["parameters"]["pixel_offset"] = json!("BIG");
    let text = serde_json::to_string_pretty(&m)
        .unwrap()
        .replace("\"BIG\"", "1e999");
    let err = JigModel::from_json_str(&text, Path::new("big.json"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("big.json") && err.contains("line"), "{err}");
}

#[test]
fn a_candidate_that_could_not_be_fitted_reads_back() {
    // A failed candidate's figures are NaN, written as null; the file must still load.
    let mut m = model_json(ModelSpec::Poly(3));
    m["selection"] = json!({
        "chosen": "poly:3",
        "reason": "test",
        "candidates": [{
            "model": "poly:9", "n_params": 10, "residual_sd": null, "loo_rmse": null,
            "max_abs_loo": null, "bic": null, "aic": null, "error": "too few points"
        }]
    });
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("head.json");
    std::fs::write(&path, m.to_string()).unwrap();
    let model = JigModel::from_json_file(&path).unwrap();
    assert!(model.selection.unwrap().candidates[0].bic.is_nan());
}

/// Certification figures that must all be finite on a PASS.
fn pass_is_finite(model: &JigModel) -> Result<(), String> {
    let Ok(verdict) = certify(model, 0.002, 0.95) else {
        return Ok(());
    };
    let figures = [
        verdict.t_critical,
        verdict.max_prediction_half_width.value,
        verdict.max_prediction_half_width.distance,
        verdict.max_abs_residual.value,
        verdict.max_abs_loo.value,
        verdict.seed_average_error,
        verdict.residual_sd,
    ];
    if verdict.pass && figures.iter().any(|v| !v.is_finite()) {
        return Err(format!(
            "PASS with a non-finite figure: {}",
            verdict.summary()
        ));
    }
    Ok(())
}

#[test]
fn a_model_built_in_memory_with_non_finite_figures_fails() {
    let good = fitted(ModelSpec::Poly(3));
    assert!(certify(&good, 0.002, 0.95).unwrap().pass);

    let mut zero_scale = good.clone();
    if let ModelParams::Poly(p) = &mut zero_scale.model {
        p.pixel_scale = 0.0;
    }
    let verdict = certify(&zero_scale, 0.002, 0.95).unwrap();
    assert!(!verdict.pass, "{}", verdict.summary());
    assert!(verdict.max_prediction_half_width.value.is_nan());

    let mut empty = good.clone();
    empty.calibration.clear();
    let verdict = certify(&empty, 0.002, 0.95).unwrap();
    assert!(!verdict.pass, "{}", verdict.summary());
    assert!(
        verdict
            .reasons
            .iter()
            .any(|r| r.contains("no calibration points"))
    );

    let mut nan_residual = good.clone();
    nan_residual.calibration[4].residual = f64::NAN;
    let verdict = certify(&nan_residual, 0.002, 0.95).unwrap();
    assert!(!verdict.pass);
    assert!(verdict.max_abs_residual.value.is_nan());

    let mut infinite_loo = good.clone();
    infinite_loo.calibration[2].loo_error = f64::INFINITY;
    assert!(!certify(&infinite_loo, 0.002, 0.95).unwrap().pass);

    let mut nan_sd = good;
    nan_sd.statistics.seed_average_error = f64::NAN;
    let verdict = certify(&nan_sd, 0.002, 0.95).unwrap();
    assert!(!verdict.pass);
    assert!(
        verdict
            .reasons
            .iter()
            .any(|r| r.contains("seed average error"))
    );
}

/// The valid files the property test mutates: a cubic and a pinhole1d:1.
static BASE_FILES: LazyLock<[Value; 2]> = LazyLock::new(|| {
    [
        model_json(ModelSpec::Poly(3)),
        model_json(ModelSpec::Pinhole1d(1)),
    ]
});

/// A replacement for one number of a model file: the values that break models.
fn odd_number() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(json!(0.0)),
        Just(json!(-1.0)),
        Just(json!(1e300)),
        Just(json!(-1e300)),
        Just(json!(1e-300)),
        Just(Value::Null),
        Just(json!([])),
        any::<f64>().prop_map(|v| json!(v)),
    ]
}

/// Replaces the `index`-th number (depth first) of `value` by `with`; or when `drop`, removes the
/// array element holding it.
fn mutate(value: &mut Value, index: &mut usize, with: &Value, drop: bool) -> bool {
    match value {
        Value::Number(_) => {
            if *index == 0 {
                *value = with.clone();
                return true;
            }
            *index -= 1;
            false
        }
        Value::Array(items) => {
            for i in 0..items.len() {
                let is_number = items[i].is_number();
                if drop && is_number && *index == 0 {
                    items.remove(i);
                    return true;
                }
                if mutate(&mut items[i], index, with, drop) {
                    return true;
                }
            }
            false
        }
        Value::Object(fields) => fields.values_mut().any(|v| mutate(v, index, with, drop)),
        _ => false,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// One or two numbers of a valid file replaced or dropped: loading never panics, and a file
    /// that loads never certifies PASS on a figure that is not finite.
    #[test]
    fn mutated_model_files_never_panic_nor_pass_on_non_finite_figures(
        pinhole in any::<bool>(),
        edits in proptest::collection::vec((0usize..400, odd_number(), any::<bool>()), 1..3),
    ) {
        let mut m = BASE_FILES[usize::from(pinhole)].clone();
        for (at, with, drop) in &edits {
            let mut index = *at;
            mutate(&mut m, &mut index, with, *drop);
        }
        if let Ok(model) = JigModel::from_json_str(&m.to_string(), Path::new("m.json")) {
            prop_assert!(pass_is_finite(&model).is_ok(), "{:?}", pass_is_finite(&model));
        }
    }
}
