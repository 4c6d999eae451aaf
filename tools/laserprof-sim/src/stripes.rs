//! `laserprof-sim stripes`: stripe images with a known centre per row, and truth.csv.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use crate::values::{Interval, Size, parse_rows};
use anyhow::{Context, bail};
use clap::ValueEnum;
use laserprof_cli::args::{finite, non_negative, positive};
use laserprof_cli::{AtomicFile, EXIT_OK, EXIT_SOME_FAILED, progress_bar, write_atomic};
use laserprof_sim::encode::{ImageFormat, encode_raster};
use laserprof_sim::stripes::{
    BackgroundTexture, BeamShape, Reflection, StripeSet, StripeStyle, par_render_set,
    write_truth_csv,
};

const EXAMPLE: &str = "\
Examples:
  # 2,000 noisy 1024x768 8-bit PNGs of a sigma-2 px stripe, and truth.csv (file,row,centre):
  laserprof-sim stripes --count 2000 --out stripes --width-px 2 --amplitude 200 --noise 3

  # Saturated, speckled 16-bit stripes with a reflection over the middle third of the rows:
  laserprof-sim stripes --count 50 --out sat --format png16 --amplitude 400 --speckle 0.2 \\
      --reflection 0.4 --reflection-offset-px -35

Centres are in pixels, pixel (0, 0) being the centre of the top-left pixel (u right, v down).
truth.csv lists every row whose centre lies inside the image. Each image's random line and noise
depend only on (--seed, image index): the output is the same for any --jobs.";

/// An image file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FormatArg {
    /// 8-bit RGB PNG.
    Png,
    /// 16-bit RGB PNG.
    Png16,
    /// 8-bit RGB JPEG (see --quality).
    Jpg,
    /// 8-bit RGB BMP.
    Bmp,
    /// OpenEXR, f32 RGB, values in DN of --full-scale, unquantised.
    Exr,
}

/// The laser line's cross-section.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BeamArg {
    /// Gaussian of --width-px, integrated exactly over each pixel.
    Gaussian,
    /// Flat top of half-width --top-hat-half-width-px blurred by a Gaussian of --width-px,
    /// box-filtered from 8 sub-samples per pixel (not the Gaussian detectors' model).
    TopHat,
}

