//! `laserprof-jig compare`: drift of one head between two calibrations.

use std::path::PathBuf;
use std::process::ExitCode;

use laserprof_cli::Length;
use laserprof_jig::{JigModel, compare};

use crate::common::cli_unit;

/// Drift of one head between two calibrations: the largest difference between the two models'
/// distances over their common pixel range, where it is, and whether it is within a tolerance.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Example:\n  laserprof-jig compare old/front.json out/front.json --tolerance 0.002in\n\n\
Exit status: 0 within the tolerance (or none given), 1 beyond it, 2 fatal."
)]
pub struct Args {
    /// The earlier model file
    pub old: PathBuf,
    /// The later model file
    pub new: PathBuf,
    /// Largest drift allowed
    #[arg(long)]
    pub tolerance: Option<Length>,
    /// Output format: text or json
    #[arg(long, default_value = "text", value_parser = ["text", "json"])]
    pub format: String,
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let old = JigModel::from_json_file(&args.old)?;
    let new = JigModel::from_json_file(&args.new)?;
    if old.head != new.head {
        eprintln!(
            "warning: comparing head '{}' with head '{}'",
            old.head, new.head
        );
    }
    let tolerance = args.tolerance.map(|t| t.to_unit(cli_unit(old.unit)));
    let c = compare(&old, &new, tolerance)?;
    let u = c.unit;
    if args.format == "json" {
        println!("{}", serde_json::to_string_pretty(&c)?);
    } else {
        println!(
            "{} ({}) -> {} ({}): over pixels {:.2}..{:.2}, largest difference {:.6} {u} at pixel {:.2} (distance {:.4} {u}), RMS {:.6} {u}{}",
            args.old.display(),
            old.model.label(),
            args.new.display(),
            new.model.label(),
            c.pixel_min,
            c.pixel_max,
            c.max_abs_difference.value,
            c.max_abs_difference.pixel,
            c.max_abs_difference.distance,
            c.rms_difference,
            match (c.tolerance, c.within_tolerance) {
                (Some(t), Some(true)) => format!("; within the tolerance {t} {u}"),
                (Some(t), _) => format!("; BEYOND the tolerance {t} {u}"),
                _ => String::new(),
            }
        );
    }
    Ok(if c.within_tolerance == Some(false) {
        ExitCode::from(laserprof_cli::EXIT_SOME_FAILED)
    } else {
        ExitCode::SUCCESS
    })
}
