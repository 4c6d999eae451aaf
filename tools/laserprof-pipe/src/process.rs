//! `laserprof-pipe process`: a whole scan, from the robot's raw data file (and its laser
//! images) to pose-corrected rings, ASTM ovality, point clouds, a radius map, plots and an
//! HTML report. The flags become [`ScanOptions`]; the work is laserprof-scan's.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::OnceLock;
use std::time::Instant;

use anyhow::{Context, bail};
use indicatif::ProgressBar;
use laserprof_cli::shard::{Shard, ShardError};
use laserprof_cli::{EXIT_FATAL, EXIT_OK, EXIT_SOME_FAILED, Length};
use laserprof_peak::cli::PeakArgs;
use laserprof_pipe::ChainKind;
use laserprof_pipe::readings::TactileZero;
use laserprof_pipe::repair::{RepairOptions, RobustOptions};
use laserprof_scan::scan_list::{
    SCAN_PLACEHOLDER, STATUS_FILE, ScanEntry, ScanList, ScanOutcome, ScanStatus, has_placeholder,
};
use laserprof_scan::{
    LaserInputs, OutputOptions, Progress, ScanError, ScanInputs, ScanOptions, ScanRecords,
    accelerometer_stops, process_scan, write_outputs,
};

/// Process a whole scan: raw records and images to corrected rings, ovality and a report.
#[derive(Debug, Clone, clap::Args)]
#[command(
    after_help = "Example:\n  laserprof-pipe process --raw scan_raw.csv --images scan/ \
    --front front.json --rear rear.json --pq 32.358in --out results/\n  \
    laserprof-pipe process --raw scan_raw.csv --accel accel.json --align align.json \
    --accel-readings accel_readings.csv --pq 32.358in --out results/\n  \
    laserprof-pipe process --scan-list scans.csv --index auto --raw '{scan}/scan_raw.csv' \
    --images '{scan}/images' --front front.json --rear rear.json --pq 32.358in --out results/\n\n\
    Writes to DIR: rings.csv (one row per ring), scan_points.csv (every point, repaired ones \
    flagged), <source>_uncorrected.ply and <source>_corrected.ply, <source>_radius_map.exr \
    and .png, <source>_ovality.svg, summary.json and report.html. Exit status 1 when images \
    are missing or unreadable, points could not be repaired, or a stop has no pose.\n\n\
    Many scans: with --scan-list and --index, every path flag may hold `{scan}`, replaced by \
    the task's scan folder (--raw and --images must), and each scan's outputs go to its own \
    folder under --out, with status.json (ok, partial or failed, and why) that \
    `laserprof-pipe summary` reads. The list is a CSV with a `scan` column (folders relative \
    to the list's folder) and an optional `out` column (output folder under --out; default \
    the scan folder's name)."
)]
pub struct Args {
    /// The robot's raw data file (dissertation Table 6.1 layout); with --scan-list a path
    /// holding `{scan}`, e.g. `{scan}/scan_raw.csv`.
    #[arg(long)]
    pub raw: PathBuf,
    /// A list of scan folders to process one per task (CSV: `scan[,out]`).
    #[arg(long, requires = "index")]
    pub scan_list: Option<PathBuf>,
    /// Which scans of --scan-list: `K` (row K, 0-based), a shard `K/N` (a contiguous run of
    /// rows), or `auto` / `auto/N` from the job array (SLURM_ARRAY_TASK_ID, or
    /// JOB_COMPLETION_INDEX with `auto/N`).
    #[arg(long, requires = "scan_list", value_parser = parse_task)]
    pub index: Option<Task>,
    /// Directory of the scan's images, named `{stop}{F|R}L{angular stop}.{ext}` (dissertation
    /// 6.2.4).
    #[arg(long, requires_all = ["front", "rear"])]
    pub images: Option<PathBuf>,
    /// Front head model file (laserprof-jig).
    #[arg(long, requires = "images")]
    pub front: Option<PathBuf>,
    /// Rear head model file (laserprof-jig).
    #[arg(long, requires = "images")]
    pub rear: Option<PathBuf>,
    /// Distance |PQ| between the rear and front points of measurement (`32.358in`, `821.9mm`).
    #[arg(long)]
    pub pq: Length,
    /// Output directory (created if missing); with --scan-list the root of the scans' output
    /// folders.
    #[arg(long)]
    pub out: PathBuf,
    /// Front tactile probe radius at zero rack travel (radius = zero + reading).
    #[arg(long, default_value = "0in")]
    pub tactile_zero_front: Length,
    /// Rear tactile probe radius at zero rack travel.
    #[arg(long, default_value = "0in")]
    pub tactile_zero_rear: Length,
    /// Leave the tactile probe readings out.
    #[arg(long, conflicts_with_all = ["tactile_zero_front", "tactile_zero_rear"])]
    pub no_tactile: bool,
    /// Angular stops per revolution, 1 to 100000 [default: one more than the largest in the
    /// file, when a ring of the file holds at least half that many records].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub stops_per_rev: Option<u32>,
    /// Angle of angular stop 0, degrees counter-clockwise from the robot's right.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_parser = laserprof_cli::args::f64_in(-360.0..=360.0))]
    pub angle_offset_deg: f64,
    /// Also flag outliers with the robust median/MAD detector before repair.
    #[arg(long)]
    pub robust: bool,
    /// Threshold of the robust detector, in robust standard deviations.
    #[arg(long, default_value_t = 5.0, value_parser = laserprof_cli::args::positive, requires = "robust", allow_negative_numbers = true)]
    pub robust_threshold: f64,
    /// Transform chain: `exact`, or `seed` (Eq. 4.40 and 4.43 as printed).
    #[arg(long, default_value = "exact", value_parser = ["exact", "seed"])]
    pub chain: String,
    /// Accelerometer calibration file (laserprof-accel): the per-stop pitch and roll then come
    /// from `--accel-readings` through its normalisation, calibration and alignment instead of
    /// the raw file's logged angles.
    #[arg(long, requires = "accel_readings")]
    pub accel: Option<PathBuf>,
    /// Mounting alignment file (laserprof-accel) [default: the calibration file's alignment].
    #[arg(long, requires = "accel")]
    pub align: Option<PathBuf>,
    /// Accelerometer readings per stop: CSV with header `stop,vx,vy,vz` (raw channels in the
    /// calibration's unit; the rows of a stop are averaged). Every stop of the raw file needs
    /// at least one row, and every row a stop of the raw file.
    #[arg(long, requires = "accel")]
    pub accel_readings: Option<PathBuf>,
    /// Bump scans to plot measured against predicted ovality (dissertation Fig. 7.4-7.5): a CSV
    /// with columns `bump_in,measured_pct,uncertainty_pct`; the prediction is Eq. 7.2 with l = |PQ|
    /// and this scan's mean corrected ovality as the pipe's own. `laserprof-pipe bumps` writes
    /// this file from the bump scans' output directories.
    #[arg(long)]
    pub bumps: Option<PathBuf>,
    /// Worker threads for peak extraction (0: one per core).
    #[arg(long, default_value_t = 0, value_parser = laserprof_cli::args::jobs, allow_negative_numbers = true)]
    pub jobs: usize,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Peak detection [default row: the row the head model was calibrated on; a 1-D model reads
    /// only that row, a pinhole model any rows, combined by their median radius].
    #[command(flatten)]
    pub peak: PeakArgs,
}

/// The `--index` of a scan list: one row, or a shard of the list.
#[derive(Debug, Clone, Copy)]
pub enum Task {
    /// Row `K`.
    Row(usize),
    /// A shard of the list (`K/N`, or from the job array).
    Shard(Shard),
}

/// Parses `--index`: a bare number is a row, anything else a shard.
fn parse_task(text: &str) -> Result<Task, String> {
    let text = text.trim();
    if !text.is_empty() && text.bytes().all(|b| b.is_ascii_digit()) {
        let row = text
            .parse()
            .map_err(|e| format!("'{text}': {e}: expected a row number K, K/N, auto or auto/N"))?;
        return Ok(Task::Row(row));
    }
    text.parse()
        .map(Task::Shard)
        .map_err(|e: ShardError| e.to_string())
}

impl Args {
    /// These flags for the scan of `entry`: `{scan}` in the path flags replaced by its folder,
    /// the outputs in its folder under `--out`.
    fn for_scan(&self, entry: &ScanEntry) -> Self {
        let expand = |p: &Option<PathBuf>| p.as_deref().map(|p| entry.expand(p));
        Self {
            raw: entry.expand(&self.raw),
            images: expand(&self.images),
            front: expand(&self.front),
            rear: expand(&self.rear),
            accel: expand(&self.accel),
            align: expand(&self.align),
            accel_readings: expand(&self.accel_readings),
            bumps: expand(&self.bumps),
            out: self.out.join(&entry.out),
            scan_list: None,
            index: None,
            ..self.clone()
        }
    }

