//! `laserprof-pipe pose`: robot yaw and pitch relative to the pipe from a front and a rear ring.

use std::process::ExitCode;

/// Robot yaw and pitch relative to the pipe from a front and a rear ring.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: &Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`pose` is not built yet")
}