/// Stripe images with a known centre per row, and truth.csv.
#[derive(Debug, clap::Args)]
#[command(after_help = EXAMPLE, allow_negative_numbers = true)]
pub struct Args {
    /// How many images to write.
    #[arg(long, value_name = "N", value_parser = laserprof_cli::args::usize_in(1..=1_000_000))]
    pub count: usize,
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Beam standard deviation across the line (px).
    #[arg(long, value_name = "S", default_value_t = 2.0, value_parser = positive, allow_negative_numbers = true)]
    pub width_px: f64,
    /// Peak of the beam profile (DN of --full-scale); above full scale the stripe saturates.
    #[arg(long, value_name = "A", default_value_t = 200.0, value_parser = non_negative, allow_negative_numbers = true)]
    pub amplitude: f64,
    /// Read noise, Gaussian standard deviation (DN).
    #[arg(long, value_name = "S", default_value_t = 2.0, value_parser = non_negative, allow_negative_numbers = true)]
    pub noise: f64,
    /// Shot noise gain, DN per photo-electron (variance = gain * signal); 0 = none.
    #[arg(long, value_name = "G", default_value_t = 0.0, value_parser = non_negative, allow_negative_numbers = true)]
    pub shot_gain: f64,
    /// Image file format.
    #[arg(long, value_enum, default_value_t = FormatArg::Png)]
    pub format: FormatArg,
    /// JPEG quality, 1 to 100.
    #[arg(long, value_name = "Q", default_value_t = 90, value_parser = clap::value_parser!(u8).range(1..=100))]
    pub quality: u8,
    /// Seed of the whole set.
    #[arg(long, value_name = "K", default_value_t = 0)]
    pub seed: u64,
    /// Image size.
    #[arg(long, value_name = "WxH", default_value = "1024x768")]
    pub size: Size,
    /// Range of the line's centre column at the middle row (px) [default: the middle half of the width].
    #[arg(long, value_name = "LO:HI", allow_hyphen_values = true)]
    pub x0_px: Option<Interval>,
    /// Range of the line's slope (px per row).
    #[arg(
        long,
        value_name = "LO:HI",
        default_value = "-0.05:0.05",
        allow_hyphen_values = true
    )]
    pub slope: Interval,
    /// Range of the line's curvature (px per row^2) about the middle row.
    #[arg(
        long,
        value_name = "LO:HI",
        default_value = "-5e-5:5e-5",
        allow_hyphen_values = true
    )]
    pub curvature: Interval,
    /// Ambient background level (DN).
    #[arg(long, value_name = "B", default_value_t = 10.0, value_parser = finite, allow_negative_numbers = true)]
    pub background: f64,
    /// Amplitude of a smooth background texture (DN); 0 = none.
    #[arg(long, value_name = "T", default_value_t = 0.0, value_parser = non_negative, allow_negative_numbers = true)]
    pub texture: f64,
    /// Typical wavelength of the background texture (px).
    #[arg(long, value_name = "PX", default_value_t = 300.0, value_parser = positive, allow_negative_numbers = true)]
    pub texture_wavelength_px: f64,
    /// Ambient light gradient across the image (DN per column, about the middle column).
    #[arg(long, value_name = "DN", default_value_t = 0.0, value_parser = finite, allow_negative_numbers = true)]
    pub background_slope: f64,
    /// Ambient light curvature across the image (DN per column^2, about the middle column).
    #[arg(long, value_name = "DN", default_value_t = 0.0, value_parser = finite, allow_negative_numbers = true)]
    pub background_curvature: f64,
    /// Beam cross-section.
    #[arg(long, value_enum, default_value_t = BeamArg::Gaussian)]
    pub beam: BeamArg,
    /// Half-width of the top-hat beam's flat top (px), with --beam top-hat.
    #[arg(long, value_name = "PX", default_value_t = 2.0, value_parser = non_negative, allow_negative_numbers = true)]
    pub top_hat_half_width_px: f64,
    /// Saturation level (DN): values clip here; PNG/BMP/JPEG map it to their maximum.
    #[arg(long, value_name = "DN", default_value_t = 255.0, value_parser = positive, allow_negative_numbers = true)]
    pub full_scale: f64,
    /// Speckle contrast (standard deviation of the multiplicative speckle, mean 1); 0 = none.
    #[arg(long, value_name = "C", default_value_t = 0.0, value_parser = non_negative, allow_negative_numbers = true)]
    pub speckle: f64,
    /// Amplitude of a reflection (secondary stripe) relative to the stripe; 0 = none.
    #[arg(long, value_name = "REL", default_value_t = 0.0, value_parser = non_negative, allow_negative_numbers = true)]
    pub reflection: f64,
    /// Offset of the reflection from the stripe (px, + to the right).
    #[arg(long, value_name = "PX", default_value_t = 40.0, value_parser = finite, allow_negative_numbers = true)]
    pub reflection_offset_px: f64,
    /// Rows FIRST:END (END excluded) holding the reflection [default: the middle third].
    #[arg(long, value_name = "FIRST:END", value_parser = parse_rows)]
    pub reflection_rows: Option<(usize, usize)>,
    /// Fraction of the red laser light seen by the green channel.
    #[arg(long, value_name = "F", default_value_t = 0.03, value_parser = non_negative, allow_negative_numbers = true)]
    pub crosstalk_green: f64,
    /// Fraction of the red laser light seen by the blue channel.
    #[arg(long, value_name = "F", default_value_t = 0.01, value_parser = non_negative, allow_negative_numbers = true)]
    pub crosstalk_blue: f64,
    /// Worker threads; 0 = one per core.
    #[arg(long, value_name = "N", default_value_t = 0, value_parser = laserprof_cli::args::jobs, allow_negative_numbers = true)]
    pub jobs: usize,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

