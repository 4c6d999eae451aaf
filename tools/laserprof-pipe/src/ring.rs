//! `laserprof-pipe ring`: centroid, diameters and ovality of one ring.

use std::process::ExitCode;

/// Centroid, diameters and ovality of one ring.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: &Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`ring` is not built yet")
}
