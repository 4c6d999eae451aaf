//! `laserprof-jig calibrate`: fit a head model to jig images at known distances, certify it, write the model file.

use std::process::ExitCode;

/// Fit a head model to jig images at known distances, certify it, write the model file.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: &Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`calibrate` is not built yet")
}
