//! `laserprof-pipe ring`: centroid, diameters and ovality of one ring.

use std::path::PathBuf;
use std::process::ExitCode;

use laserprof_pipe::{CentroidMethod, CentroidOffset, SectionGeometry, ValidRing, read_ring_csv};
use serde::Serialize;

/// Centroid, diameters and ovality of one ring.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Example:\n  laserprof-pipe ring rear.csv --format json\n\n\
A ring file is CSV `angle_deg,radius`: the angle counter-clockwise from the robot's right toward \
its top seen from behind, the radius from the head's point of measurement (an empty radius or 0 \
is no measurement; a negative radius is an error). The centroid is relative to the head; lengths are in the file's unit."
)]
pub struct Args {
    /// The ring file.
    pub ring: PathBuf,
    /// How the centroid is integrated: `polar` (Green's theorem in the head's angle, exact for
    /// evenly spaced angles) or `polygon` (the dissertation's Eq. 4.1-4.2).
    #[arg(long, default_value = "polar", value_parser = parse_method)]
    pub centroid: CentroidMethod,
    /// Directions over half a turn for the diameters.
    #[arg(long, default_value_t = laserprof_pipe::ovality::DEFAULT_DIAMETER_DIRECTIONS, value_parser = laserprof_cli::args::usize_in(1..=100_000))]
    pub directions: usize,
    /// Output format.
    #[arg(long, default_value = "text", value_parser = ["text", "json"])]
    pub format: String,
    /// Write to this file instead of stdout.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

/// Parses a centroid method name.
pub fn parse_method(s: &str) -> Result<CentroidMethod, String> {
    match s {
        "polar" => Ok(CentroidMethod::Polar),
        "polygon" => Ok(CentroidMethod::Polygon),
        _ => Err(format!("'{s}': expected polar or polygon")),
    }
}

/// Reads and parses a ring file.
pub fn read_ring(path: &std::path::Path) -> anyhow::Result<Vec<laserprof_pipe::RadialSample>> {
    Ok(read_ring_csv(path)?)
}

#[derive(Serialize)]
struct Report {
    samples: usize,
    skipped: usize,
    centroid_z: f64,
    centroid_y: f64,
    head_offset: CentroidOffset,
    flow_area: f64,
    d_max: f64,
    d_min: f64,
    d_mean: f64,
    d_max_direction_deg: f64,
    ovality_max_based_pct: f64,
    ovality_min_based_pct: f64,
    ellipse_fit: Option<laserprof_pipe::fit::EllipseFit>,
    circle_fit: Option<laserprof_pipe::fit::CircleFit>,
    fit_errors: Vec<String>,
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let samples = read_ring(&args.ring)?;
    let what = args.ring.display().to_string();
    let ring = ValidRing::new(&what, &samples)?;
    let g = SectionGeometry::of_ring(&what, &ring, args.centroid, args.directions)?;
    let points = ring.points();
    let mut fit_errors = Vec::new();
    let ellipse_fit = laserprof_pipe::fit::fit_ellipse_halir_flusser(&what, &points)
        .map_err(|e| fit_errors.push(format!("ellipse: {e}")))
        .ok();
    let circle_fit = laserprof_pipe::fit::fit_circle_taubin(&what, &points)
        .map_err(|e| fit_errors.push(format!("circle: {e}")))
        .ok();
    let r = Report {
        samples: samples.len(),
        skipped: ring.skipped.len(),
        centroid_z: g.centroid.z,
        centroid_y: g.centroid.y,
        head_offset: CentroidOffset::of_head(&g.centroid),
        flow_area: g.centroid.area,
        d_max: g.diameters.max,
        d_min: g.diameters.min,
        d_mean: g.diameters.mean,
        d_max_direction_deg: g.diameters.max_direction_rad.to_degrees(),
        ovality_max_based_pct: g.ovality.max_based_pct,
        ovality_min_based_pct: g.ovality.min_based_pct,
        ellipse_fit,
        circle_fit,
        fit_errors,
    };
    let text = if args.format == "json" {
        serde_json::to_string_pretty(&r)? + "\n"
    } else {
        format!(
            "samples            {} ({} without a measurement)\n\
             centroid (z, y)    {:.6}, {:.6}  (relative to the head)\n\
             flow area          {:.6}\n\
             diameters          max {:.6} at {:.1} deg, min {:.6}, mean {:.6}\n\
             ASTM F1216 ovality {:.4} % (max-based), {:.4} % (min-based)\n\
             ellipse fit        {}\n\
             circle fit         {}\n",
            r.samples,
            r.skipped,
            r.centroid_z,
            r.centroid_y,
            r.flow_area,
            r.d_max,
            r.d_max_direction_deg,
            r.d_min,
            r.d_mean,
            r.ovality_max_based_pct,
            r.ovality_min_based_pct,
            r.ellipse_fit.map_or("failed".to_string(), |e| format!(
                "centre ({:.6}, {:.6}), semi-axes {:.6} x {:.6} at {:.1} deg, area {:.6}",
                e.centre.z,
                e.centre.y,
                e.major_semi_axis,
                e.minor_semi_axis,
                e.major_axis_rad.to_degrees(),
                e.area
            )),
            r.circle_fit.map_or("failed".to_string(), |c| format!(
                "centre ({:.6}, {:.6}), radius {:.6}, rms residual {:.2e}",
                c.centre.z, c.centre.y, c.radius, c.rms_residual
            )),
        )
    };
    write_output(args.output.as_deref(), &text)?;
    Ok(ExitCode::SUCCESS)
}

/// Writes `text` to `path` atomically, or to stdout.
pub fn write_output(path: Option<&std::path::Path>, text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut out = laserprof_cli::Output::open(path)?;
    out.write_all(text.as_bytes())?;
    out.finish()?;
    Ok(())
}
