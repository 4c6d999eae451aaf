//! `laserprof-peak`: find the laser line in images, or the peaks of a 1-D series.
//!
//! A thin tool: arguments are parsed here, every computation is in the `laserprof-peak` library.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod detect;
mod merge;
mod rings;
mod series;

/// Find the laser line in images with sub-pixel accuracy, in bulk, or the peaks of a series.
#[derive(Debug, Parser)]
#[command(
    name = "laserprof-peak",
    version,
    about = "Find the laser line in images with sub-pixel accuracy, in bulk, or the peaks of a series.",
    long_about = "laserprof-peak finds where the laser stripe crosses each image row, to a fraction of a pixel, for whole folders of bench or scan images: the same detectors the jig calibration and the scan processing use, with one record per image row (ok, no_peak, or an error naming the file).",
    after_help = "Examples:\n  laserprof-peak detect scan/ -o peaks.csv\n  laserprof-peak detect --method gauss-fit --threshold 40 --all-rows --band 1 --format jsonl image.png\n  laserprof-peak detect --shard 3/8 scan/ -o part3.shard   # one of 8 machines\n  laserprof-peak merge part*.shard -o peaks.csv\n  laserprof-peak rings --rays 1080 frames/ -o rings.csv\n  laserprof-peak series raster.csv --column red --width 7 --threshold 50\n\nExit status: 0 every record ok, 1 some records failed (written as error records), 2 usage or\nfatal error."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    // No doc comments here: a variant's would replace its `Args` struct's, whose long
    // description (columns, statuses, exit codes) `--help` shows.
    Detect(detect::Args),
    Merge(merge::Args),
    Rings(rings::Args),
    Series(series::Args),
}

fn main() -> ExitCode {
    laserprof_cli::run_main(run)
}

fn run() -> anyhow::Result<ExitCode> {
    match Cli::parse().command {
        Command::Detect(args) => detect::run(&args),
        Command::Merge(args) => merge::run(&args),
        Command::Rings(args) => rings::run(&args),
        Command::Series(args) => series::run(&args),
    }
}
