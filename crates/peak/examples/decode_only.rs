//! The floor under `laserprof-peak detect --all-rows`: decode every image of a folder whole
//! (through `image`, as a viewer would) and do nothing else, on `--jobs` threads. BENCHMARKS.md
//! compares the detector's throughput with this.
//!
//! `cargo run -p laserprof-peak --example decode_only -- DIR [--jobs N]`

use std::path::PathBuf;
use std::process::ExitCode;

use rayon::prelude::*;

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let mut folder = None;
    let mut jobs = 0;
    while let Some(arg) = args.next() {
        if arg == "--jobs" {
            match args.next().and_then(|j| j.parse().ok()) {
                Some(j) => jobs = j,
                None => {
                    eprintln!("--jobs needs a number of threads (0: one per core)");
                    return ExitCode::from(2);
                }
            }
        } else {
            folder = Some(PathBuf::from(arg));
        }
    }
    let Some(folder) = folder else {
        eprintln!("usage: decode_only DIR [--jobs N]");
        return ExitCode::from(2);
    };
    let paths = match laserprof_peak::list_image_folder(&folder) {
        Ok(paths) => paths,
        Err(err) => {
            eprintln!("listing {}: {err}", folder.display());
            return ExitCode::from(2);
        }
    };
    let pool = match rayon::ThreadPoolBuilder::new().num_threads(jobs).build() {
        Ok(pool) => pool,
        Err(err) => {
            eprintln!("starting {jobs} threads: {err}");
            return ExitCode::from(2);
        }
    };
    // The decoded bytes are summed so that the decoding cannot be left out.
    let (decoded, failed, checksum) = pool.install(|| {
        paths
            .par_iter()
            .map(|path| match image::open(path) {
                Ok(img) => (
                    1usize,
                    0usize,
                    img.as_bytes().iter().map(|&b| u64::from(b)).sum(),
                ),
                Err(_) => (0, 1, 0u64),
            })
            .reduce(
                || (0, 0, 0),
                |a, b| (a.0 + b.0, a.1 + b.1, a.2.wrapping_add(b.2)),
            )
    });
    println!("decoded {decoded} images ({failed} failed), byte sum {checksum}");
    if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}
