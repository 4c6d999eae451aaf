//! `laserprof-pipe bumps`: the measured points of the bump plot (dissertation Fig. 7.4-7.5) from a
//! set of processed bump scans, for `laserprof-pipe process --bumps`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use laserprof_cli::{EXIT_OK, Length, Output};
use laserprof_scan::bumps::{BumpRun, bump_table_csv};

/// Measured ovality of each processed bump scan, as the CSV `process --bumps` reads.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Example:\n  laserprof-pipe bumps bump0/=0in bump1/=0.25in bump2/=0.5in -o bumps.csv\n  \
    laserprof-pipe process --raw scan_raw.csv ... --bumps bumps.csv --out results/\n\n\
    Each RUN is a `laserprof-pipe process` output directory and the bump height the robot \
    stood on, `DIR=HEIGHT` (a bare height is inches). Output columns: \
    bump_in,measured_pct,uncertainty_pct,run: the mean uncorrected max-based ovality of the \
    run's rings of --source (what a profiler without pose correction perceives) and the RMS \
    of their Kline-McClintock uncertainties."
)]
pub struct Args {
    /// Processed bump scans, `DIR=HEIGHT` (e.g. `out_bump3=0.75in`).
    #[arg(required = true)]
    pub runs: Vec<String>,
    /// Which rings: `laser` or `tactile`.
    #[arg(long, default_value = "laser", value_parser = ["laser", "tactile"])]
    pub source: String,
    /// Output file (default stdout), written atomically.
    #[arg(short = 'o', long)]
    pub output: Option<PathBuf>,
    /// Output format.
    #[arg(long, default_value = "csv", value_parser = ["csv", "json"])]
    pub format: String,
}

/// The row of one `DIR=HEIGHT` run.
fn row_of(run: &str, source: laserprof_pipe::Source) -> anyhow::Result<BumpRun> {
    let Some((dir, height)) = run.rsplit_once('=') else {
        bail!("run '{run}': expected DIR=HEIGHT, e.g. out_bump3=0.75in");
    };
    let height: Length = height
        .parse()
        .map_err(|e| anyhow::anyhow!("run '{run}': bump height: {e}"))?;
    let table = Path::new(dir).join("rings.csv");
    let text = std::fs::read_to_string(&table)
        .with_context(|| format!("run '{run}': reading the ring table {}", table.display()))?;
    Ok(BumpRun::from_ring_table(
        &text,
        &table,
        source,
        height.to_inches(),
        dir.to_string(),
    )?)
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let source = crate::source_of(&args.source);
    let rows: Vec<BumpRun> = args
        .runs
        .iter()
        .map(|r| row_of(r, source))
        .collect::<anyhow::Result<_>>()?;
    let mut out = Output::open(args.output.as_deref()).context("opening the output")?;
    if args.format == "json" {
        writeln!(out, "{}", serde_json::to_string_pretty(&rows)?)?;
    } else {
        out.write_all(&bump_table_csv(&rows)?)?;
    }
    out.finish().context("writing the bump table")?;
    Ok(ExitCode::from(EXIT_OK))
}
