//! `laserprof-capture jig`: a guided jig session, one checked, averaged frame per planned
//! distance, resumable.

use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use indicatif::{ProgressBar, ProgressStyle};
use laserprof_capture::check::{LaserCheck, Refusal};
use laserprof_capture::session::{
    AfterRefusal, Operator, PositionRecord, PositionStatus, Ready, SessionOptions, Unattended,
    read_plan, run_session,
};
use laserprof_capture::{CaptureError, SourceSpec, open};
use laserprof_cli::Length;

/// A guided jig session: one checked, averaged frame per planned distance.
///
/// For each distance of the plan it waits for the operator (Enter; --yes runs unattended),
/// captures and averages the frames, shows the laser's column, amplitude and clipped samples on
/// the calibration row, refuses a frame with no laser or too many clipped samples, and writes
/// DIR/<head>_NN.png (+ .json), DIR/distances.csv and DIR/session.json. Started again on the
/// same DIR, it resumes where it stopped.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  printf 'distance_in\\n4.5\\n4.625\\n4.75\\n' > plan.csv\n  laserprof-capture jig --source v4l:/dev/video0,format=GREY --head front --plan plan.csv --frames 8 --out session/\n  laserprof-capture jig --source sim --head front --plan plan.csv --frames 8 --out session/ --yes\n\nAt each position: Enter takes it at the planned distance; a length (5.1234, 130.2mm) takes it and records that caliper reading; s skips it; q stops (run again to resume).\nThe plan is a CSV with a distance_in or distance_mm column, one row per position."
)]
pub struct Args {
    /// The camera: sim[:key=value,...], replay:DIR, v4l:/dev/videoN[,...], kamera[:N]
    #[arg(long)]
    pub source: SourceSpec,
    /// The head's name (the frames are DIR/<head>_NN.png)
    #[arg(long)]
    pub head: String,
    /// The planned distances: a CSV with a distance_in or distance_mm column
    #[arg(long)]
    pub plan: PathBuf,
    /// Frames averaged per position (1..=10000)
    #[arg(long, default_value_t = 8, value_parser = laserprof_cli::args::usize_in(1..=10_000))]
    pub frames: usize,
    /// The session folder (created; an existing session there is resumed)
    #[arg(long)]
    pub out: PathBuf,
    /// Run unattended: take every position at once (sim, replay, a motorised jig)
    #[arg(long)]
    pub yes: bool,
    /// Unattended: retries of a refused position before the session stops (0..=100)
    #[arg(long, default_value_t = 3, value_parser = laserprof_cli::args::usize_in(0..=100))]
    pub retries: usize,
    /// The calibration row (default: the middle row, height / 2, as laserprof-jig calibrate)
    #[arg(long)]
    pub row: Option<u32>,
    /// A frame with more clipped samples than this on the calibration row is refused (0..=100000)
    #[arg(long, default_value_t = 2, value_parser = laserprof_cli::args::usize_in(0..=100_000))]
    pub max_clipped: usize,
    /// No status line
    #[arg(long, short)]
    pub quiet: bool,
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        !args.head.is_empty() && !args.head.contains(['/', '\\']),
        "--head {:?}: a head name is a non-empty file-name prefix (like front)",
        args.head
    );
    let plan_in = read_plan(&args.plan)?;
    let options = SessionOptions {
        dir: args.out.clone(),
        head: args.head.clone(),
        plan_in,
        frames: args.frames,
        row: args.row,
        max_clipped: args.max_clipped,
    };
    let mut source = open(&args.source)?;
    let bar = status_line(options.plan_in.len() as u64, &args.head, args.quiet);
    let mut operator = Terminal {
        bar: bar.clone(),
        unattended: args.yes.then_some(Unattended {
            retries: args.retries,
        }),
        total: options.plan_in.len(),
    };
    let outcome = run_session(&mut *source, &options, &mut operator);
    bar.finish_and_clear();
    let outcome = outcome?;
    let positions = &outcome.record.positions;
    let captured = positions
        .iter()
        .filter(|p| p.status == PositionStatus::Captured)
        .count();
    let skipped = positions.len() - captured;
    let left = options.plan_in.len() - positions.len();
    println!(
        "{}: {captured} captured, {skipped} skipped, {left} left of {} planned ({} done before this run)",
        args.out.display(),
        options.plan_in.len(),
        outcome.resumed_from
    );
    if outcome.complete && skipped == 0 {
        Ok(ExitCode::SUCCESS)
    } else {
        Ok(ExitCode::from(laserprof_cli::EXIT_SOME_FAILED))
    }
}

