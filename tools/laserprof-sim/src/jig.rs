//! `laserprof-sim jig`: a jig image set for one or two heads from a known camera-laser geometry.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use laserprof_cli::{Length, OutputSet, progress_bar};
use laserprof_sim::encode::{ImageFormat, encode_raster};
use laserprof_sim::jig::{JigHead, JigSet, seed_like_heads};
use laserprof_sim::stripes::{Reflection, StripeStyle};

/// A jig image set for one or two heads from a known camera-laser geometry.
///
/// Writes, per head, `DIR/<head>/<head>_NN.<ext>` (the block at each distance), `distances.csv`
/// (`image,distance_in`: the caliper readings), `truth.csv` (true distance, reading, exact
/// column on the centre row, what was done to the image) and `geometry.json` (the ground-truth
/// camera, its pose in the head frame, and the laser plane).
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Example (the shipped calib-data set):\n  laserprof-sim jig --out calib-data/jig --heads front,rear \
--start 4.5in --end 7.25in --step 0.125in --repeat 5.0in,6.0in,6.5in,7.0in \
--format jpg --jpeg-quality 92 --read-noise 1.2 --reflection rear:9 --corrupt front:14 --seed 2026"
)]
pub struct Args {
    /// Output directory (one sub-directory per head)
    #[arg(long)]
    pub out: PathBuf,
    /// Heads to simulate, from the built-in seed-like pair
    #[arg(long, value_delimiter = ',', default_value = "front,rear")]
    pub heads: Vec<String>,
    /// First block distance
    #[arg(long, default_value = "4.5in")]
    pub start: Length,
    /// Last block distance (included when the steps reach it)
    #[arg(long, default_value = "7.25in")]
    pub end: Length,
    /// Distance increment
    #[arg(long, default_value = "0.125in")]
    pub step: Length,
    /// Extra images (repeats) at these distances, each placed after the first image there
    #[arg(long, value_delimiter = ',')]
    pub repeat: Vec<Length>,
    /// Standard deviation of the caliper reading
    #[arg(long, default_value = "0.0003in")]
    pub caliper_sd: Length,
    /// Caliper resolution (readings are rounded to it)
    #[arg(long, default_value = "0.0001in")]
    pub caliper_resolution: Length,
    /// Image format: png, png16, jpg, bmp
    #[arg(long, default_value = "jpg")]
    pub format: String,
    /// JPEG quality 1..=100
    #[arg(long, default_value_t = 95, value_parser = clap::value_parser!(u8).range(1..=100))]
    pub jpeg_quality: u8,
    /// Beam standard deviation across the line (px)
    #[arg(long, default_value_t = 2.2, value_parser = laserprof_cli::args::positive, allow_negative_numbers = true)]
    pub sigma: f64,
    /// Beam peak (8-bit DN)
    #[arg(long, default_value_t = 180.0, value_parser = laserprof_cli::args::non_negative, allow_negative_numbers = true)]
    pub amplitude: f64,
    /// Ambient level (DN)
    #[arg(long, default_value_t = 12.0, value_parser = laserprof_cli::args::non_negative, allow_negative_numbers = true)]
    pub background: f64,
    /// Read noise standard deviation (DN)
    #[arg(long, default_value_t = 1.5, value_parser = laserprof_cli::args::non_negative, allow_negative_numbers = true)]
    pub read_noise: f64,
    /// Shot noise gain (DN per electron)
    #[arg(long, default_value_t = 0.25, value_parser = laserprof_cli::args::non_negative, allow_negative_numbers = true)]
    pub shot_gain: f64,
    /// Speckle contrast on the laser light
    #[arg(long, default_value_t = 0.04, value_parser = laserprof_cli::args::non_negative, allow_negative_numbers = true)]
    pub speckle: f64,
    /// Red light leaking into green and blue (fraction)
    #[arg(long, default_value_t = 0.12, value_parser = laserprof_cli::args::non_negative, allow_negative_numbers = true)]
    pub crosstalk: f64,
    /// Put a reflection (a weaker second line 60 px to the right over rows 300-470) in image
    /// HEAD:INDEX (repeatable)
    #[arg(long, value_name = "HEAD:INDEX")]
    pub reflection: Vec<String>,
    /// Write image HEAD:INDEX truncated, so that it cannot be decoded (repeatable)
    #[arg(long, value_name = "HEAD:INDEX")]
    pub corrupt: Vec<String>,
    /// Seed of every random stream
    #[arg(long, default_value_t = 2026)]
    pub seed: u64,
    /// No progress bar
    #[arg(long, short)]
    pub quiet: bool,
}

fn parse_head_index(s: &str) -> anyhow::Result<(String, usize)> {
    let (h, i) = s
        .split_once(':')
        .with_context(|| format!("'{s}' is not HEAD:INDEX, like rear:9"))?;
    let i = i
        .parse()
        .with_context(|| format!("'{s}': the index must be a whole number"))?;
    Ok((h.to_string(), i))
}

fn image_format(args: &Args) -> anyhow::Result<ImageFormat> {
    Ok(match args.format.as_str() {
        "png" => ImageFormat::Png8,
        "png16" => ImageFormat::Png16,
        "jpg" | "jpeg" => ImageFormat::Jpeg {
            quality: args.jpeg_quality,
        },
        "bmp" => ImageFormat::Bmp,
        other => anyhow::bail!("unknown format '{other}': expected png, png16, jpg or bmp"),
    })
}

