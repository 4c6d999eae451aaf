//! `laserprof-jig certify`: re-run the certification verdict of a model file for another tolerance.

use std::path::PathBuf;
use std::process::ExitCode;

use laserprof_cli::Length;
use laserprof_jig::{JigModel, certify};

use crate::common::{cli_unit, text_summary};

/// Re-run the certification verdict of a model file for another tolerance.
///
/// PASS when the prediction interval's half-width stays within the tolerance over the whole
/// valid range, no residual exceeds it, and no leave-one-out error exceeds it.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Example:\n  laserprof-jig certify --model out/front.json --tolerance 0.001in --confidence 0.99\n\n\
Exit status: 0 PASS, 1 FAIL, 2 fatal."
)]
pub struct Args {
    /// The model file
    #[arg(long)]
    pub model: PathBuf,
    /// Tolerance (e.g. 0.002in or 0.05mm; a bare number is inches)
    #[arg(long)]
    pub tolerance: Length,
    /// Confidence of the prediction interval
    #[arg(long, default_value_t = 0.95, value_parser = laserprof_cli::args::open_unit, allow_negative_numbers = true)]
    pub confidence: f64,
    /// Output format: text or json
    #[arg(long, default_value = "text", value_parser = ["text", "json"])]
    pub format: String,
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let model = JigModel::from_json_file(&args.model)?;
    let tolerance = args.tolerance.to_unit(cli_unit(model.unit));
    let verdict = certify(&model, tolerance, args.confidence)?;
    if args.format == "json" {
        println!(
            "{}",
            serde_json::to_string_pretty(
                &serde_json::json!({ "head": model.head, "model": model.model.label(), "certification": verdict })
            )?
        );
    } else {
        print!("{}", text_summary(&model, None, Some(&verdict)));
    }
    Ok(if verdict.pass {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(laserprof_cli::EXIT_SOME_FAILED)
    })
}
