//! `laserprof-jig corners`: find chessboard corners to sub-pixel accuracy.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use laserprof_camera::corner_file::{CORNERS_FORMAT, CornersFile, ImageCorners};
use laserprof_camera::corners::find_corners_batch;
use laserprof_camera::{BoardSize, ColourChannel, CornerOptions, CornerOrder, Refinement};

/// Find chessboard corners to sub-pixel accuracy.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Example:\n  laserprof-jig corners views/*.png --board 9x6 -o corners.json\n\n\
One record per image, in input order; an image without the whole board gets its reason.\n\
Exit 0 when every board was found, 1 when some were not, 2 on a usage error."
)]
pub struct Args {
    /// Chessboard images (8- or 16-bit, grey or colour).
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// Inner corners COLSxROWS, e.g. 9x6.
    #[arg(long)]
    pub board: BoardSize,
    /// Channel to search (green for boards crossed by a red laser line).
    #[arg(long, value_enum, default_value = "luma")]
    pub channel: ChannelArg,
    /// Sub-pixel refinement.
    #[arg(long, value_enum, default_value = "saddle")]
    pub refine: RefineArg,
    /// Corner order: row-major, right-handed in the image, first corner nearest the image
    /// origin (laserprof), or as OpenCV's findChessboardCorners gives it (opencv).
    #[arg(long, value_enum, default_value = "laserprof")]
    pub order: OrderArg,
    /// Output file (JSON); stdout when absent.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

/// `--order`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum OrderArg {
    /// First corner nearest the image origin.
    Laserprof,
    /// OpenCV's findChessboardCorners order.
    Opencv,
}

impl From<OrderArg> for CornerOrder {
    fn from(o: OrderArg) -> Self {
        match o {
            OrderArg::Laserprof => CornerOrder::Laserprof,
            OrderArg::Opencv => CornerOrder::Opencv,
        }
    }
}

/// `--channel`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum ChannelArg {
    /// Luma.
    Luma,
    /// Red.
    Red,
    /// Green.
    Green,
    /// Blue.
    Blue,
}

impl From<ChannelArg> for ColourChannel {
    fn from(c: ChannelArg) -> Self {
        match c {
            ChannelArg::Luma => ColourChannel::Luma,
            ChannelArg::Red => ColourChannel::Red,
            ChannelArg::Green => ColourChannel::Green,
            ChannelArg::Blue => ColourChannel::Blue,
        }
    }
}

/// `--refine`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum RefineArg {
    /// Saddle point of a fitted quadratic surface.
    Saddle,
    /// Gradient orthogonality (OpenCV's cornerSubPix).
    Gradient,
}

impl From<RefineArg> for Refinement {
    fn from(r: RefineArg) -> Self {
        match r {
            RefineArg::Saddle => Refinement::Saddle,
            RefineArg::Gradient => Refinement::Gradient,
        }
    }
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let opts = CornerOptions {
        refinement: args.refine.into(),
        order: args.order.into(),
        ..CornerOptions::default()
    };
    let bar = laserprof_cli::progress_bar(args.images.len() as u64, "corners", false);
    let results = find_corners_batch(
        &args.images,
        args.board,
        args.channel.into(),
        &opts,
        &|| bar.inc(1),
    );
    bar.finish_and_clear();
    let mut size = None;
    let mut failed = 0;
    let images: Vec<ImageCorners> = results
        .into_iter()
        .map(|(path, r)| match r {
            Ok((c, wh)) => {
                size.get_or_insert(wh);
                ImageCorners {
                    image: path.display().to_string(),
                    corners: Some(c.iter().map(|p| [p.x, p.y]).collect()),
                    error: None,
                }
            }
            Err(e) => {
                failed += 1;
                eprintln!("{}: {e}", path.display());
                ImageCorners {
                    image: path.display().to_string(),
                    corners: None,
                    error: Some(e.to_string()),
                }
            }
        })
        .collect();
    let file = CornersFile {
        format: CORNERS_FORMAT.into(),
        version: 1,
        board: args.board.to_string(),
        image_size: size,
        images,
    };
    let mut out = laserprof_cli::Output::open(args.output.as_deref())?;
    serde_json::to_writer_pretty(&mut out, &file).context("writing corners")?;
    std::io::Write::write_all(&mut out, b"\n")?;
    out.finish().context("writing corners")?;
    eprintln!(
        "{} of {} images: {} board found",
        args.images.len() - failed,
        args.images.len(),
        args.board
    );
    Ok(ExitCode::from(if failed > 0 {
        laserprof_cli::EXIT_SOME_FAILED
    } else {
        laserprof_cli::EXIT_OK
    }))
}
