//! `laserprof-jig corners`: find chessboard corners to sub-pixel accuracy.

use std::process::ExitCode;

/// Find chessboard corners to sub-pixel accuracy.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: &Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`corners` is not built yet")
}
