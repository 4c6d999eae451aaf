//! Cost of the accurate fit against a plain faer least-squares solve of the same raw design
//! (the baseline, same run), on NIST Filip's size (82 x 11) and a 1000-point cubic, plus GUM
//! propagation first order vs Monte Carlo.
#![allow(clippy::unwrap_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use faer::Mat;
use faer::linalg::solvers::SolveLstsq;
use laserprof_stats::{Input, InputSet, Model, PropagationOptions, fit_polynomial, propagate};
use std::hint::black_box;

fn data(n: usize) -> (Vec<f64>, Vec<f64>) {
    let x: Vec<f64> = (0..n)
        .map(|i| -8.8 + 5.8 * i as f64 / (n - 1) as f64)
        .collect();
    let y = x
        .iter()
        .map(|v| 0.9 + 0.01 * v.sin() + 1e-4 * ((v * 37.0).sin()))
        .collect();
    (x, y)
}

fn baseline(x: &[f64], y: &[f64], degree: usize) -> Mat<f64> {
    let a = Mat::<f64>::from_fn(x.len(), degree + 1, |i, k| x[i].powi(k as i32));
    let b = Mat::<f64>::from_fn(y.len(), 1, |i, _| y[i]);
    a.col_piv_qr().solve_lstsq(&b)
}

fn bench(c: &mut Criterion) {
    for (n, degree) in [(82, 10), (1000, 3)] {
        let (x, y) = data(n);
        let mut g = c.benchmark_group(format!("n{n}_degree{degree}"));
        g.bench_function("baseline_faer_qr_lstsq", |b| {
            b.iter(|| baseline(black_box(&x), black_box(&y), degree))
        });
        g.bench_function("fit_polynomial", |b| {
            b.iter(|| fit_polynomial(black_box(&x), black_box(&y), degree, true).unwrap())
        });
        g.bench_function("fit_and_table", |b| {
            b.iter(|| {
                fit_polynomial(black_box(&x), black_box(&y), degree, true)
                    .unwrap()
                    .table(0.95, &[vec![-5.0]])
                    .unwrap()
            })
        });
        g.finish();
    }
    let model = Model::parse(&["q = 100*(dmax - dmean)/dmean"]).unwrap();
    let inputs = InputSet::new(vec![
        Input::new("dmax", 12.04, 0.001446),
        Input::new("dmean", 12.0, 0.001446),
    ])
    .unwrap();
    let mut g = c.benchmark_group("propagate_ovality");
    g.bench_function("first_order", |b| {
        b.iter(|| propagate(&model, &inputs, &PropagationOptions::default()).unwrap())
    });
    g.bench_function("monte_carlo_100k", |b| {
        let opts = PropagationOptions {
            monte_carlo: Some(100_000),
            ..PropagationOptions::default()
        };
        b.iter(|| propagate(&model, &inputs, &opts).unwrap())
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
