//! `laserprof-jig compare`: drift of one head between two calibrations.

use std::process::ExitCode;

/// Drift of one head between two calibrations.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: &Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`compare` is not built yet")
}
