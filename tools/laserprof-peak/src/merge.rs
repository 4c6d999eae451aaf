//! `laserprof-peak merge`: the shard files of a `detect --shard` run, put back together.

use std::path::PathBuf;
use std::process::ExitCode;

use laserprof_peak::table::{merge_shards, shard_table_format};

use anyhow::Context;

use crate::detect::{exit_code, finish_output, open_output, shown};

/// Merge the shard files of one `detect --shard K/N` run into the table the unsharded run
/// writes, byte for byte (CSV, JSON lines, Parquet).
///
/// The files may be given in any order. They must be every shard 0..N of one run exactly
/// once, with the same detection flags, format and input list, and none cut short or altered;
/// otherwise the error names the file (or the missing shards), nothing is written, and the exit
/// status is 2. Exit 0 when every merged record is ok, 1 when some are not (as `detect`).
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:
  laserprof-peak detect --shard 0/2 scan/ -o part0.shard
  laserprof-peak detect --shard 1/2 scan/ -o part1.shard
  laserprof-peak merge part*.shard -o peaks.csv")]
pub struct Args {
    /// The shard files (written by `detect --shard`)
    #[arg(required = true, value_name = "SHARD")]
    pub shards: Vec<PathBuf>,

    /// Write the merged table here (atomically); `-` for stdout
    #[arg(long, short = 'o', value_name = "FILE", required = true)]
    pub output: PathBuf,
}

/// Runs `merge`.
///
/// # Errors
/// A shard file that cannot be read, is not a shard, is truncated, altered or of another run;
/// missing or duplicated shards; an unwritable output.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let binary = shard_table_format(&args.shards[0])?.is_binary();
    let out = open_output(Some(&args.output), binary)?;
    let (out, summary) = merge_shards(&args.shards, out)
        .with_context(|| format!("merging into {}", shown(Some(&args.output))))?;
    finish_output(out, Some(&args.output))?;
    Ok(exit_code(summary))
}
