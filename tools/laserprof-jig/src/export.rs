//! `laserprof-jig export`: export a camera model to OpenCV, ROS or mrcal.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use laserprof_camera::export::{ExportFormat, export};
use laserprof_camera::head_file::HeadFile;
use laserprof_camera::import::import;

/// Export a camera model to OpenCV, ROS or mrcal.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  laserprof-jig export camera.json --to opencv -o camera.yaml\n  \
laserprof-jig export head.json --to mrcal -o front.cameramodel\n\n\
The input may be a laserprof camera or head file, or an OpenCV/ROS YAML or mrcal model\n\
(so a camera calibrated elsewhere converts too)."
)]
pub struct Args {
    /// The camera (or head) file.
    pub camera: PathBuf,
    /// Target format.
    #[arg(long)]
    pub to: ExportFormat,
    /// Output file; stdout when absent.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let camera = match import(&args.camera) {
        Ok(c) => c,
        Err(e) => match HeadFile::open(&args.camera) {
            Ok(h) => h.head.camera,
            Err(_) => return Err(e.into()),
        },
    };
    let text = export(&camera, args.to);
    let mut out = laserprof_cli::Output::open(args.output.as_deref())?;
    std::io::Write::write_all(&mut out, text.as_bytes())?;
    out.finish().context("writing the export")?;
    Ok(ExitCode::SUCCESS)
}
