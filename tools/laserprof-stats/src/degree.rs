//! `laserprof-stats degree`: the model-selection table across polynomial degrees.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use laserprof_stats::{CsvTable, DegreeSelection, select_degree_par};
use serde::Serialize;

use crate::common::{Format, emit, num, to_json};

/// Fit every degree up to --max-degree and tabulate LOO (PRESS) RMSE, AIC and BIC.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Example:\n  laserprof-stats degree jig.csv --x pixel --y distance_in --max-degree 6"
)]
pub struct Args {
    /// CSV file with a header row.
    pub data: PathBuf,
    /// Regressor column.
    #[arg(long, value_name = "COL")]
    pub x: String,
    /// Response column.
    #[arg(long, value_name = "COL")]
    pub y: String,
    /// Highest degree to try.
    #[arg(long, value_name = "N", value_parser = laserprof_cli::args::usize_in(0..=20))]
    pub max_degree: usize,
    /// Fit without the constant term.
    #[arg(long)]
    pub no_intercept: bool,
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
    #[serde(flatten)]
    selection: &'a DegreeSelection,
}

pub fn run(args: &Args) -> Result<ExitCode> {
    let data = CsvTable::read(&args.data)?;
    let x = data.column(&args.x)?;
    let y = data.column(&args.y)?;
    let sel = select_degree_par(&x, &y, args.max_degree, !args.no_intercept)?;
    let text = match args.format {
        Format::Json => to_json(&Report {
            format: "laserprof-stats/degree",
            version: 1,
            selection: &sel,
        })?,
        Format::Text => {
            let mut s = String::new();
            let _ = writeln!(
                s,
                "{:>6} {:>6} {:>12} {:>12} {:>12} {:>12} {:>12} {:>12}",
                "degree", "terms", "residual SD", "R^2", "adj R^2", "LOO RMSE", "AIC", "BIC"
            );
            for r in &sel.rows {
                if let Some(e) = &r.error {
                    let _ = writeln!(s, "{:>6} {:>6}  not fitted: {e}", r.degree, r.parameters);
                    continue;
                }
                let _ = writeln!(
                    s,
                    "{:>6} {:>6} {:>12} {:>12} {:>12} {:>12} {:>12} {:>12}",
                    r.degree,
                    r.parameters,
                    num(r.residual_sd, 5),
                    num(r.r_squared, 8),
                    num(r.adj_r_squared, 8),
                    num(r.loo_rmse, 5),
                    num(r.aic, 7),
                    num(r.bic, 7)
                );
            }
            let show = |d: Option<usize>| d.map_or("none".to_string(), |d| d.to_string());
            let _ = writeln!(
                s,
                "\nbest degree by LOO RMSE: {}, by AIC: {}, by BIC: {}",
                show(sel.best_loo),
                show(sel.best_aic),
                show(sel.best_bic)
            );
            s
        }
    };
    emit(args.output.as_deref(), &text)
}
