//! `laserprof-jig intrinsics`: calibrate a camera's intrinsics and distortion from chessboard views.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use laserprof_camera::camera_file::CameraFile;
use laserprof_camera::corner_file::{CornersFile, read_corners};
use laserprof_camera::corners::find_corners_batch;
use laserprof_camera::cross_validation::cross_validate;
use laserprof_camera::intrinsics_report::{PhotoOutcome, ReportPhoto, intrinsics_report};
use laserprof_camera::{
    BoardGeometry, BoardSize, CalibrationOptions, ChannelImage, ColourChannel, CornerOptions,
    LensModel, View, calibrate_intrinsics,
};
use laserprof_cli::Length;
use nalgebra::Vector2;

/// Calibrate a camera's intrinsics and distortion from chessboard views.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  laserprof-jig intrinsics views/*.png --board 9x6 --square 20mm --out camera.json\n  \
laserprof-jig intrinsics --corners corners.json --board 9x6 --square 0.4in --lens opencv8 \\\n      \
--fix k3 --cross-validate --out camera.json --report camera.html\n\n\
camera.json has fx, fy, cx, cy, distortion (OpenCV order), rms_px, std (same layout) and\n\
per_view_rms. Corner files: laserprof corners JSON, a JSON list of {image, corners}, or\n\
mrgingham's 'filename x y level' lines (give --image-size unless the images can be read).\n\
Exit 0 when every view had the board, 1 when some were skipped, 2 on a usage error or when\n\
fewer than 3 views have the whole board."
)]
pub struct Args {
    /// Chessboard images (or use --corners).
    pub images: Vec<PathBuf>,
    /// Corners found earlier (laserprof JSON, JSON list, or mrgingham text).
    #[arg(long, conflicts_with = "images")]
    pub corners: Option<PathBuf>,
    /// Inner corners COLSxROWS, e.g. 9x6.
    #[arg(long)]
    pub board: BoardSize,
    /// Side of a square, with its unit (20mm, 0.4in).
    #[arg(long)]
    pub square: Length,
    /// Lens model.
    #[arg(long, value_enum, default_value = "opencv5")]
    pub lens: LensArg,
    /// Parameters held fixed (comma-separated: fx,fy,cx,cy,k1,k2,p1,p2,k3,k4,k5,k6).
    #[arg(long, value_delimiter = ',')]
    pub fix: Vec<String>,
    /// Keep every corner (no outlier rejection).
    #[arg(long)]
    pub keep_outliers: bool,
    /// Also calibrate the even and odd views separately and compare them over the image.
    #[arg(long)]
    pub cross_validate: bool,
    /// Image size WxH for corner files that do not record it.
    #[arg(long)]
    pub image_size: Option<String>,
    /// Corner order when corners are found in images (as `corners --order`): it sets the
    /// numbering of the worst corner.
    #[arg(
        long,
        value_enum,
        default_value = "laserprof",
        conflicts_with = "corners"
    )]
    pub order: crate::corners::OrderArg,
    /// Camera file to write (JSON).
    #[arg(long)]
    pub out: PathBuf,
    /// HTML report to write.
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// `--lens`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum LensArg {
    /// k1, k2, p1, p2, k3.
    Opencv5,
    /// k1, k2, p1, p2, k3, k4, k5, k6.
    Opencv8,
}

fn parse_size(s: &str) -> anyhow::Result<[u32; 2]> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .context("--image-size: expected WxH, e.g. 1024x768")?;
    Ok([
        w.trim().parse().context("--image-size width")?,
        h.trim().parse().context("--image-size height")?,
    ])
}

/// The views with the whole board, the image size when known, and every photo for the report
/// (the skipped ones are those rejected).
type FoundViews = (Vec<View>, Option<[u32; 2]>, Vec<ReportPhoto>);

fn views_from_corners(args: &Args, path: &Path) -> anyhow::Result<FoundViews> {
    let records = read_corners(path, args.board)?;
    let mut size = None;
    // A laserprof corners file records the size.
    if let Ok(text) = std::fs::read_to_string(path)
        && let Ok(f) = serde_json::from_str::<CornersFile>(&text)
    {
        size = f.image_size;
    }
    let mut photos = Vec::new();
    let mut views = Vec::new();
    for r in records {
        // Image names are relative to the corners file.
        let img = path.parent().unwrap_or(Path::new(".")).join(&r.image);
        let outcome = match r.corners {
            Some(c) => {
                if size.is_none() {
                    size = image_size_of(&img);
                }
                views.push(View {
                    name: r.image,
                    corners: c.iter().map(|p| Vector2::new(p[0], p[1])).collect(),
                });
                PhotoOutcome::View(views.len() - 1)
            }
            None => PhotoOutcome::Rejected(
                r.error
                    .unwrap_or_else(|| "no board recorded in the corners file".into()),
            ),
        };
        photos.push(ReportPhoto { path: img, outcome });
    }
    Ok((views, size, photos))
}

fn image_size_of(path: &Path) -> Option<[u32; 2]> {
    ChannelImage::open(path, ColourChannel::Luma)
        .ok()
        .map(|g| [g.width as u32, g.height as u32])
}

