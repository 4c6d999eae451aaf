//! `laserprof-jig apply`: map pixels to distances through a model file.

use std::process::ExitCode;

/// Map pixels to distances through a model file.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: &Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`apply` is not built yet")
}
