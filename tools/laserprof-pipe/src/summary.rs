//! `laserprof-pipe summary`: the merge step of a many-scan run: one table over the scans of a
//! scan list, from the output folders `process --scan-list` wrote.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use laserprof_cli::{EXIT_OK, EXIT_SOME_FAILED, Output};
use laserprof_scan::scan_list::{ScanList, scan_table_csv, summarise_scans};

/// One table over the scans of a scan list.
#[derive(Debug, clap::Args)]
#[command(after_help = "Example:\n  \
    laserprof-pipe process --scan-list scans.csv --index auto --raw '{scan}/scan_raw.csv' ... --out results/\n  \
    laserprof-pipe summary --scan-list scans.csv --out results/ -o scans_summary.csv\n\n\
    One row per listed scan, in list order: scan, out, status (ok, partial, failed), stops, \
    rings, rings_ok, mean_radius_in, min_diameter_in, max_diameter_in, mean_ovality_pct, \
    max_ovality_pct, max_ovality_at (stop and head), max_ovality_uncertainty_pct, \
    min_flow_area_in2, repaired, unrepaired, stops_without_pose, images_missing, \
    images_unreadable, reason. Figures are of the corrected rings of --source. Exit status 0 \
    when every scan is ok, 1 when some are partial or failed (each on stderr with its reason), \
    2 when a scan has no status.json (its task did not run or did not finish): every such \
    scan is named and no table is written.")]
pub struct Args {
    /// The scan list the scans were processed from.
    #[arg(long)]
    pub scan_list: PathBuf,
    /// The output root given to `process --out`.
    #[arg(long)]
    pub out: PathBuf,
    /// Which rings the figures are of: `laser` or `tactile`.
    #[arg(long, default_value = "laser", value_parser = ["laser", "tactile"])]
    pub source: String,
    /// The table (default stdout), written atomically.
    #[arg(short = 'o', long)]
    pub table: Option<PathBuf>,
    /// Table format.
    #[arg(long, default_value = "csv", value_parser = ["csv", "json"])]
    pub format: String,
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let list = ScanList::read(&args.scan_list)?;
    let rows = summarise_scans(&list, &args.out, crate::source_of(&args.source))?;
    let mut out = Output::open(args.table.as_deref()).context("opening the table")?;
    if args.format == "json" {
        writeln!(out, "{}", serde_json::to_string_pretty(&rows)?)?;
    } else {
        out.write_all(&scan_table_csv(&rows)?)?;
    }
    out.finish().context("writing the table over scans")?;
    let failing: Vec<_> = rows.iter().filter(|r| r.status != "ok").collect();
    for row in &failing {
        eprintln!("{} {}: {}", row.status, row.scan, row.reason);
    }
    eprintln!(
        "{} scans: {} ok, {} partial or failed",
        rows.len(),
        rows.len() - failing.len(),
        failing.len()
    );
    Ok(ExitCode::from(if failing.is_empty() {
        EXIT_OK
    } else {
        EXIT_SOME_FAILED
    }))
}