/// One updating line on stderr: positions done, and what the last frame showed.
fn status_line(len: u64, head: &str, quiet: bool) -> ProgressBar {
    let bar = laserprof_cli::progress_bar(len, head, quiet);
    if let Ok(style) = ProgressStyle::with_template("{prefix} {bar:24} {pos}/{len} {msg}") {
        bar.set_style(style);
    }
    bar.set_prefix(head.to_owned());
    bar
}

/// The operator at the terminal (prompts on stderr, answers on stdin), or unattended.
struct Terminal {
    bar: ProgressBar,
    unattended: Option<Unattended>,
    total: usize,
}

impl Terminal {
    /// Prints `prompt` and reads one line of stdin, trimmed.
    fn ask(&self, prompt: &str) -> Result<String, CaptureError> {
        self.bar.suspend(|| {
            eprint!("{prompt}");
            let _ = std::io::stderr().flush();
            let mut line = String::new();
            let read = std::io::stdin().lock().read_line(&mut line);
            match read {
                Ok(0) => Err(CaptureError::Io {
                    path: "stdin".into(),
                    source: std::io::Error::new(
                        std::io::ErrorKind::UnexpectedEof,
                        "closed while waiting for the operator; use --yes for an unattended session",
                    ),
                }),
                Ok(_) => Ok(line.trim().to_owned()),
                Err(source) => Err(CaptureError::Io {
                    path: "stdin".into(),
                    source,
                }),
            }
        })
    }
}

impl Operator for Terminal {
    fn ready(&mut self, index: usize, planned_in: f64) -> Result<Ready, CaptureError> {
        if let Some(unattended) = &mut self.unattended {
            return unattended.ready(index, planned_in);
        }
        let prompt = format!(
            "position {index} ({} of {}): set the target at {planned_in} in, then Enter \
             (or type the caliper reading; s skips, q stops): ",
            index + 1,
            self.total
        );
        loop {
            let answer = self.ask(&prompt)?;
            match answer.as_str() {
                "" => return Ok(Ready::Capture(None)),
                "s" => return Ok(Ready::Skip),
                "q" => return Ok(Ready::Quit),
                reading => match reading.parse::<Length>() {
                    Ok(length) if length.to_inches() > 0.0 => {
                        return Ok(Ready::Capture(Some(length.to_inches())));
                    }
                    _ => self.bar.suspend(|| {
                        eprintln!(
                            "`{reading}` is not a positive length (5.1234, 5.1234in, 130.2mm), s or q"
                        );
                    }),
                },
            }
        }
    }

    fn refused(
        &mut self,
        index: usize,
        check: &LaserCheck,
        refusal: Refusal,
        attempt: usize,
    ) -> Result<AfterRefusal, CaptureError> {
        self.bar
            .set_message(format!("position {index} refused: {refusal} ({check})"));
        if let Some(unattended) = &mut self.unattended {
            return unattended.refused(index, check, refusal, attempt);
        }
        let prompt = format!(
            "position {index} refused: {refusal} ({check}); r retries (Enter), s skips, q stops: "
        );
        loop {
            match self.ask(&prompt)?.as_str() {
                "" | "r" => return Ok(AfterRefusal::Retry),
                "s" => return Ok(AfterRefusal::Skip),
                "q" => return Ok(AfterRefusal::Quit),
                _ => {}
            }
        }
    }

    fn done(&mut self, record: &PositionRecord) {
        self.bar.inc(1);
        let shown = match (record.status, record.column_px, record.amplitude_dn) {
            (PositionStatus::Captured, Some(column), Some(amplitude)) => format!(
                "{} at {} in: laser {column:.2} px on row {}, amplitude {amplitude:.1} DN, {} clipped",
                record.image.as_deref().unwrap_or(""),
                record.distance_in,
                record.row,
                record.clipped
            ),
            _ => format!("position {} skipped", record.index),
        };
        self.bar.set_message(shown);
    }
}
