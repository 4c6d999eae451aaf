//! `laserprof-jig laser-plane`: fit the laser plane from images of the laser line on a chessboard.

use std::process::ExitCode;

/// Fit the laser plane from images of the laser line on a chessboard.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: &Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`laser-plane` is not built yet")
}
