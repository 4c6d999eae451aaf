//! `laserprof-jig ring-head`: calibrate and certify a ring head (camera + laser plane or cone)
//! from images of its ring on a chessboard.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use laserprof_camera::corners::find_corners_in_file;
use laserprof_camera::head_file::ImageRecord;
use laserprof_camera::import::import;
use laserprof_camera::ring_head_calibration::{RingView, SurfaceKind, calibrate_ring_head};
use laserprof_camera::ring_head_certify::certify_ring_head;
use laserprof_camera::ring_head_file::RingHeadFile;
use laserprof_camera::ring_head_report::ring_head_report;
use laserprof_camera::ring_records::read_ring_records;
use laserprof_camera::{
    BoardGeometry, BoardSize, ColourChannel, CornerOptions, camera_file::CameraFile, estimate_pose,
};
use laserprof_cli::{Length, LengthUnit};

/// Calibrate and certify a ring head from images of its ring on a chessboard.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Example:\n  laserprof-jig ring-head --camera camera.json --rings board-rings.csv --board 9x6 \\\n      \
--square 20mm --unit mm --surface cone --tolerance 0.2mm --out ring-head.json --report ring-head.html\n\n\
--rings is the radial extraction's table of the ring-on-board images (one record per image and\n\
ray: path,ray,angle_deg,status,u,v,radius_px,amplitude,width_used,message; paths relative to\n\
the table). Corners are found in the green channel of each image, its board pose from the\n\
camera, and the ring pixels lifted onto the board. Residuals, intervals and the tolerance are\n\
radii about the laser's axis.\n\n\
Exit status: 0 all images used (and PASS with --tolerance), 1 an image skipped or FAIL,\n\
2 usage or fatal error."
)]
pub struct Args {
    /// The camera (laserprof camera JSON, OpenCV/ROS YAML or mrcal .cameramodel).
    #[arg(long)]
    pub camera: PathBuf,
    /// Ring records of the ring-on-board images (CSV).
    #[arg(long)]
    pub rings: PathBuf,
    /// Inner corners COLSxROWS.
    #[arg(long)]
    pub board: BoardSize,
    /// Side of a square, with its unit.
    #[arg(long)]
    pub square: Length,
    /// Unit of the model file: in or mm.
    #[arg(long, default_value = "in")]
    pub unit: String,
    /// The laser surface: plane or cone.
    #[arg(long, default_value = "plane")]
    pub surface: SurfaceKind,
    /// Standard uncertainty of a ring pixel (px) for the propagated radius uncertainty.
    #[arg(long, default_value_t = 0.1, value_parser = laserprof_cli::args::non_negative, allow_negative_numbers = true)]
    pub pixel_sigma: f64,
    /// Certify against this radius tolerance (with its unit).
    #[arg(long)]
    pub tolerance: Option<Length>,
    /// Confidence of the prediction interval, in (0, 1).
    #[arg(long, default_value_t = 0.95, value_parser = laserprof_cli::args::open_unit)]
    pub confidence: f64,
    /// Model file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// HTML report to write.
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// The camera's parameter standard deviations when its file records them (empty otherwise).
fn camera_std(path: &Path) -> Vec<f64> {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| serde_json::from_str::<CameraFile>(&t).ok())
        .and_then(|f| f.std)
        .map(|s| {
            let mut v = vec![s.fx, s.fy, s.cx, s.cy];
            v.extend(s.distortion);
            v
        })
        .unwrap_or_default()
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let unit = match args.unit.as_str() {
        "in" => LengthUnit::In,
        "mm" => LengthUnit::Mm,
        u => bail!("--unit '{u}': expected in or mm"),
    };
    let camera = import(&args.camera)?;
    let board = BoardGeometry {
        size: args.board,
        square: args.square.to_unit(unit),
    };
    let images = read_ring_records(&args.rings)?;
    let dir = args.rings.parent().unwrap_or(Path::new("."));
    let mut views = Vec::new();
    let mut records = Vec::new();
    for image in &images {
        let path = dir.join(&image.path);
        let pixels = image.pixels();
        let posed = find_corners_in_file(
            &path,
            board.size,
            ColourChannel::Green,
            &CornerOptions::default(),
        )
        .and_then(|(corners, _)| estimate_pose(&camera, &board, &corners));
        match posed {
            Ok(pose) => {
                records.push(ImageRecord {
                    image: image.path.clone(),
                    points: pixels.len(),
                    error: None,
                });
                views.push(RingView {
                    name: image.path.clone(),
                    pose,
                    pixels,
                });
            }
            Err(e) => {
                eprintln!("{}: skipped: {e}", path.display());
                records.push(ImageRecord {
                    image: image.path.clone(),
                    points: 0,
                    error: Some(e.to_string()),
                });
            }
        }
    }
    let skipped = records.iter().filter(|r| r.error.is_some()).count();
    let cal = calibrate_ring_head(
        &camera,
        &camera_std(&args.camera),
        &board,
        &views,
        args.surface,
        args.pixel_sigma,
    )
    .with_context(|| format!("calibrating the ring head from {}", args.rings.display()))?;
    let certification = args
        .tolerance
        .map(|t| certify_ring_head(&cal, unit.as_str(), t.to_unit(unit), args.confidence))
        .transpose()?;
    println!(
        "ring head ({:?}) from {} views, {} points: radius residual standard error {:.6} {}",
        args.surface,
        cal.views_used,
        cal.points.len(),
        cal.residual_sd,
        unit.as_str()
    );
    if let Some(c) = &certification {
        print!("{}", c.summary());
    }
    let pass = certification.as_ref().is_none_or(|c| c.pass);
    let file = RingHeadFile::new(unit.as_str(), cal, certification, records);
    laserprof_cli::output::write_atomic(&args.out, file.to_json()?.as_bytes())
        .with_context(|| format!("writing {}", args.out.display()))?;
    if let Some(report) = &args.report {
        laserprof_cli::output::write_atomic(report, ring_head_report(&file).as_bytes())
            .with_context(|| format!("writing {}", report.display()))?;
    }
    Ok(ExitCode::from(if skipped > 0 || !pass { 1 } else { 0 }))
}
