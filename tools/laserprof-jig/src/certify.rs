//! `laserprof-jig certify`: re-run the certification verdict of a model file for another tolerance.

use std::process::ExitCode;

/// Re-run the certification verdict of a model file for another tolerance.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: &Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`certify` is not built yet")
}
