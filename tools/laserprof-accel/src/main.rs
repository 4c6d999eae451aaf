//! `laserprof-accel`: accelerometer mounting alignment, calibration, pitch and roll.
//!
//! A thin tool: arguments are parsed here, every computation is in the `laserprof-accel`
//! library (and `laserprof-sim` for `simulate`).

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod align;
mod angles;
mod calibrate;
mod common;
mod simulate;

/// Accelerometer mounting alignment, multi-position calibration, pitch and roll.
#[derive(Debug, Parser)]
#[command(
    name = "laserprof-accel",
    version,
    about = "Accelerometer mounting alignment, multi-position calibration, pitch and roll.",
    long_about = "laserprof-accel calibrates the robot's accelerometer from readings in several static poses (or a continuous log), finds how it is mounted on the robot, and turns scan readings into pitch and roll with their uncertainties.",
    after_help = "Examples:\n  laserprof-accel calibrate poses.csv --model 9 --out accel.json\n  laserprof-accel align --level level.csv --reference pitched.csv --tilt-deg 30 --axis y \\\n      --cal accel.json --out align.json\n  laserprof-accel angles --cal accel.json --align align.json readings.csv -o angles.csv\n\nExit status: 0 success, 1 some readings failed (written as error rows), 2 usage or fatal error."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Mounting alignment from a level reading (+ tilted references) or a given matrix.
    Align(align::Args),
    /// Multi-position (9/12-parameter) or six-position calibration from static poses.
    Calibrate(calibrate::Args),
    /// Pitch and roll with standard uncertainties for every reading.
    Angles(angles::Args),
    /// Simulated readings through a known sensor at known orientations.
    Simulate(simulate::Args),
}

fn main() -> ExitCode {
    laserprof_cli::run_main(run)
}

fn run() -> anyhow::Result<ExitCode> {
    match Cli::parse().command {
        Command::Align(args) => align::run(&args),
        Command::Calibrate(args) => calibrate::run(&args),
        Command::Angles(args) => angles::run(&args),
        Command::Simulate(args) => simulate::run(&args),
    }
}
