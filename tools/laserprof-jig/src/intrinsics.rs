//! `laserprof-jig intrinsics`: calibrate a camera's intrinsics and distortion from chessboard views.

use std::process::ExitCode;

/// Calibrate a camera's intrinsics and distortion from chessboard views.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: &Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`intrinsics` is not built yet")
}
