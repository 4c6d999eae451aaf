//! `laserprof-sim jig`: a jig image set for one or two heads from a known camera-laser geometry.

use std::process::ExitCode;

/// A jig image set for one or two heads from a known camera-laser geometry.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: &Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`jig` is not built yet")
}
