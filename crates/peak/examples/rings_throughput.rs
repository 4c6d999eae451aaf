//! Frames per second of the ring extraction on a 960 x 720 frame (1080 rays), on 1 and 2
//! threads, beside the decode alone: `--frames N` copies of one rendered frame (default 40),
//! `--method NAME` the detector (default `gauss-fit`).
//!
//! `cargo run -p laserprof-peak --example rings_throughput -- [--frames N] [--method NAME]`

#![allow(clippy::unwrap_used)] // A measurement: a failed unwrap ends it.

use std::time::Instant;

use laserprof_peak::rings::{RingOptions, extract_rings_batch};
use laserprof_peak::{Channel, Method, PeakError, RowSpec, read_rows};
use laserprof_sim::encode::{ImageFormat, encode_raster};
use laserprof_sim::rings::{RingScene, render_ring};
use rayon::prelude::*;

fn main() {
    let mut args = std::env::args().skip(1);
    let mut frames = 40;
    let mut method = Method::GaussFit;
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--frames" => frames = args.next().and_then(|n| n.parse().ok()).unwrap_or(frames),
            "--method" => method = args.next().unwrap_or_default().parse().unwrap(),
            _ => {}
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ring.png");
    let frame = render_ring(&RingScene::standard(), 1).unwrap();
    std::fs::write(
        &path,
        encode_raster(&frame.image, ImageFormat::Png8).unwrap(),
    )
    .unwrap();
    let paths = vec![path; frames];
    for jobs in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(jobs)
            .build()
            .unwrap();
        let start = Instant::now();
        pool.install(|| {
            paths.par_iter().for_each(|p| {
                read_rows(p, Channel::Red, &RowSpec::All, 0).unwrap();
            });
        });
        let decode = start.elapsed().as_secs_f64();
        for (label, centre) in [("estimated", None), ("given", Some((479.5, 359.5)))] {
            let options = RingOptions {
                centre,
                ..RingOptions::default()
            };
            let start = Instant::now();
            let mut ok = 0;
            extract_rings_batch(&paths, &options, jobs, |_, records| {
                ok += records.iter().filter(|r| r.point.is_some()).count();
                Ok::<(), PeakError>(())
            })
            .unwrap();
            let total = start.elapsed().as_secs_f64();
            let n = frames as f64;
            println!(
                "{method}, jobs {jobs}, centre {label}: decode {:.2} ms/frame ({:.0} frames/s), decode + rings \
                 {:.2} ms/frame ({:.0} frames/s), rings after decode {:.2} ms/frame ({:.0} frames/s); \
                 {:.1} points per frame",
                1e3 * decode / n,
                n / decode,
                1e3 * total / n,
                n / total,
                1e3 * (total - decode) / n,
                n / (total - decode),
                ok as f64 / n
            );
        }
    }
}