/// The true distances: start, start + step, ... up to end (with a 1e-9 in allowance), with each
/// repeat placed right after the first image at its distance.
fn distances(args: &Args) -> anyhow::Result<Vec<f64>> {
    let (start, end, step) = (
        args.start.to_inches(),
        args.end.to_inches(),
        args.step.to_inches(),
    );
    anyhow::ensure!(step > 0.0, "--step must be positive");
    anyhow::ensure!(end >= start, "--end must not be below --start");
    let count = ((end - start) / step + 1e-9).floor() as usize + 1;
    let mut out = Vec::new();
    for i in 0..count {
        let d = start + step * i as f64;
        out.push(d);
        for r in &args.repeat {
            if (r.to_inches() - d).abs() < 1e-9 {
                out.push(d);
            }
        }
    }
    for r in &args.repeat {
        anyhow::ensure!(
            out.iter()
                .filter(|d| (**d - r.to_inches()).abs() < 1e-9)
                .count()
                > 1,
            "--repeat {r} is not one of the jig's distances"
        );
    }
    Ok(out)
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let format = image_format(args)?;
    let reflections: Vec<(String, usize)> = args
        .reflection
        .iter()
        .map(|s| parse_head_index(s))
        .collect::<anyhow::Result<_>>()?;
    let corrupt: Vec<(String, usize)> = args
        .corrupt
        .iter()
        .map(|s| parse_head_index(s))
        .collect::<anyhow::Result<_>>()?;
    let distances = distances(args)?;
    let all = seed_like_heads()?;
    let mut heads: Vec<JigHead> = Vec::new();
    for name in &args.heads {
        let head = all.iter().find(|h| &h.name == name).with_context(|| {
            format!("unknown head '{name}': the built-in heads are front, rear")
        })?;
        heads.push(head.clone());
    }
    let style = StripeStyle {
        sigma_px: args.sigma,
        amplitude: args.amplitude,
        background: args.background,
        read_noise: args.read_noise,
        shot_noise_gain: args.shot_gain,
        speckle_contrast: args.speckle,
        crosstalk_green: args.crosstalk,
        crosstalk_blue: args.crosstalk,
        reflection: Some(Reflection {
            offset_px: 60.0,
            relative_amplitude: 0.55,
            sigma_px: args.sigma * 1.6,
            rows: 300..470,
        }),
        ..StripeStyle::default()
    };
    // Every head's files are staged and committed together: a failure leaves no partial set.
    let mut files = OutputSet::new();
    for (k, head) in heads.into_iter().enumerate() {
        let dir = args.out.join(&head.name);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let set = JigSet {
            distances: distances.clone(),
            caliper_sd: args.caliper_sd.to_inches(),
            caliper_resolution: args.caliper_resolution.to_inches(),
            style: style.clone(),
            reflection_images: reflections
                .iter()
                .filter(|(h, _)| *h == head.name)
                .map(|(_, i)| *i)
                .collect(),
            seed: args.seed.wrapping_add(k as u64 * 1000),
            head,
        };
        write_head(&set, &dir, format, &corrupt, args.quiet, &mut files)?;
    }
    files.commit()?;
    Ok(ExitCode::SUCCESS)
}

fn write_head(
    set: &JigSet,
    dir: &Path,
    format: ImageFormat,
    corrupt: &[(String, usize)],
    quiet: bool,
    files: &mut OutputSet,
) -> anyhow::Result<()> {
    let name = &set.head.name;
    let recorded = set.recorded_distances();
    let centre_row = f64::from(set.head.camera.intrinsics.height / 2);
    let bar = progress_bar(set.distances.len() as u64, name, quiet);
    let mut table = String::from("image,distance_in\n");
    let mut truth = String::from(
        "image,true_distance_in,recorded_distance_in,column_at_centre_row,centre_row,note\n",
    );
    for (i, &reading) in recorded.iter().enumerate() {
        let image = set.render(i)?;
        let file = format!("{name}_{i:02}.{}", format.extension());
        let mut bytes = encode_raster(&image.raster, format)?;
        let mut note = String::new();
        if set.reflection_images.contains(&i) {
            note = "reflection".into();
        }
        if corrupt.iter().any(|(h, j)| h == name && *j == i) {
            // A transfer cut short inside the header: no decoder can read it. (A file cut after
            // its header decodes, as grey, in some decoders; that is a no-peak, not this case.)
            bytes.truncate(bytes.len().min(300));
            note = "corrupt (truncated)".into();
        }
        files
            .stage(&dir.join(&file), &bytes)
            .with_context(|| format!("writing {file}"))?;
        table.push_str(&format!("{file},{reading:.4}\n"));
        let column = set.head.column_at_row(image.true_distance, centre_row)?;
        truth.push_str(&format!(
            "{file},{:.6},{reading:.4},{column:.9},{centre_row},{note}\n",
            image.true_distance
        ));
        bar.inc(1);
    }
    bar.finish_and_clear();
    files.stage(&dir.join("distances.csv"), table.as_bytes())?;
    files.stage(&dir.join("truth.csv"), truth.as_bytes())?;
    let geometry = serde_json::json!({
        "format": "laserprof/sim-jig-geometry",
        "version": 1,
        "unit": "in",
        "frames": "head frame: origin P on the stepper axis, y along the axis, x the jig's sliding \
                   axis (radial), z = x cross y; laser plane z = 0; block face x = d, so every \
                   laser point on it is at radius d. Camera frame as OpenCV; pose maps head to \
                   camera, X_c = R X_h + t. Pixel (0,0) is the centre of the top-left pixel.",
        "head": set.head,
        "laser_plane_camera": set.head.laser_plane_camera(),
        "laser_plane_head": set.head.laser_plane_head(),
        "camera_centre_head": set.head.camera.pose.centre(),
        "caliper_sd_in": set.caliper_sd,
        "caliper_resolution_in": set.caliper_resolution,
        "seed": set.seed,
    });
    files.stage(
        &dir.join("geometry.json"),
        serde_json::to_string_pretty(&geometry)?.as_bytes(),
    )?;
    Ok(())
}
