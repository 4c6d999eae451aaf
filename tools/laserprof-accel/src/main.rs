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
#[command(name = "laserprof-accel", version, about)]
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