/// Views with the whole board that Zhang's closed form needs.
const MIN_VIEWS: usize = 3;

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let (views, mut size, photos) = match (&args.corners, args.images.is_empty()) {
        (Some(path), _) => views_from_corners(args, path)?,
        (None, false) => {
            let bar = laserprof_cli::progress_bar(args.images.len() as u64, "corners", false);
            let found = find_corners_batch(
                &args.images,
                args.board,
                ColourChannel::Luma,
                &CornerOptions {
                    order: args.order.into(),
                    ..CornerOptions::default()
                },
                &|| bar.inc(1),
            );
            bar.finish_and_clear();
            let mut size = None;
            let mut photos = Vec::new();
            let mut views = Vec::new();
            for (path, r) in found {
                let outcome = match r {
                    Ok((c, wh)) => {
                        if size.is_some_and(|s| s != wh) {
                            bail!(
                                "{}: image size {}x{} differs from the first image's",
                                path.display(),
                                wh[0],
                                wh[1]
                            );
                        }
                        size = Some(wh);
                        views.push(View {
                            name: path.display().to_string(),
                            corners: c,
                        });
                        PhotoOutcome::View(views.len() - 1)
                    }
                    Err(e) => {
                        eprintln!("{}: skipped: {e}", path.display());
                        PhotoOutcome::Rejected(e.to_string())
                    }
                };
                photos.push(ReportPhoto { path, outcome });
            }
            // The files give the size even when no board was found in them.
            if size.is_none() {
                size = args.images.iter().find_map(|p| image_size_of(p));
            }
            (views, size, photos)
        }
        (None, true) => bail!("give chessboard images or --corners FILE"),
    };
    let total = photos.len();
    let skipped = total - views.len();
    if views.len() < MIN_VIEWS {
        bail!(
            "the {} board was found in {} of {total} images ({} without it): intrinsics need at least {MIN_VIEWS} views with the whole board",
            args.board,
            views.len(),
            skipped
        );
    }
    if let Some(s) = &args.image_size {
        size = Some(parse_size(s)?);
    }
    let [width, height] = size.context("the image size is unknown: give --image-size WxH")?;
    let board = BoardGeometry {
        size: args.board,
        square: args.square.value,
    };
    let opts = CalibrationOptions {
        lens: match args.lens {
            LensArg::Opencv5 => LensModel::Opencv5,
            LensArg::Opencv8 => LensModel::Opencv8,
        },
        fixed: args.fix.clone(),
        reject_outliers: !args.keep_outliers,
    };
    let cal = calibrate_intrinsics(&views, &board, width, height, &opts)?;
    let cv = if args.cross_validate {
        Some(cross_validate(&views, &board, width, height, &opts)?)
    } else {
        None
    };
    let mut file = CameraFile::from_calibration(&cal);
    let extra = serde_json::json!({
        "board": args.board.to_string(),
        "square": args.square.value,
        "square_unit": args.square.unit.as_str(),
        "views": cal.view_names,
        "sigma_px": cal.sigma_px,
        "worst_corner": cal.worst,
        "rejected_corners": cal.rejected,
        "skipped_images": skipped,
        "cross_validation": cv.as_ref().map(|c| serde_json::json!({
            "rms_difference_px": c.rms_difference_px,
            "max_difference_px": c.max_difference_px,
        })),
    });
    if let serde_json::Value::Object(m) = extra {
        file.extra = m;
    }
    let text = serde_json::to_string_pretty(&file)? + "\n";
    // The model and its report are written together, or neither.
    let mut files = laserprof_cli::OutputSet::new();
    files
        .stage(&args.out, text.as_bytes())
        .with_context(|| format!("writing {}", args.out.display()))?;
    if let Some(r) = &args.report {
        let html = intrinsics_report(&cal, cv.as_ref(), &views, &photos);
        files
            .stage(r, html.as_bytes())
            .with_context(|| format!("writing {}", r.display()))?;
    }
    files.commit()?;
    let c = &cal.camera;
    println!(
        "{} views, {} corners rejected: fx {:.3} ± {:.3}, fy {:.3} ± {:.3}, cx {:.3} ± {:.3}, cy {:.3} ± {:.3} px; RMS {:.4} px; worst corner {:.4} px (view {}, corner {})",
        views.len(),
        cal.rejected,
        c.fx(),
        cal.std[0],
        c.fy(),
        cal.std[1],
        c.cx(),
        cal.std[2],
        c.cy(),
        cal.std[3],
        cal.rms_px,
        cal.worst.residual_px,
        cal.worst.view,
        cal.worst.corner
    );
    if let Some(cv) = &cv {
        println!(
            "cross-validation (even vs odd views): projection difference RMS {:.4} px, max {:.4} px",
            cv.rms_difference_px, cv.max_difference_px
        );
    }
    Ok(ExitCode::from(if skipped > 0 {
        laserprof_cli::EXIT_SOME_FAILED
    } else {
        laserprof_cli::EXIT_OK
    }))
}
