//! `laserprof-pipe process`: process a whole scan: raw records and images to corrected rings, ovality and a report.

use std::process::ExitCode;

/// Process a whole scan: raw records and images to corrected rings, ovality and a report.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: &Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`process` is not built yet")
}