impl Args {
    fn stripe_set(&self) -> StripeSet {
        let Size { width, height } = self.size;
        let x0 = self.x0_px.unwrap_or(Interval {
            lo: width as f64 * 0.25,
            hi: width as f64 * 0.75,
        });
        let reflection = (self.reflection > 0.0).then(|| {
            let (first, end) = self.reflection_rows.unwrap_or((height / 3, 2 * height / 3));
            Reflection {
                offset_px: self.reflection_offset_px,
                relative_amplitude: self.reflection,
                sigma_px: self.width_px,
                rows: first..end,
            }
        });
        let texture = (self.texture > 0.0).then_some(BackgroundTexture {
            amplitude: self.texture,
            wavelength_px: self.texture_wavelength_px,
        });
        StripeSet {
            width,
            height,
            x0_px: x0.lo..x0.hi,
            slope: self.slope.lo..self.slope.hi,
            curvature: self.curvature.lo..self.curvature.hi,
            style: StripeStyle {
                sigma_px: self.width_px,
                amplitude: self.amplitude,
                background: self.background,
                texture,
                background_slope: self.background_slope,
                background_curvature: self.background_curvature,
                beam: match self.beam {
                    BeamArg::Gaussian => BeamShape::Gaussian,
                    BeamArg::TopHat => BeamShape::TopHat {
                        half_width_px: self.top_hat_half_width_px,
                    },
                },
                full_scale: self.full_scale,
                shot_noise_gain: self.shot_gain,
                read_noise: self.noise,
                speckle_contrast: self.speckle,
                reflection,
                crosstalk_green: self.crosstalk_green,
                crosstalk_blue: self.crosstalk_blue,
            },
            seed: self.seed,
        }
    }

    fn image_format(&self) -> anyhow::Result<ImageFormat> {
        Ok(match self.format {
            FormatArg::Png => ImageFormat::Png8,
            FormatArg::Png16 => ImageFormat::Png16,
            FormatArg::Jpg => {
                if !(1..=100).contains(&self.quality) {
                    bail!("--quality {}: expected 1 to 100", self.quality);
                }
                ImageFormat::Jpeg {
                    quality: self.quality,
                }
            }
            FormatArg::Bmp => ImageFormat::Bmp,
            FormatArg::Exr => ImageFormat::Exr,
        })
    }
}

/// One image's outcome: its file name and truth rows, or what went wrong.
type ImageOutcome = Result<(String, Vec<(usize, f64)>), String>;

fn render_one(
    out: &Path,
    name: String,
    rendered: Result<laserprof_sim::stripes::RenderedStripe, laserprof_sim::SimError>,
    format: ImageFormat,
) -> ImageOutcome {
    let path = out.join(&name);
    let fail = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let rendered = rendered.map_err(|e| fail(&e))?;
    let bytes = encode_raster(&rendered.raster, format).map_err(|e| fail(&e))?;
    write_atomic(&path, &bytes).map_err(|e| fail(&e))?;
    Ok((name, rendered.truth().collect()))
}

/// Runs the subcommand.
///
/// # Errors
/// Invalid parameters, or an output directory that cannot be created, or truth.csv that cannot
/// be written. An image that fails to write is reported on stderr and gives exit code 1.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let set = args.stripe_set();
    set.validate().context("invalid stripe parameters")?;
    let format = args.image_format()?;
    fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create the output directory {}", args.out.display()))?;
    let digits = args.count.saturating_sub(1).to_string().len().max(5);
    let name = |index: usize| format!("stripe_{index:0digits$}.{}", format.extension());

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.jobs)
        .build()
        .context("cannot start the worker threads")?;
    let bar = progress_bar(args.count as u64, "stripes", args.quiet);
    let outcomes: Vec<ImageOutcome> = pool.install(|| {
        par_render_set(&set, 0..args.count, |index, rendered| {
            let outcome = render_one(&args.out, name(index), rendered, format);
            bar.inc(1);
            outcome
        })
    });
    bar.finish_and_clear();

    let mut failed = 0usize;
    for outcome in &outcomes {
        if let Err(message) = outcome {
            eprintln!("error: {message}");
            failed += 1;
        }
    }
    let truth_path = args.out.join("truth.csv");
    let mut truth = AtomicFile::create(&truth_path)
        .with_context(|| format!("cannot write {}", truth_path.display()))?;
    let rows = outcomes.iter().flatten().flat_map(|(file, rows)| {
        rows.iter()
            .map(move |&(row, centre)| (file.as_str(), row, centre))
    });
    write_truth_csv(&mut truth, rows)
        .with_context(|| format!("writing {}", truth_path.display()))?;
    truth
        .commit()
        .with_context(|| format!("writing {}", truth_path.display()))?;
    eprintln!(
        "wrote {} of {} images and {}",
        args.count - failed,
        args.count,
        truth_path.display()
    );
    Ok(ExitCode::from(if failed == 0 {
        EXIT_OK
    } else {
        EXIT_SOME_FAILED
    }))
}
