//! `laserprof-pipe`: pipe-profile post-processing: rings, pose, corrected wireframes and astm ovality.
//!
//! A thin tool: arguments are parsed here, every computation is in the `laserprof-pipe` library.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod bumps;
mod pose;
mod predict;
mod process;
mod ring;
mod ring_scan;
mod simulate;
mod summary;

/// Head-to-head distances (PQ) outside this range, in inches, are warned about: legal, but
/// most likely a typo or the wrong unit.
const PLAUSIBLE_PQ_IN: std::ops::RangeInclusive<f64> = 1.0..=400.0;

/// Pipe-profile post-processing: rings, pose, corrected wireframes and ASTM ovality.
#[derive(Debug, Parser)]
#[command(
    name = "laserprof-pipe",
    version,
    about = "Pipe-profile post-processing: rings, pose, corrected wireframes and ASTM ovality.",
    long_about = "laserprof-pipe turns a pipe-profiling scan (raw file, laser images, head models and the accelerometer) into pose-corrected rings, ASTM F1216 ovality with its uncertainty, flow area, and the report; it also estimates the robot's pose from two rings and predicts the ovality error of a tilted robot.",
    after_help = "Examples:\n  laserprof-pipe process --raw scan/scan_raw.csv --images scan/images --front front.json \\\n      --rear rear.json --pq 32.358in --out results/\n  laserprof-pipe pose --front sim/front.csv --rear sim/rear.csv --pq 32.358in\n  laserprof-pipe predict --theta-h-deg 20 --format json\n  laserprof-pipe summary --scan-list scans.csv --out results/ -o scans_summary.csv\n\nExit status: 0 success, 1 some readings failed (reported, the rest processed), 2 usage or fatal\nerror."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Process a whole scan: raw records and images to corrected rings, ovality and a report.
    Process(Box<process::Args>),
    /// Centroid, diameters and ovality of one ring.
    Ring(ring::Args),
    /// Per-frame rings, ovality and pose of a ring-laser scan (ring records + frames + model).
    RingScan(ring_scan::Args),
    /// Robot yaw and pitch relative to the pipe from a front and a rear ring.
    Pose(pose::Args),
    /// Chapter-3 predictions: erroneous ovality, distance error, bump pitch, liner over-design.
    Predict(predict::Args),
    /// Measured ovality of processed bump scans, for `process --bumps`.
    Bumps(bumps::Args),
    /// Simulate rings or a whole scan of a known pipe along a robot path.
    Simulate(simulate::Args),
    /// One table over the scans of a scan list processed with `process --scan-list`.
    Summary(summary::Args),
}

/// The ring source a `--source` flag names (its parser allows `laser` and `tactile`).
fn source_of(word: &str) -> laserprof_pipe::Source {
    if word == "tactile" {
        laserprof_pipe::Source::Tactile
    } else {
        laserprof_pipe::Source::Laser
    }
}

fn main() -> ExitCode {
    laserprof_cli::run_main(run)
}

fn run() -> anyhow::Result<ExitCode> {
    match Cli::parse().command {
        Command::Process(args) => process::run(&args),
        Command::Ring(args) => ring::run(&args),
        Command::RingScan(args) => ring_scan::run(&args),
        Command::Pose(args) => pose::run(&args),
        Command::Predict(args) => predict::run(&args),
        Command::Simulate(args) => simulate::run(&args),
        Command::Bumps(args) => bumps::run(&args),
        Command::Summary(args) => summary::run(&args),
    }
}
