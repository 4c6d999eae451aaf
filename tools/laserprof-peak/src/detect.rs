//! `laserprof-peak detect`: the laser's position along rows of image files.

use std::io::{self, BufRead};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use laserprof_cli::shard::Shard;
use laserprof_cli::{EXIT_OK, EXIT_SOME_FAILED, Output, progress_bar};
use laserprof_peak::cli::PeakArgs;
use laserprof_peak::list_image_folder;
use laserprof_peak::table::{ShardPart, TableFormat, TableSummary, write_detect_table};

/// Output table format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// CSV with a header row.
    Csv,
    /// One JSON object per line.
    Jsonl,
    /// An Apache Parquet file (the CSV's columns; needs -o FILE).
    #[cfg(feature = "parquet")]
    Parquet,
}

impl Format {
    /// The library's table format.
    pub fn table_format(self) -> TableFormat {
        match self {
            Format::Csv => TableFormat::Csv,
            Format::Jsonl => TableFormat::Jsonl,
            #[cfg(feature = "parquet")]
            Format::Parquet => TableFormat::Parquet,
        }
    }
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

    /// Detect only shard K of N (0 <= K < N) of the expanded, ordered input list, writing a
    /// shard file for `merge`; `auto` takes K and N from a Slurm job array, `auto/N` K from a
    /// Kubernetes Indexed Job (JOB_COMPLETION_INDEX)
    #[arg(long, value_name = "K/N|auto|auto/N")]
    pub shard: Option<Shard>,
}

/// Expands the inputs into the list of image paths, in order.
///
/// # Errors
/// When stdin or a directory cannot be read.
pub fn collect_paths(inputs: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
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
    let format = args.format.table_format();
    let shard = args.shard.map(|shard| ShardPart {
        index: shard.index(),
        count: shard.count(),
        inputs: shard.slice(paths.len()),
    });
    let images = shard.as_ref().map_or(paths.len(), |s| s.inputs.len());
    let binary = format.is_binary() && shard.is_none();
    let out = open_output(args.output.as_deref(), binary)?;
    let bar = progress_bar(images as u64, "detect", args.quiet);
    let (out, summary) = write_detect_table(
        &paths,
        &options,
        format,
        args.jobs,
        shard.as_ref(),
        out,
        || bar.inc(1),
    )
    .with_context(|| shown(args.output.as_deref()).to_string())?;
    bar.finish_and_clear();
    finish_output(out, args.output.as_deref())?;
    Ok(exit_code(summary))
}

/// Opens `-o FILE` (atomic) or stdout; a binary table (Parquet) is never sent to stdout.
///
/// # Errors
/// When the file cannot be created, or stdout is asked for a binary table.
pub fn open_output(path: Option<&Path>, binary: bool) -> anyhow::Result<Output> {
    let to_stdout = path.is_none_or(|p| p == Path::new("-"));
    if to_stdout && binary {
        anyhow::bail!("--format parquet writes a binary file: give it with -o FILE");
    }
    Output::open(path).with_context(|| format!("opening {}", shown(path)))
}

/// Commits the output file (or flushes stdout).
///
/// # Errors
/// When flushing or renaming fails.
pub fn finish_output(out: Output, path: Option<&Path>) -> anyhow::Result<()> {
    out.finish()
        .with_context(|| format!("writing {}", shown(path)))
}

/// The output's name for messages (`-` for stdout).
pub fn shown(path: Option<&Path>) -> std::path::Display<'_> {
    path.unwrap_or(Path::new("-")).display()
}

/// 0 when every record is ok, 1 when some are not.
pub fn exit_code(summary: TableSummary) -> ExitCode {
    ExitCode::from(if summary.not_ok == 0 {
        EXIT_OK
    } else {
        EXIT_SOME_FAILED
    })
}
