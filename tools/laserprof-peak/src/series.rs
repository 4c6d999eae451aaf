//! `laserprof-peak series`: every peak of a 1-D series.

use std::io::{self, Read};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use laserprof_cli::{EXIT_OK, EXIT_SOME_FAILED, Output};
use laserprof_peak::cli::{DetectorArgs, SelectionArg};
use laserprof_peak::{Method, detect};

/// Every peak of a 1-D series: one number per line, or a column of a CSV (--column).
///
/// Output: index,location,amplitude,second_derivative — `location` a fractional 0-based
/// sample index, second derivatives per sample squared (dt = 1). NI Peak Detector semantics
/// by default. Exit 0 when a peak was found, 1 when none was, 2 on bad input (a line that is
/// not a finite number is named with its line and column).
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:
  laserprof-peak series raster.txt --width 7 --threshold 50
  laserprof-peak series scan.csv --column red --method gauss-fit
  printf '0\\n1\\n4\\n9\\n4\\n1\\n0\\n' | laserprof-peak series --width 3")]
pub struct Args {
    /// The series: a file, or `-` for stdin
    #[arg(default_value = "-", value_name = "FILE")]
    pub input: PathBuf,

    /// Read this column of a CSV with a header row (a header name, or a 1-based index)
    #[arg(long, value_name = "NAME|N")]
    pub column: Option<String>,

    /// The detector's flags.
    #[command(flatten)]
    pub detector: DetectorArgs,

    /// Which peak(s) to keep: all, max-amplitude, first, last
    #[arg(long = "select", default_value = "all", value_parser = clap::value_parser!(SelectionArg))]
    pub selection: SelectionArg,

    /// Write the table here (atomically) instead of stdout
    #[arg(long, short = 'o', value_name = "FILE")]
    pub output: Option<PathBuf>,
}

fn parse_number(text: &str, line: usize, column: usize, name: &str) -> anyhow::Result<f64> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => bail!("{name}: line {line}, column {column}: '{text}' is not a finite number"),
    }
}

/// One number per line; blank lines and lines starting with `#` are skipped.
fn parse_lines(text: &str, name: &str) -> anyhow::Result<Vec<f64>> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
        .map(|(n, l)| parse_number(l, n + 1, 1, name))
        .collect()
}

/// The column `column` (header name, else 1-based index) of a CSV with a header row.
fn parse_csv_column(text: &str, column: &str, name: &str) -> anyhow::Result<Vec<f64>> {
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    let headers = reader
        .headers()
        .with_context(|| format!("{name}: reading the CSV header"))?;
    let index = match headers.iter().position(|h| h.trim() == column) {
        Some(i) => i,
        None => match column.parse::<usize>() {
            Ok(n) if n >= 1 && n <= headers.len() => n - 1,
            _ => bail!(
                "{name}: no column '{column}': the header has {}",
                headers.iter().collect::<Vec<_>>().join(", ")
            ),
        },
    };
    let mut values = Vec::new();
    for record in reader.records() {
        let record = record.with_context(|| format!("{name}: reading the CSV"))?;
        let line = record.position().map_or(0, |p| p.line() as usize);
        let cell = record
            .get(index)
            .with_context(|| format!("{name}: line {line} has no column {}", index + 1))?;
        values.push(parse_number(cell, line, index + 1, name)?);
    }
    Ok(values)
}

/// Runs `series`.
///
/// # Errors
/// Unreadable input, a value that is not a finite number, an unwritable output.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let mut text = String::new();
    let name = if args.input == Path::new("-") {
        io::stdin()
            .read_to_string(&mut text)
            .context("reading stdin")?;
        "stdin".to_string()
    } else {
        text = std::fs::read_to_string(&args.input)
            .with_context(|| format!("reading {}", args.input.display()))?;
        args.input.display().to_string()
    };
    let samples = match &args.column {
        Some(column) => parse_csv_column(&text, column, &name)?,
        None => parse_lines(&text, &name)?,
    };
    let options = args.detector.to_options(args.selection.0);
    let found = detect(&samples, &options).with_context(|| name.clone())?;
    let mut w = csv::Writer::from_writer(Output::open(args.output.as_deref())?);
    w.write_record(["index", "location", "amplitude", "second_derivative"])?;
    for (i, p) in found.peaks.iter().enumerate() {
        w.write_record([
            i.to_string(),
            p.location.to_string(),
            p.amplitude.to_string(),
            p.second_derivative.to_string(),
        ])?;
    }
    w.into_inner().map_err(|e| e.into_error())?.finish()?;
    if let (Method::Ni, Some(used)) = (args.detector.method.0, found.width_used)
        && used != args.detector.width.max(3)
        && !found.peaks.is_empty()
    {
        eprintln!(
            "note: no peak at width {}; the fallback found them at width {used}",
            args.detector.width.max(3)
        );
    }
    Ok(ExitCode::from(if found.peaks.is_empty() {
        EXIT_SOME_FAILED
    } else {
        EXIT_OK
    }))
}
