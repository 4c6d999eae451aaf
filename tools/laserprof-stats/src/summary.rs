//! `laserprof-stats summary`: n, mean, SD and confidence intervals of the mean of a column.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use laserprof_stats::{CsvTable, Interval, Summary};
use serde::Serialize;

use crate::common::{Format, emit, num, to_json};

/// Summarise one numeric column: n, mean, SD, and the mean's confidence interval by z
/// (the dissertation's 1.96 sigma/sqrt(n) at 95 %) and by Student t.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Example:\n  laserprof-stats summary tactile_repeats.csv --col radius_in --confidence 0.95"
)]
pub struct Args {
    /// CSV file with a header row.
    pub file: PathBuf,
    /// The column to summarise.
    #[arg(long, value_name = "C")]
    pub col: String,
    /// Confidence level of the intervals.
    #[arg(long, default_value_t = 0.95, value_parser = laserprof_cli::args::open_unit, allow_negative_numbers = true)]
    pub confidence: f64,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
    /// Write to this file (atomically) instead of stdout.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

#[derive(Serialize)]
struct Report<'a> {
    format: &'static str,
    version: u32,
    column: &'a str,
    #[serde(flatten)]
    summary: &'a Summary,
    confidence: f64,
    ci_z: Interval,
    ci_t: Interval,
}

pub fn run(args: &Args) -> Result<ExitCode> {
    let data = CsvTable::read(&args.file)?;
    let values = data.column(&args.col)?;
    let summary = Summary::of(&values)
        .with_context(|| format!("{}, column '{}'", args.file.display(), args.col))?;
    let ci_z = summary.mean_ci_z(args.confidence)?;
    let ci_t = summary.mean_ci_t(args.confidence)?;
    let text = match args.format {
        Format::Json => to_json(&Report {
            format: "laserprof-stats/summary",
            version: 1,
            column: &args.col,
            summary: &summary,
            confidence: args.confidence,
            ci_z,
            ci_t,
        })?,
        Format::Text => {
            let mut s = String::new();
            let pct = 100.0 * args.confidence;
            let _ = writeln!(s, "{} in {}", args.col, args.file.display());
            let _ = writeln!(s, "{:<28} {}", "n", summary.n);
            let _ = writeln!(s, "{:<28} {}", "mean", num(summary.mean, 8));
            let _ = writeln!(s, "{:<28} {}", "SD (n - 1)", num(summary.sd, 6));
            let _ = writeln!(s, "{:<28} {}", "SE of the mean", num(summary.se_mean, 6));
            let _ = writeln!(
                s,
                "{:<28} {} .. {}",
                "min .. max",
                num(summary.min, 8),
                num(summary.max, 8)
            );
            for (label, ci) in [("z", ci_z), ("t", ci_t)] {
                let _ = writeln!(
                    s,
                    "{:<28} {} .. {}  (+/- {}, {label} = {})",
                    format!("{pct}% CI of the mean ({label})"),
                    num(ci.low, 8),
                    num(ci.high, 8),
                    num(ci.half_width, 5),
                    num(ci.critical, 6)
                );
            }
            s
        }
    };
    emit(args.output.as_deref(), &text)
}
