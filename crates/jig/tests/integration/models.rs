//! Models against ground truth from the laserprof-sim jig geometry, certification on both
//! sides, and bad calibration data.
#![allow(clippy::unwrap_used)]

use laserprof_jig::{
    CalibrationInput, JigError, JigModel, JigPoint, ModelSpec, Unit, calibrate, certify, compare,
};
use laserprof_sim::camera::BrownConrady;
use laserprof_sim::jig::{JigHead, seed_like_heads};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const ROW: f64 = 384.0;

fn distances() -> Vec<f64> {
    (0..=22).map(|i| 4.5 + 0.125 * f64::from(i)).collect()
}

fn input(points: Vec<JigPoint>) -> CalibrationInput {
    CalibrationInput {
        head: "front".into(),
        unit: Unit::In,
        points,
        row: Some(ROW),
        image_width: Some(1024),
        peak_settings: serde_json::Value::Null,
        created: "2026-01-01T00:00:00Z".into(),
        tool_version: "test".into(),
    }
}

/// Exact jig points of `head` on the centre row, with Gaussian noise of `sd` inches on the
/// recorded distance.
fn points(head: &JigHead, sd: f64, seed: u64) -> Vec<JigPoint> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, sd.max(1e-300)).unwrap();
    distances()
        .into_iter()
        .enumerate()
        .map(|(i, d)| JigPoint {
            image: Some(format!("jig_{i:02}.png")),
            pixel: head.column_at_row(d, ROW).unwrap(),
            distance: d + if sd > 0.0 {
                noise.sample(&mut rng)
            } else {
                0.0
            },
        })
        .collect()
}

fn ideal_front() -> JigHead {
    let [mut front, _] = seed_like_heads().unwrap();
    front.camera.intrinsics.distortion = BrownConrady::default();
    front
}

#[test]
fn pinhole1d_recovers_a_distortion_free_head_to_1e_9_inch() {
    let head = ideal_front();
    let cal = calibrate(&input(points(&head, 0.0, 1)), ModelSpec::Pinhole1d(0)).unwrap();
    let range = cal.model.valid_range;
    // Over the range and 10 % beyond each end.
    let span = range.pixel_max - range.pixel_min;
    let mut worst: f64 = 0.0;
    for i in 0..=100 {
        let u = range.pixel_min - 0.1 * span + 1.2 * span * f64::from(i) / 100.0;
        let truth = head.distance_at_pixel(u, ROW).unwrap();
        let got = cal.model.distance_at(u).unwrap();
        worst = worst.max((got.distance - truth).abs());
        assert_eq!(
            got.extrapolated,
            !(range.pixel_min..=range.pixel_max).contains(&u)
        );
    }
    assert!(worst < 1e-9, "worst error {worst:e} in");
    // The cubic cannot do this: the physics is projective, not polynomial.
    let cubic = calibrate(&input(points(&head, 0.0, 1)), ModelSpec::Poly(3)).unwrap();
    assert!(cubic.model.statistics.max_abs_residual > 1e-6);
}

#[test]
fn model_file_round_trips_and_is_checked() {
    let head = ideal_front();
    let cal = calibrate(&input(points(&head, 3e-4, 2)), ModelSpec::Poly(3)).unwrap();
    let text = cal.model.to_json_string().unwrap();
    assert!(text.contains("\"format\": \"laserprof/jig-model\""));
    assert!(text.contains("\"kind\": \"poly\""));
    let back = JigModel::from_json_str(&text, "m.json".as_ref()).unwrap();
    assert_eq!(back, cal.model);
    let at = back.distance_at(600.0).unwrap();
    assert_eq!(at, cal.model.distance_at(600.0).unwrap());
    let wrong = text.replace("laserprof/jig-model", "something/else");
    let err = JigModel::from_json_str(&wrong, "m.json".as_ref()).unwrap_err();
    assert!(
        err.to_string().contains("m.json") && err.to_string().contains("format"),
        "{err}"
    );
    let err = JigModel::from_json_str("{", "bad.json".as_ref()).unwrap_err();
    assert!(err.to_string().contains("bad.json"), "{err}");
}

#[test]
fn small_noise_passes_and_large_noise_fails() {
    let head = ideal_front();
    let quiet = calibrate(&input(points(&head, 3e-4, 3)), ModelSpec::Pinhole1d(0)).unwrap();
    let verdict = certify(&quiet.model, 0.002, 0.95).unwrap();
    assert!(verdict.pass, "{}", verdict.summary());
    assert!(verdict.reasons.is_empty());
    let noisy = calibrate(&input(points(&head, 0.01, 3)), ModelSpec::Pinhole1d(0)).unwrap();
    let verdict = certify(&noisy.model, 0.002, 0.95).unwrap();
    assert!(!verdict.pass);
    let text = verdict.summary();
    assert!(
        text.contains("FAIL") && text.contains("prediction interval"),
        "{text}"
    );
    assert!(
        text.contains("image jig_"),
        "the worst point is named: {text}"
    );
}

