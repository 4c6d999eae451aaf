//! `laserprof-peak`: find the laser line in images, or the peaks of a 1-D series.
//!
//! A thin tool: arguments are parsed here, every computation is in the `laserprof-peak` library.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod detect;
mod series;

/// Find the laser line in images with sub-pixel accuracy, in bulk, or the peaks of a series.
#[derive(Debug, Parser)]
#[command(name = "laserprof-peak", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The laser's position along rows of image files: one record per (image, row).
    Detect(detect::Args),
    /// Every peak of a 1-D series (one number per line, or a column of a CSV).
    Series(series::Args),
}

fn main() -> ExitCode {
    laserprof_cli::run_main(run)
}

fn run() -> anyhow::Result<ExitCode> {
    match Cli::parse().command {
        Command::Detect(args) => detect::run(&args),
        Command::Series(args) => series::run(&args),
    }
}
