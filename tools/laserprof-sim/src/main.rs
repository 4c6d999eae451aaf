//! `laserprof-sim`: generate ground-truth data: stripe images, jig image sets, chessboards, ring-laser frames.
//!
//! A thin tool: arguments are parsed here, every computation is in the `laserprof-sim` library.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod chessboard;
mod jig;
mod rings;
mod stripes;
mod values;

/// Generate ground-truth data: stripe images, jig image sets, chessboards, ring-laser frames.
#[derive(Debug, Parser)]
#[command(
    name = "laserprof-sim",
    version,
    about = "Generate ground-truth data: stripe images, jig image sets, chessboards, ring-laser frames.",
    long_about = "laserprof-sim makes test data with a known answer: laser-stripe images with their true centre line, complete jig image sets of simulated heads with distance tables, and chessboard views of a known camera, to check detectors, calibrations and the whole chain.",
    after_help = "Examples:\n  laserprof-sim stripes --count 2000 --out stripes --width-px 2 --amplitude 200 --noise 3 --seed 1\n  laserprof-sim jig --out jig/\n  laserprof-sim chessboard --out boards/ --views 20\n  laserprof-sim rings --out scan/ --frames 20 --occlude 250:290\n\nExit status: 0 success, 1 some images could not be written (stripes), 2 usage or fatal error."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    // A variant whose `Args` struct carries a long description has no doc comment here: a
    // variant's would replace the struct's, which `--help` shows.
    /// Stripe images with a known centre per row, and truth.csv.
    Stripes(stripes::Args),
    Jig(jig::Args),
    /// Chessboard images through a known camera, with the laser line on the board.
    Chessboard(chessboard::Args),
    /// Ring-laser frames in a pipe of known shape (a scan along it), with their truth.
    Rings(rings::Args),
}

fn main() -> ExitCode {
    laserprof_cli::run_main(run)
}

fn run() -> anyhow::Result<ExitCode> {
    match Cli::parse().command {
        Command::Stripes(args) => stripes::run(&args),
        Command::Jig(args) => jig::run(&args),
        Command::Chessboard(args) => chessboard::run(&args),
        Command::Rings(args) => rings::run(&args),
    }
}
