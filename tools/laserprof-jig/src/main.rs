//! `laserprof-jig`: calibrate and certify camera-laser heads on a one-axis jig.
//!
//! A thin tool: arguments are parsed here, every computation is in the `laserprof-jig` and
//! `laserprof-camera` libraries.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod apply;
mod calibrate;
mod certify;
mod common;
mod compare;
mod corners;
mod export;
mod intrinsics;
mod laser_plane;
mod ring_head;

/// Calibrate and certify camera-laser heads on a one-axis jig.
#[derive(Debug, Parser)]
#[command(
    name = "laserprof-jig",
    version,
    about = "Calibrate and certify camera-laser heads on a one-axis jig.",
    long_about = "laserprof-jig turns the bench jig's images and caliper distances into a head model (pixel -> distance), certifies it against a tolerance, compares it with an earlier calibration, and calibrates pinhole cameras and laser planes from chessboard views.",
    after_help = "Examples:\n  laserprof-jig calibrate --images jig/front --distances jig/front/distances.csv --head front \\\n      --model auto --tolerance 0.002in --out out/ --report out/jig-report.html\n  laserprof-jig certify --model out/front.json --tolerance 0.001in\n  laserprof-jig apply --model out/front.json --pixel 412.7\n\nExit status: 0 success (PASS), 1 some images skipped or a certification FAIL, 2 usage or fatal\nerror."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    // A variant whose `Args` struct carries a long description has no doc comment here: a
    // variant's would replace the struct's, which `--help` shows.
    /// Fit a head model to jig images at known distances, certify it, write the model file.
    // Boxed: its flags (the shared peak flags among them) make it far larger than the rest.
    Calibrate(Box<calibrate::Args>),
    Apply(apply::Args),
    Certify(certify::Args),
    Compare(compare::Args),
    /// Find chessboard corners to sub-pixel accuracy.
    Corners(corners::Args),
    /// Calibrate a camera's intrinsics and distortion from chessboard views.
    Intrinsics(intrinsics::Args),
    /// Fit the laser plane from images of the laser line on a chessboard.
    LaserPlane(laser_plane::Args),
    /// Export a camera model to OpenCV, ROS or mrcal.
    Export(export::Args),
    RingHead(ring_head::Args),
}

fn main() -> ExitCode {
    laserprof_cli::run_main(run)
}

fn run() -> anyhow::Result<ExitCode> {
    match Cli::parse().command {
        Command::Calibrate(args) => calibrate::run(&args),
        Command::Apply(args) => apply::run(&args),
        Command::Certify(args) => certify::run(&args),
        Command::Compare(args) => compare::run(&args),
        Command::Corners(args) => corners::run(&args),
        Command::Intrinsics(args) => intrinsics::run(&args),
        Command::LaserPlane(args) => laser_plane::run(&args),
        Command::Export(args) => export::run(&args),
        Command::RingHead(args) => ring_head::run(&args),
    }
}
