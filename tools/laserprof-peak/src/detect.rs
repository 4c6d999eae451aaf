//! `laserprof-peak detect`: the laser's position along rows of image files.

use std::io::{self, BufRead, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use laserprof_cli::{EXIT_OK, EXIT_SOME_FAILED, Output, path_text, progress_bar};
use laserprof_peak::cli::PeakArgs;
use laserprof_peak::{RowRecord, RowStatus, Selection, detect_batch, list_image_folder};
use serde::Serialize;

/// Output table format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// CSV with a header row.
    Csv,
    /// One JSON object per line.
    Jsonl,
}

/// Find the laser along rows of image files (PNG, JPEG, BMP, TIFF 8/16-bit, OpenEXR).
///
/// One record per (image, row), in input order whatever --jobs is: `ok`, `no_peak`, or
/// `error` with a message naming the file. Columns:
/// path,row,status,peaks_found,location,amplitude,second_derivative,width_used,message,threshold
/// (with --select all, the peak columns hold `;`-separated lists; `threshold` is the one the
/// row was searched with, --threshold or the row's own from its noise). Locations are 0-based
/// fractional pixel columns (pixel 0 centred on 0). Exit 0 when every record is ok, 1 when
/// some are not, 2 on usage or fatal errors.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:
  laserprof-peak detect scan/*.png                       # centre row, red, NI width 5
  laserprof-peak detect --method gauss-fit --threshold 40 --jobs 2 -o peaks.csv scan/
  laserprof-peak detect --all-rows --band 1 --format jsonl image.png
  find scan -name '*.png' | laserprof-peak detect -")]
pub struct Args {
    /// Image files, directories (their image files, sorted by name; a dangling link or an
    /// unreadable file there is an error record), or `-` to read one path per line from stdin.
    /// A file name that is not UTF-8 is written with its odd bytes as `\xNN`
    #[arg(required = true, value_name = "INPUT")]
    pub inputs: Vec<PathBuf>,

    #[command(flatten)]
    pub peak: PeakArgs,

    /// Output format
    #[arg(long, value_enum, default_value_t = Format::Csv)]
    pub format: Format,

    /// Worker threads (0: one per core)
    #[arg(long, short = 'j', default_value_t = 0, value_parser = laserprof_cli::args::jobs, allow_negative_numbers = true)]
    pub jobs: usize,

    /// Write the table here (atomically) instead of stdout
    #[arg(long, short = 'o', value_name = "FILE")]
    pub output: Option<PathBuf>,

    /// No progress bar
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

/// Expands the inputs into the list of image paths, in order.
fn collect_paths(inputs: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut paths = Vec::new();
    for input in inputs {
        if input == Path::new("-") {
            for (n, line) in io::stdin().lock().lines().enumerate() {
                let line =
                    line.with_context(|| format!("reading paths from stdin, line {}", n + 1))?;
                let line = line.trim();
                if !line.is_empty() {
                    paths.push(PathBuf::from(line));
                }
            }
        } else if input.is_dir() {
            paths.extend(
                list_image_folder(input)
                    .with_context(|| format!("listing directory {}", input.display()))?,
            );
        } else {
            // Missing files are kept: they become error records.
            paths.push(input.clone());
        }
    }
    Ok(paths)
}

/// A peak column: one number, a `;`-separated list (--select all), or empty.
fn joined(record: &RowRecord, value: impl Fn(&laserprof_peak::Peak) -> f64) -> String {
    record
        .peaks
        .iter()
        .map(|p| value(p).to_string())
        .collect::<Vec<_>>()
        .join(";")
}

/// A peak field of a JSON line: a number (or null), or an array with --select all.
#[derive(Serialize)]
#[serde(untagged)]
enum JsonPeaks {
    One(Option<f64>),
    All(Vec<f64>),
}

#[derive(Serialize)]
struct JsonRecord<'a> {
    path: String,
    row: Option<usize>,
    status: &'a str,
    peaks_found: usize,
    location: JsonPeaks,
    amplitude: JsonPeaks,
    second_derivative: JsonPeaks,
    width_used: Option<usize>,
    message: &'a str,
    threshold: Option<f64>,
}

fn json_peaks(
    record: &RowRecord,
    all: bool,
    value: impl Fn(&laserprof_peak::Peak) -> f64,
) -> JsonPeaks {
    if all {
        JsonPeaks::All(record.peaks.iter().map(value).collect())
    } else {
        JsonPeaks::One(record.peaks.first().map(value))
    }
}

/// The column names, in order.
pub const COLUMNS: [&str; 10] = [
    "path",
    "row",
    "status",
    "peaks_found",
    "location",
    "amplitude",
    "second_derivative",
    "width_used",
    "message",
    "threshold",
];

enum Table {
    Csv(Box<csv::Writer<Output>>),
    Jsonl(Output),
}

impl Table {
    fn write(&mut self, record: &RowRecord, all: bool) -> anyhow::Result<()> {
        let opt = |v: Option<usize>| v.map(|v| v.to_string()).unwrap_or_default();
        match self {
            Table::Csv(w) => w.write_record([
                path_text(&record.path).into_owned(),
                opt(record.row),
                record.status.as_str().to_string(),
                record.peaks_found.to_string(),
                joined(record, |p| p.location),
                joined(record, |p| p.amplitude),
                joined(record, |p| p.second_derivative),
                opt(record.width_used),
                record.message.clone(),
                record.threshold.map(|t| t.to_string()).unwrap_or_default(),
            ])?,
            Table::Jsonl(w) => {
                let line = JsonRecord {
                    path: path_text(&record.path).into_owned(),
                    row: record.row,
                    status: record.status.as_str(),
                    peaks_found: record.peaks_found,
                    location: json_peaks(record, all, |p| p.location),
                    amplitude: json_peaks(record, all, |p| p.amplitude),
                    second_derivative: json_peaks(record, all, |p| p.second_derivative),
                    width_used: record.width_used,
                    message: &record.message,
                    threshold: record.threshold,
                };
                let mut bytes = serde_json::to_vec(&line)?;
                bytes.push(b'\n');
                w.write_all(&bytes)?;
            }
        }
        Ok(())
    }

    fn finish(self) -> anyhow::Result<()> {
        let out = match self {
            Table::Csv(w) => w.into_inner().map_err(|e| e.into_error())?,
            Table::Jsonl(w) => w,
        };
        out.finish()?;
        Ok(())
    }
}

/// Runs `detect`.
///
/// # Errors
/// Fatal errors only: unreadable stdin or directory, an unwritable output.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let options = args.peak.to_options();
    let paths = collect_paths(&args.inputs)?;
    if paths.is_empty() {
        anyhow::bail!(
            "no input images: the directories hold no .png/.jpg/.bmp/.tif/.exr files and stdin gave no paths"
        );
    }
    let shown = args.output.as_deref().unwrap_or(Path::new("-")).display();
    let out = Output::open(args.output.as_deref()).with_context(|| format!("opening {shown}"))?;
    let mut table = match args.format {
        Format::Csv => {
            let mut w = csv::Writer::from_writer(out);
            w.write_record(COLUMNS)?;
            Table::Csv(Box::new(w))
        }
        Format::Jsonl => Table::Jsonl(out),
    };
    let all = options.detector.selection == Selection::All;
    let bar = progress_bar(paths.len() as u64, "detect", args.quiet);
    let mut all_ok = true;
    detect_batch(
        &paths,
        &options,
        args.jobs,
        |_, records| -> anyhow::Result<()> {
            for record in &records {
                all_ok &= record.status == RowStatus::Ok;
                table.write(record, all)?;
            }
            bar.inc(1);
            Ok(())
        },
    )?;
    bar.finish_and_clear();
    table.finish().with_context(|| format!("writing {shown}"))?;
    Ok(ExitCode::from(if all_ok {
        EXIT_OK
    } else {
        EXIT_SOME_FAILED
    }))
}
