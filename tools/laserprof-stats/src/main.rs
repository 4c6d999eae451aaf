//! `laserprof-stats`: regression tables to NIST accuracy, model selection, summaries and GUM
//! uncertainty propagation from the command line.
//!
//! A thin tool: arguments and files are handled here, every computation is in the
//! `laserprof-stats` library.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod common;
mod degree;
mod fit;
mod propagate;
mod summary;

/// Regression tables, model selection, summaries and uncertainty propagation.
#[derive(Debug, Parser)]
#[command(
    name = "laserprof-stats",
    version,
    about = "Regression tables, model selection, summaries and uncertainty propagation.",
    long_about = "laserprof-stats gives the statistics of certification from CSV files: polynomial fits with their regression tables and prediction intervals, the choice of a polynomial degree, summaries of a column, and GUM propagation of uncertainty through formulas (first, second order or Monte Carlo).",
    after_help = "Examples:\n  laserprof-stats fit jig.csv --x pixel --y distance_in --degree 3 --confidence 0.99\n  laserprof-stats degree jig.csv --x pixel --y distance_in --max-degree 6\n  laserprof-stats summary tactile.csv --col radius_in\n\nExit status: 0 success, 2 usage or fatal error."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    // A variant whose `Args` struct carries a long description has no doc comment here: a
    // variant's would replace the struct's, which `--help` shows.
    /// Least-squares fit (polynomial in one column, or linear in several) with the full table.
    Fit(fit::Args),
    /// Propagate uncertainties through expressions (GUM first/second order, Monte Carlo).
    Propagate(propagate::Args),
    Summary(summary::Args),
    /// Model-selection table across polynomial degrees: LOO (PRESS) RMSE, AIC, BIC.
    Degree(degree::Args),
}

fn main() -> ExitCode {
    laserprof_cli::run_main(run)
}

fn run() -> anyhow::Result<ExitCode> {
    match Cli::parse().command {
        Command::Fit(args) => fit::run(&args),
        Command::Propagate(args) => propagate::run(&args),
        Command::Summary(args) => summary::run(&args),
        Command::Degree(args) => degree::run(&args),
    }
}
