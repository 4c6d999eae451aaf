//! `laserprof-sim chessboard`: chessboard images through a known camera, with the laser line on the board.

use std::process::ExitCode;

/// Chessboard images through a known camera, with the laser line on the board.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: &Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`chessboard` is not built yet")
}
