//! `laserprof-capture`: list cameras, grab averaged frames, run a guided jig session.
//!
//! A thin tool: arguments are parsed and the operator is asked here; capture, averaging, the
//! laser check and the session files are in the `laserprof-capture` library.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod grab;
mod jig;

/// List cameras, grab averaged frames, run a guided jig session.
#[derive(Debug, Parser)]
#[command(
    name = "laserprof-capture",
    version,
    about = "List cameras, grab averaged frames, run a guided jig session.",
    long_about = "laserprof-capture takes the images of a bench calibration: one frame, or the mean of several, per jig position, checked on the spot (is the laser on the calibration row? is it clipped?) and saved as 16-bit PNG with its metadata, with the distances table laserprof-jig calibrate reads.\n\nSources: sim[:key=value,...] (a simulated camera of a known head), replay:DIR (the images of a folder, in name order), v4l:/dev/videoN[,key=value...] (feature v4l), kamera[:N] (feature kamera).",
    after_help = "Examples:\n  laserprof-capture list\n  laserprof-capture grab --source sim:distance=6 --frames 8 -o frame.png\n  laserprof-capture jig --source sim --head front --plan plan.csv --frames 8 --out session/ --yes\n  laserprof-jig calibrate --images session --distances session/distances.csv --head front --model auto --method gauss-fit --tolerance 0.002in\n\nExit status: 0 success, 1 no camera found (list) or positions skipped or left (jig), 2 usage or fatal error."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    // A variant whose `Args` struct carries a long description has no doc comment here: a
    // variant's would replace the struct's, which `--help` shows.
    /// The cameras of the built backends and their formats.
    List,
    /// One frame, or the mean of N frames, as a 16-bit PNG with a JSON sidecar.
    Grab(grab::Args),
    Jig(jig::Args),
}

fn main() -> ExitCode {
    laserprof_cli::run_main(run)
}

fn run() -> anyhow::Result<ExitCode> {
    match Cli::parse().command {
        Command::List => list(),
        Command::Grab(args) => grab::run(&args),
        Command::Jig(args) => jig::run(&args),
    }
}

/// Prints the cameras, one per line: the `--source` that opens it, its name, its formats.
fn list() -> anyhow::Result<ExitCode> {
    let cameras = laserprof_capture::list()?;
    if cameras.is_empty() {
        let built = laserprof_capture::built_backends();
        if built.is_empty() {
            eprintln!(
                "no camera found (this build has no camera backend: rebuild with --features \
                 laserprof-capture/v4l or laserprof-capture/kamera; sim and replay: need none)"
            );
        } else {
            eprintln!("no camera found (backends: {})", built.join(", "));
        }
        return Ok(ExitCode::from(laserprof_cli::EXIT_SOME_FAILED));
    }
    for camera in cameras {
        println!(
            "{}\t{}\t{}",
            camera.source,
            camera.name,
            camera.formats.join(", ")
        );
    }
    Ok(ExitCode::SUCCESS)
}
