//! `laserprof-sim chessboard`: chessboard images through a known camera, with the laser line on the board.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use laserprof_sim::chessboard::{
    Board, LaserSheet, Look, PoseRange, ViewEncoding, render_set, vga_test_camera,
};
use laserprof_sim::jig::seed_like_heads;

/// Chessboard images through a known camera, with the laser line on the board.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  laserprof-sim chessboard --camera front --views 20 --laser-views 6 --out calib-data/front/chessboard\n  \
laserprof-sim chessboard --camera test --views 20 --noise 2 --format png --out boards\n\n\
Cameras: front and rear are the shipped jig heads (1024x768, inches, with their laser planes);\n\
test is a 640x480 camera in millimetres without a laser. truth.json beside the images holds\n\
the camera, the board, every pose and true corner, and the laser plane (camera frame)."
)]
pub struct Args {
    /// Output directory (created).
    #[arg(long)]
    pub out: PathBuf,
    /// The camera: front, rear or test.
    #[arg(long, default_value = "front")]
    pub camera: String,
    /// Plain chessboard views.
    #[arg(long, default_value_t = 20, value_parser = laserprof_cli::args::usize_in(1..=10_000))]
    pub views: usize,
    /// Views with the laser line on the board (front and rear only).
    #[arg(long, default_value_t = 0, value_parser = laserprof_cli::args::usize_in(0..=10_000))]
    pub laser_views: usize,
    /// Inner corners COLSxROWS.
    #[arg(long, default_value = "9x6")]
    pub board: String,
    /// Square side in the camera's unit (inches for front/rear, mm for test); default 0.25 in or 20 mm.
    #[arg(long, value_parser = laserprof_cli::args::positive, allow_negative_numbers = true)]
    pub square: Option<f64>,
    /// Gaussian noise sigma in counts of the bit depth's full scale.
    #[arg(long, default_value_t = 2.0, value_parser = laserprof_cli::args::non_negative, allow_negative_numbers = true)]
    pub noise: f64,
    /// Optical blur sigma, px.
    #[arg(long, default_value_t = 0.8, value_parser = laserprof_cli::args::non_negative, allow_negative_numbers = true)]
    pub blur: f64,
    /// Vignetting: brightness loss at the corners (0..1).
    #[arg(long, default_value_t = 0.2, value_parser = laserprof_cli::args::f64_in(0.0..=1.0), allow_negative_numbers = true)]
    pub vignetting: f64,
    /// Bits per sample: 8 or 16.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u8).range(1..=16))]
    pub bit_depth: u8,
    /// png or jpg.
    #[arg(long, default_value = "png")]
    pub format: String,
    /// JPEG quality.
    #[arg(long, default_value_t = 95, value_parser = clap::value_parser!(u8).range(1..=100))]
    pub quality: u8,
    /// Largest board tilt, degrees.
    #[arg(long, default_value_t = 40.0, value_parser = laserprof_cli::args::f64_in(0.0..=89.0), allow_negative_numbers = true)]
    pub max_tilt_deg: f64,
    /// Seed of every random stream.
    #[arg(long, default_value_t = 2026)]
    pub seed: u64,
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let (cols, rows) = args
        .board
        .split_once('x')
        .and_then(|(a, b)| Some((a.parse::<usize>().ok()?, b.parse::<usize>().ok()?)))
        .filter(|(a, b)| *a >= 2 && *b >= 2)
        .with_context(|| format!("--board '{}': expected COLSxROWS, e.g. 9x6", args.board))?;
    let (intrinsics, laser, unit, square, depth) = match args.camera.as_str() {
        "front" | "rear" => {
            let heads = seed_like_heads()?;
            let head = heads
                .iter()
                .find(|h| h.name == args.camera)
                .context("head not found")?;
            let plane = head.laser_plane_camera();
            let sheet = LaserSheet {
                normal: plane.normal,
                distance: plane.offset,
                // About 2 px wide at the board distances; peak kept below clipping on white.
                sigma: 0.008,
                peak: 0.14,
            };
            (
                head.camera.intrinsics,
                Some(sheet),
                "in",
                args.square.unwrap_or(0.25),
                (3.0, 5.5),
            )
        }
        "test" => (
            vga_test_camera(),
            None,
            "mm",
            args.square.unwrap_or(20.0),
            (330.0, 480.0),
        ),
        c => bail!("--camera '{c}': expected front, rear or test"),
    };
    let encoding = match args.format.as_str() {
        "png" => ViewEncoding::Png,
        "jpg" | "jpeg" => ViewEncoding::Jpeg(args.quality),
        f => bail!("--format '{f}': expected png or jpg"),
    };
    let board = Board {
        cols,
        rows,
        square,
        margin: 0.6 * square,
    };
    let look = Look {
        noise_counts: args.noise,
        blur_px: args.blur,
        vignetting: args.vignetting,
        bit_depth: args.bit_depth,
        ..Look::default()
    };
    let range = PoseRange {
        depth,
        max_tilt_deg: args.max_tilt_deg,
        max_roll_deg: 25.0,
        border_px: 8.0,
    };
    let bar =
        laserprof_cli::progress_bar((args.views + args.laser_views) as u64, "chessboards", false);
    let (files, mut truth) = render_set(
        &intrinsics,
        &board,
        laser.as_ref(),
        &look,
        &range,
        (args.views, args.laser_views),
        encoding,
        args.seed,
        &|| bar.inc(1),
    )?;
    bar.finish_and_clear();
    truth.unit = unit.into();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    // The images and truth.json are committed together, or none of them.
    let mut staged = laserprof_cli::OutputSet::new();
    let mut bytes = 0;
    for (name, data) in &files {
        let path = args.out.join(name);
        staged
            .stage(&path, data)
            .with_context(|| format!("writing {}", path.display()))?;
        bytes += data.len();
    }
    let path = args.out.join("truth.json");
    let text = serde_json::to_string_pretty(&truth)? + "\n";
    staged
        .stage(&path, text.as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    staged.commit()?;
    eprintln!(
        "{} images ({} bytes) and truth.json in {}",
        files.len(),
        bytes,
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
