//! `laserprof-pipe ring-scan`: a ring-laser head's frames to per-frame rings, ovality and pose.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use laserprof_camera::ring_head_file::RingHeadFile;
use laserprof_camera::ring_records::read_ring_records;
use laserprof_cli::{Length, LengthUnit};
use laserprof_scan::ring_scan::{RingScanOptions, process_ring_scan, read_frames};

/// Per-frame rings, ovality and pose of a ring-laser scan.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Example:\n  laserprof-pipe ring-scan --rings rings.csv --frames frames.csv \\\n      \
--model ring-head.json --baseline 100mm --out results/\n\n\
--rings is the radial extraction's table (one record per image and ray:\n\
path,ray,angle_deg,status,u,v,radius_px,amplitude,width_used,message); --frames is CSV\n\
`frame,distance` (the frame's image as the records name it, or its file name; the distance in\n\
the model's unit). Writes ring_frames.csv: per frame its rays and points, centroid, flow area,\n\
diameters and ASTM F1216 ovality as measured, the best-fit ellipse, the pose from this frame's\n\
and the ring --baseline along, and the ovality on the pipe's cross-section.\n\n\
Exit status: 0 every frame has a ring and a pose, 1 some frame lacks one (the table says why),\n\
2 usage or fatal error."
)]
pub struct Args {
    /// Ring records of the scan's frames (CSV).
    #[arg(long)]
    pub rings: PathBuf,
    /// Frames and their odometer distances (CSV frame,distance).
    #[arg(long)]
    pub frames: PathBuf,
    /// The ring-head model file.
    #[arg(long)]
    pub model: PathBuf,
    /// Least distance between the two frames that give a frame's pose (0: no pose).
    #[arg(long, default_value = "0mm")]
    pub baseline: Length,
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let model = RingHeadFile::open(&args.model)?;
    let unit = match model.unit.as_str() {
        "in" => LengthUnit::In,
        "mm" => LengthUnit::Mm,
        u => bail!("{}: unit '{u}': expected in or mm", args.model.display()),
    };
    let images = read_ring_records(&args.rings)?;
    let frames = read_frames(&args.frames)?;
    let options = RingScanOptions::new(args.baseline.to_unit(unit));
    let result = process_ring_scan(
        &images,
        &args.rings.display().to_string(),
        &frames,
        model.head(),
        &options,
    )?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let table = args.out.join("ring_frames.csv");
    laserprof_cli::output::write_atomic(&table, &result.frames_csv()?)
        .with_context(|| format!("writing {}", table.display()))?;
    let failures = result.failures();
    for f in &failures {
        eprintln!("{f}");
    }
    println!(
        "{} frames, {} with a ring: {}",
        result.frames.len(),
        result
            .frames
            .iter()
            .filter(|f| f.uncorrected.is_ok())
            .count(),
        table.display()
    );
    Ok(ExitCode::from(u8::from(!failures.is_empty())))
}