    /// The processing options these flags ask for.
    fn scan_options(&self) -> ScanOptions {
        let user_rows = self.peak.all_rows || self.peak.rows.is_some() || !self.peak.row.is_empty();
        ScanOptions {
            pq_in: self.pq.to_inches(),
            angle_offset_rad: self.angle_offset_deg.to_radians(),
            chain: if self.chain == "seed" {
                ChainKind::Seed
            } else {
                ChainKind::Exact
            },
            repair: RepairOptions {
                robust: self.robust.then_some(RobustOptions {
                    threshold: self.robust_threshold,
                    ..RobustOptions::default()
                }),
                ..RepairOptions::default()
            },
            tactile_zero: (!self.no_tactile).then(|| TactileZero {
                front_in: self.tactile_zero_front.to_inches(),
                rear_in: self.tactile_zero_rear.to_inches(),
            }),
            peak: self.peak.to_options(),
            rows_from_model: !user_rows,
            jobs: self.jobs,
        }
    }

    /// The two head models and the image directory, when `--images` is given.
    fn laser_inputs(&self) -> anyhow::Result<Option<LaserInputs>> {
        let Some(images) = &self.images else {
            return Ok(None);
        };
        let front = (self.front.as_deref()).context("--front is required with --images")?;
        let rear = (self.rear.as_deref()).context("--rear is required with --images")?;
        Ok(Some(LaserInputs::load(images, front, rear)?))
    }
}

/// The `peaks` progress bar, drawn once the image count is known.
struct PeakBar {
    quiet: bool,
    bar: OnceLock<ProgressBar>,
}

impl Progress for PeakBar {
    fn start(&self, total: u64) {
        self.bar
            .get_or_init(|| laserprof_cli::progress_bar(total, "peaks", self.quiet));
    }
    fn advance(&self) {
        if let Some(bar) = self.bar.get() {
            bar.inc(1);
        }
    }
    fn finish(&self) {
        if let Some(bar) = self.bar.get() {
            bar.finish_and_clear();
        }
    }
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    args.pq
        .warn_unless_plausible("--pq", crate::PLAUSIBLE_PQ_IN);
    let failures = match (&args.scan_list, args.index) {
        (Some(list), Some(task)) => return run_list(args, list, task),
        _ => process_one(args)?,
    };
    Ok(ExitCode::from(if failures.is_empty() {
        EXIT_OK
    } else {
        EXIT_SOME_FAILED
    }))
}

/// Processes the scans of `task` in `list`, each into its own output folder with its status
/// record; a scan that fails does not stop the others. The exit status is the worst scan's.
fn run_list(args: &Args, list: &Path, task: Task) -> anyhow::Result<ExitCode> {
    let list = ScanList::read(list)?;
    let scans = match task {
        Task::Row(row) => std::slice::from_ref(list.task(row)?),
        Task::Shard(shard) => {
            list.tasks(shard.slice(list.entries.len()), &format!("shard {shard}"))?
        }
    };
    for (flag, path) in [
        ("--raw", Some(&args.raw)),
        ("--images", args.images.as_ref()),
    ] {
        if let Some(path) = path.filter(|p| !has_placeholder(p)) {
            bail!(
                "{flag} {}: with --scan-list it must hold {SCAN_PLACEHOLDER} (the task's scan \
                 folder), e.g. {flag} '{SCAN_PLACEHOLDER}/{}'",
                path.display(),
                path.file_name().map_or("".into(), |n| n.to_string_lossy())
            );
        }
    }
    let mut worst = EXIT_OK;
    for entry in scans {
        let label = entry.label(&list.path);
        let scan_args = args.for_scan(entry);
        eprintln!("scan {label} -> {}", scan_args.out.display());
        let outcome = if entry.scan.is_dir() {
            process_one(&scan_args).map_err(|e| format!("{e:#}"))
        } else {
            Err(format!(
                "scan folder {} does not exist or is not a folder",
                entry.scan.display()
            ))
        };
        let (status, code) = match outcome {
            Ok(failures) if failures.is_empty() => {
                (ScanStatus::new(entry, ScanOutcome::Ok, failures), EXIT_OK)
            }
            Ok(failures) => (
                ScanStatus::new(entry, ScanOutcome::Partial, failures),
                EXIT_SOME_FAILED,
            ),
            Err(reason) => {
                eprintln!("error: scan {label}: {reason}");
                (
                    ScanStatus::new(entry, ScanOutcome::Failed, vec![reason]),
                    EXIT_FATAL,
                )
            }
        };
        std::fs::create_dir_all(&scan_args.out).with_context(|| {
            format!("creating the output directory {}", scan_args.out.display())
        })?;
        let status_path = scan_args.out.join(STATUS_FILE);
        laserprof_cli::write_atomic(&status_path, status.to_json()?.as_bytes())
            .with_context(|| format!("writing {}", status_path.display()))?;
        worst = worst.max(code);
    }
    Ok(ExitCode::from(worst))
}

/// Processes one scan into `args.out`; what was lost (see [`laserprof_scan::ScanResult::failures`]) is
/// returned, empty when nothing was.
fn process_one(args: &Args) -> anyhow::Result<Vec<String>> {
    let started = Instant::now();
    let records = ScanRecords::read(&args.raw, args.stops_per_rev)?;
    let accelerometer = match (&args.accel, &args.accel_readings) {
        (Some(calibration), Some(readings)) => Some(accelerometer_stops(
            &records.layout.stops,
            calibration,
            args.align.as_deref(),
            readings,
        )?),
        _ => None,
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating the output directory {}", args.out.display()))?;
    let inputs = ScanInputs {
        records,
        accelerometer,
        laser: args.laser_inputs()?,
    };
    let bar = PeakBar {
        quiet: args.quiet,
        bar: OnceLock::new(),
    };
    let result = match process_scan(&inputs, &args.scan_options(), &bar) {
        Err(ScanError::NothingToProcess { path }) => bail!(
            "{}: nothing to process: no tactile readings in the file (or --no-tactile) \
             and no --images",
            path.display()
        ),
        result => result?,
    };
    let output = OutputOptions {
        dir: args.out.clone(),
        bumps: args.bumps.clone(),
        run_started: started,
    };
    // Every output is staged, then all are committed together: a failure on one leaves none.
    let mut files = laserprof_cli::OutputSet::new();
    let written = write_outputs(&result, &output, |path, bytes| files.stage(path, bytes))?;
    files.commit()?;
    for warning in &written.warnings {
        eprintln!("warning: {warning}");
    }
    for (k, v) in &written.summary {
        println!("{k}: {v}");
    }
    println!(
        "peak extraction {:.2} s, total {:.2} s; outputs in {}",
        result.peak_seconds,
        started.elapsed().as_secs_f64(),
        args.out.display()
    );
    for problem in result.problems() {
        eprintln!("warning: {problem}");
    }
    Ok(result.failures())
}
