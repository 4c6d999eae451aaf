//! `laserprof-sim stripes`: stripe images with a known centre per row, and truth.csv.

use std::process::ExitCode;

/// Stripe images with a known centre per row, and truth.csv.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: &Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`stripes` is not built yet")
}
