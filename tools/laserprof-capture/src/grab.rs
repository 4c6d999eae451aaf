//! `laserprof-capture grab`: one frame, or the mean of N, as a 16-bit PNG with its metadata.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use laserprof_capture::average::{CaptureMetadata, grab_average, save_frame};
use laserprof_capture::check::LaserCheck;
use laserprof_capture::{SourceSpec, open};

/// One frame, or the mean of N frames, as a 16-bit PNG with a JSON sidecar.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Example:\n  laserprof-capture grab --source sim:distance=6 --frames 8 -o frame.png   (writes frame.png and frame.json)"
)]
pub struct Args {
    /// The camera: sim[:key=value,...], replay:DIR, v4l:/dev/videoN[,...], kamera[:N]
    #[arg(long)]
    pub source: SourceSpec,
    /// Frames to average (1..=10000)
    #[arg(long, default_value_t = 1, value_parser = laserprof_cli::args::usize_in(1..=10_000))]
    pub frames: usize,
    /// The PNG to write; its metadata goes beside it with the extension .json
    #[arg(long, short)]
    pub output: PathBuf,
    /// The row the laser is looked for on (default: the middle row, height / 2)
    #[arg(long)]
    pub row: Option<u32>,
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let mut source = open(&args.source)?;
    let frame = grab_average(&mut *source, args.frames)?;
    let metadata = CaptureMetadata::new(source.info(), &frame);
    save_frame(&args.output, &frame, &metadata)
        .with_context(|| format!("saving {}", args.output.display()))?;
    let row = args.row.unwrap_or(frame.height / 2);
    let check = LaserCheck::of(&frame, row, &args.output.display().to_string())?;
    println!(
        "{}: mean of {} frame(s), {}x{} {}; {check}",
        args.output.display(),
        args.frames,
        frame.width,
        frame.height,
        metadata.pixel_format
    );
    Ok(ExitCode::SUCCESS)
}
