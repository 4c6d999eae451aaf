//! Generates a simulated scan on disk for `laserprof-pipe process`: the raw data file, one laser
//! image per (stop, head, angular stop) and the two head models (see `tests/integration/support/scan_gen.rs`).
//!
//! ```sh
//! cargo run -p laserprof-scan --example scan_images -- scan88 88 200
//! ```
//! Arguments: output directory, stops (default 4), angular stops (default 200), meander in
//! degrees (default 3).

#[path = "../tests/integration/support/scan_gen.rs"]
#[allow(dead_code)] // the generator also carries the tests' helper for spoiling a scan
mod scan_gen;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let Some(dir) = args.next().map(std::path::PathBuf::from) else {
        anyhow::bail!("usage: scan_images DIR [STOPS [ANGULAR_STOPS [MEANDER_DEG]]]");
    };
    let number = |s: Option<String>, default: f64| -> anyhow::Result<f64> {
        s.map_or(Ok(default), |s| {
            s.parse().map_err(|e| anyhow::anyhow!("'{s}': {e}"))
        })
    };
    let stops = number(args.next(), 4.0)? as usize;
    let angular_stops = number(args.next(), 200.0)? as usize;
    let meander_deg = number(args.next(), 3.0)?;
    let threads = std::thread::available_parallelism().map_or(2, usize::from);
    let t = std::time::Instant::now();
    let g = scan_gen::generate(
        &dir,
        &scan_gen::GenSpec {
            stops,
            angular_stops,
            threads,
            meander_deg,
        },
    )?;
    eprintln!(
        "{} stops, {} images in {} ({:.1} s); raw file {}; models {} {}; |PQ| {} in",
        g.truth.stops.len(),
        2 * stops * angular_stops,
        g.images.display(),
        t.elapsed().as_secs_f64(),
        g.raw.display(),
        g.front_model.display(),
        g.rear_model.display(),
        g.pq
    );
    Ok(())
}
