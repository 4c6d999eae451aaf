//! `laserprof-peak rings`: the ring laser's point on each of N rays of ring images.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use laserprof_cli::args::{f64_in, finite, usize_in};
use laserprof_cli::progress_bar;
use laserprof_peak::cli::{ChannelArgs, DetectorArgs};
use laserprof_peak::rings::table::write_ring_table;
use laserprof_peak::rings::{GATE_RANGE, MAX_HARMONICS, MAX_RAYS, RingOptions, STEP_RANGE};

use crate::detect::{Format, collect_paths, exit_code, finish_output, open_output, shown};

/// Find a ring laser along N rays from a centre in image files (PNG, JPEG, BMP, TIFF, EXR).
///
/// One record per (image, ray), in input and ray order whatever --jobs is. Ray k of N leaves the
/// centre at angle_deg = 360 k / N, counter-clockwise as seen (0 = +u, 90 = up): its point at
/// distance r is centre + r (cos a, -sin a), pixel (0,0) the centre of the top-left pixel. The
/// profile along each ray is sampled bilinearly every --step px; every peak the detector finds
/// is a candidate (gauss-fit: the local maxima that stand 5 noise SDs above their flanks, fitted
/// only where the ring's curve comes near), and the ring is the smooth closed curve most rays
/// agree on: each ray keeps the candidate within --gate px of it. Columns:
/// path,ray,angle_deg,status,u,v,radius_px,amplitude,width_used,message
/// with status ok, no_peak (nothing on the ray: hidden, or beyond the image), off_ring (peaks,
/// none on the ring's curve, or an isolated one amid rays without), no_ring (the image has no
/// ring) or error. Ray 0's message names the centre used. Exit 0 when every record is ok, 1
/// when some are not, 2 on usage or fatal errors.
#[derive(Debug, clap::Args)]
#[command(
    mut_arg("method", |a| a.default_value("gauss-fit")),
    after_help = "Examples:
  laserprof-peak rings frames/ -o rings.csv                  # 1080 rays, centre estimated
  laserprof-peak rings --centre 480,360 --rays 360 frame.png
  laserprof-peak rings --channel 'r-(g+b)/2' --background-pattern '{stem/_on/_off}.{ext}' lit/*_on.png"
)]
pub struct Args {
    /// Image files, directories (their image files, sorted by name), or `-` to read one path
    /// per line from stdin
    #[arg(required = true, value_name = "INPUT")]
    pub inputs: Vec<PathBuf>,

    /// Rays per image, at 360 k / N degrees
    #[arg(long, value_name = "N", default_value_t = 1080, value_parser = usize_in(1..=MAX_RAYS))]
    pub rays: usize,

    /// The rays' centre U,V in pixels (may lie outside the image) [default: estimated from
    /// each image: the centre of the ellipse through the ring found on a coarse pass]
    #[arg(long, value_name = "U,V", value_parser = parse_centre, allow_negative_numbers = true)]
    pub centre: Option<(f64, f64)>,

    /// Distance between samples along a ray, px
    #[arg(long, value_name = "PX", default_value_t = 1.0,
          value_parser = f64_in(STEP_RANGE))]
    pub step: f64,

    /// How far a peak may lie from the ring's curve (along the ray, px) and be kept
    #[arg(long, value_name = "PX", default_value_t = 2.0,
          value_parser = f64_in(GATE_RANGE))]
    pub gate: f64,

    /// The most harmonics of the ring's curve radius(angle) (fewer where the ring has wide gaps)
    #[arg(long, value_name = "K", default_value_t = 6, value_parser = usize_in(1..=MAX_HARMONICS))]
    pub harmonics: usize,

    #[command(flatten)]
    pub image: ChannelArgs,

    #[command(flatten)]
    pub detector: DetectorArgs,

    /// Output format
    #[arg(long, value_enum, default_value_t = Format::Csv)]
    pub format: Format,

    /// Worker threads (0: one per core)
    #[arg(long, short = 'j', default_value_t = 0, value_parser = laserprof_cli::args::jobs, allow_negative_numbers = true)]
    pub jobs: usize,

    /// Write the table here (atomically) instead of stdout
    #[arg(long, short = 'o', value_name = "FILE")]
    pub output: Option<PathBuf>,

    /// No progress bar
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

fn parse_centre(s: &str) -> Result<(f64, f64), String> {
    let bad =
        || format!("'{s}' is not a centre: expected U,V in pixels, like 480,360 or -20.5,300");
    let (u, v) = s.split_once(',').ok_or_else(bad)?;
    Ok((finite(u).map_err(|_| bad())?, finite(v).map_err(|_| bad())?))
}

/// Runs `rings`.
///
/// # Errors
/// Fatal errors only: unreadable stdin or directory, an unwritable output, a format other than
/// CSV or JSON lines.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let options = RingOptions {
        detector: args.detector.to_options(laserprof_peak::Selection::All),
        channel: args.image.channel(),
        background: args.image.background(),
        rays: args.rays,
        centre: args.centre,
        step: args.step,
        gate: args.gate,
        harmonics: args.harmonics,
    };
    let paths = collect_paths(&args.inputs)?;
    if paths.is_empty() {
        anyhow::bail!(
            "no input images: the directories hold no .png/.jpg/.bmp/.tif/.exr files and stdin gave no paths"
        );
    }
    let format = args.format.table_format();
    if format.is_binary() {
        anyhow::bail!("rings writes CSV or JSON lines (--format csv or jsonl), not {format:?}");
    }
    let out = open_output(args.output.as_deref(), false)?;
    let bar = progress_bar(paths.len() as u64, "rings", args.quiet);
    let (out, summary) = write_ring_table(&paths, &options, format, args.jobs, out, || bar.inc(1))
        .with_context(|| shown(args.output.as_deref()).to_string())?;
    bar.finish_and_clear();
    finish_output(out, args.output.as_deref())?;
    Ok(exit_code(summary))
}
