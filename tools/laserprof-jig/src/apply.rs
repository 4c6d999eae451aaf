//! `laserprof-jig apply`: map pixels to distances through a model file.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use laserprof_cli::Output;
use laserprof_jig::JigModel;

/// Map pixels to distances through a model file.
///
/// Pixels come from `--pixel` or from a CSV file with a `pixel` column (or the `location` column
/// of `laserprof-peak detect`). One output record per input, in input order: `pixel, distance,
/// u (standard uncertainty), extrapolated` and an `error` for a row that has no pixel.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  laserprof-jig apply --model out/front.json --pixel 412.7 --pixel 530.1\n  \
laserprof-peak detect scans/ --method gauss-fit > peaks.csv && laserprof-jig apply --model out/front.json peaks.csv -o radii.csv\n\n\
Exit status: 0 every row mapped, 1 some rows had no pixel or could not be mapped, 2 fatal."
)]
pub struct Args {
    /// The model file
    #[arg(long)]
    pub model: PathBuf,
    /// A pixel to map (repeatable)
    #[arg(long, allow_negative_numbers = true, value_parser = laserprof_cli::args::finite)]
    pub pixel: Vec<f64>,
    /// CSV file with a `pixel` (or `location`) column
    #[arg(conflicts_with = "pixel", required_unless_present = "pixel")]
    pub file: Option<PathBuf>,
    /// Output format: csv or json
    #[arg(long, default_value = "csv", value_parser = ["csv", "json"])]
    pub format: String,
    /// Output file (default stdout)
    #[arg(short = 'o', long)]
    pub output: Option<PathBuf>,
}

/// One input pixel: its value or why there is none.
fn read_pixels(path: &PathBuf) -> anyhow::Result<Vec<Result<f64, String>>> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .flexible(true)
        .from_path(path)
        .with_context(|| format!("reading {}", path.display()))?;
    let header = reader.headers()?.clone();
    let col = header
        .iter()
        .position(|h| h == "pixel")
        .or_else(|| header.iter().position(|h| h == "location"))
        .with_context(|| {
            format!(
                "{}: no 'pixel' or 'location' column (header: {})",
                path.display(),
                header.iter().collect::<Vec<_>>().join(",")
            )
        })?;
    let mut out = Vec::new();
    for record in reader.records() {
        let record = record.with_context(|| format!("reading {}", path.display()))?;
        let line = record.position().map_or(0, |p| p.line());
        let cell = record.get(col).unwrap_or("");
        out.push(match cell.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(format!("{}:{line}: no pixel ('{cell}')", path.display())),
        });
    }
    Ok(out)
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let model = JigModel::from_json_file(&args.model)?;
    let pixels: Vec<Result<f64, String>> = match &args.file {
        Some(f) => read_pixels(f)?,
        None => args.pixel.iter().map(|&p| Ok(p)).collect(),
    };
    if pixels.is_empty() {
        bail!("no pixels to map");
    }
    let mut failed = false;
    let mut out = Output::open(args.output.as_deref())?;
    let mut json_rows = Vec::new();
    if args.format == "csv" {
        writeln!(
            out,
            "pixel,distance_{},u_{},extrapolated,error",
            model.unit, model.unit
        )?;
    }
    for p in &pixels {
        let est = p
            .clone()
            .and_then(|v| model.distance_at(v).map_err(|e| e.to_string()));
        match (&est, args.format.as_str()) {
            (Ok(e), "csv") => writeln!(
                out,
                "{},{},{},{},",
                e.pixel, e.distance, e.u, e.extrapolated
            )?,
            (Err(msg), "csv") => {
                let pixel = p.as_ref().map_or(String::new(), |v| v.to_string());
                writeln!(out, "{pixel},,,,\"{}\"", msg.replace('"', "'"))?;
            }
            (Ok(e), _) => json_rows.push(serde_json::to_value(e)?),
            (Err(msg), _) => {
                json_rows.push(serde_json::json!({ "pixel": p.as_ref().ok(), "error": msg }))
            }
        }
        failed |= est.is_err();
    }
    if args.format == "json" {
        let doc = serde_json::json!({ "head": model.head, "unit": model.unit, "model": model.model.label(), "results": json_rows });
        writeln!(out, "{}", serde_json::to_string_pretty(&doc)?)?;
    }
    out.finish()?;
    Ok(if failed {
        ExitCode::from(laserprof_cli::EXIT_SOME_FAILED)
    } else {
        ExitCode::SUCCESS
    })
}
