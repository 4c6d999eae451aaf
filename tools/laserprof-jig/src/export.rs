//! `laserprof-jig export`: export a camera model to opencv, ros or mrcal.

use std::process::ExitCode;

/// Export a camera model to OpenCV, ROS or mrcal.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: &Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`export` is not built yet")
}
