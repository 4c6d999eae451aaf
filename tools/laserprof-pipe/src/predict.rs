//! `laserprof-pipe predict`: chapter-3 predictions: erroneous ovality, distance error, bump pitch, liner over-design.

use std::process::ExitCode;

/// Chapter-3 predictions: erroneous ovality, distance error, bump pitch, liner over-design.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: &Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`predict` is not built yet")
}
