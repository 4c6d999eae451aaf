//! `laserprof-pipe simulate`: simulate rings or a whole scan of a known pipe along a robot path.

use std::process::ExitCode;

/// Simulate rings or a whole scan of a known pipe along a robot path.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: &Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`simulate` is not built yet")
}