#[test]
fn one_wrong_distance_fails_and_is_named() {
    let head = ideal_front();
    let mut pts = points(&head, 3e-4, 4);
    pts[7].distance += 0.01;
    // The cubic fails too, but on its own misfit at the ends of the range (see the next test).
    let cubic = calibrate(&input(pts.clone()), ModelSpec::Poly(3)).unwrap();
    assert!(!certify(&cubic.model, 0.002, 0.95).unwrap().pass);
    for spec in [ModelSpec::Pinhole1d(0), ModelSpec::Pinhole1d(1)] {
        let cal = calibrate(&input(pts.clone()), spec).unwrap();
        let verdict = certify(&cal.model, 0.002, 0.95).unwrap();
        assert!(!verdict.pass, "{spec}");
        assert_eq!(
            verdict.max_abs_loo.image.as_deref(),
            Some("jig_07.png"),
            "{spec}"
        );
        assert!(
            verdict.reasons.iter().any(|r| r.contains("jig_07.png")),
            "{spec}: {:?}",
            verdict.reasons
        );
    }
}

#[test]
fn auto_prefers_the_physical_model_and_says_why() {
    let head = ideal_front();
    let cal = calibrate(&input(points(&head, 2e-5, 5)), ModelSpec::Auto).unwrap();
    let sel = cal.model.selection.clone().unwrap();
    assert!(sel.chosen.starts_with("pinhole1d"), "{}", sel.reason);
    assert!(sel.reason.contains("BIC") && sel.reason.contains("leave-one-out"));
    assert_eq!(sel.candidates.len(), 8);
    assert_eq!(cal.comparison.len(), 8);
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(16))]
    #[test]
    fn batch_equals_sequential(pixels in proptest::collection::vec(-100.0f64..1200.0, 0..300)) {
        let head = ideal_front();
        let cal = calibrate(&input(points(&head, 3e-4, 9)), ModelSpec::Pinhole1d(1)).unwrap();
        let batch = cal.model.distances_at(&pixels);
        proptest::prop_assert_eq!(batch.len(), pixels.len());
        for (b, &p) in batch.iter().zip(&pixels) {
            let one = cal.model.distance_at(p);
            proptest::prop_assert_eq!(b.as_ref().ok(), one.as_ref().ok());
        }
    }
}

#[test]
fn compare_measures_drift() {
    let head = ideal_front();
    let a = calibrate(&input(points(&head, 0.0, 6)), ModelSpec::Pinhole1d(0)).unwrap();
    let mut shifted = points(&head, 0.0, 6);
    for p in &mut shifted {
        p.distance += 0.003;
    }
    let b = calibrate(&input(shifted), ModelSpec::Pinhole1d(0)).unwrap();
    let c = compare(&a.model, &b.model, Some(0.002)).unwrap();
    assert!((c.max_abs_difference.value - 0.003).abs() < 1e-9);
    assert_eq!(c.within_tolerance, Some(false));
    let same = compare(&a.model, &a.model, Some(0.002)).unwrap();
    assert!(same.max_abs_difference.value < 1e-15 && same.within_tolerance == Some(true));
}

#[test]
fn bad_calibration_data_gives_clear_errors() {
    let head = ideal_front();
    let pts = points(&head, 0.0, 7);
    // Too few points for the model.
    let err = calibrate(&input(pts[..4].to_vec()), ModelSpec::Poly(3)).unwrap_err();
    assert!(
        matches!(
            err,
            JigError::TooFewPoints {
                needed: 5,
                got: 4,
                ..
            }
        ),
        "{err}"
    );
    // Two images swapped: not monotonic.
    let mut swapped = pts.clone();
    let d = swapped[3].distance;
    swapped[3].distance = swapped[4].distance;
    swapped[4].distance = d;
    let err = calibrate(&input(swapped), ModelSpec::Poly(3)).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("not monotonic") && msg.contains("jig_03.png"),
        "{msg}"
    );
    // Repeats at one distance are allowed and reported.
    let mut repeats = pts.clone();
    repeats.push(JigPoint {
        image: Some("again.png".into()),
        pixel: repeats[2].pixel + 0.05,
        distance: repeats[2].distance,
    });
    let cal = calibrate(&input(repeats), ModelSpec::Poly(3)).unwrap();
    assert!(
        cal.warnings
            .iter()
            .any(|w| w.contains("again.png") && w.contains("repeats"))
    );
    // NaN.
    let mut nan = pts.clone();
    nan[0].pixel = f64::NAN;
    assert!(calibrate(&input(nan), ModelSpec::Poly(3)).is_err());
    // Bad arguments to certify.
    let cal = calibrate(&input(pts), ModelSpec::Poly(3)).unwrap();
    assert!(certify(&cal.model, -1.0, 0.95).is_err());
    assert!(certify(&cal.model, 0.002, 1.5).is_err());
    assert!("poly:0".parse::<ModelSpec>().is_err() && "cubic:3".parse::<ModelSpec>().is_err());
    assert_eq!(
        "pinhole1d:2".parse::<ModelSpec>().unwrap(),
        ModelSpec::Pinhole1d(2)
    );
}
