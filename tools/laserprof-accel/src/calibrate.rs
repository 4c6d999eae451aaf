//! `laserprof-accel calibrate`: multi-position (9/12-parameter) or six-position calibration.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use laserprof_accel::{
    Calibration, CalibrationFile, CalibrationModel, DetectionParams, ModelSummary, StaticPose,
    average_labelled_poses, average_window, calibrate_multi_position, calibrate_six_position,
    detect_static_intervals, read_readings_csv,
};

use crate::common::{AlignmentInputs, AxisArg, Format, ReadingArgs, alignment_from_files};

const EXAMPLE: &str = "Examples:
  # Static poses labelled in a 'pose' column (N >= 10 for the 9-parameter imu_tk model)
  laserprof-accel calibrate poses.csv --model 9 --out accel.json
  # A continuous log with moves between poses: static intervals are found automatically
  laserprof-accel calibrate log.csv --window 21 --min-samples 50 --out accel.json
  # Six poses of known orientation, labelled +x,-x,+y,-y,+z,-z (the axis pointing up)
  laserprof-accel calibrate six.csv --model six-position --out accel.json
  # With the mounting alignment from a level and a 30 deg pitched reading
  laserprof-accel calibrate poses.csv --level level.csv --reference pitched.csv --tilt-deg 30 --axis y --out accel.json";

/// The model to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum ModelArg {
    /// imu_tk: bias, scale, three misalignments (unknown orientations).
    #[value(name = "9")]
    Nine,
    /// Full affine (unknown orientations; only 9 of 12 identifiable from |a|).
    #[value(name = "12")]
    Twelve,
    /// Closed form from six known poses (+g and -g on each axis).
    #[value(name = "six-position")]
    SixPosition,
}

/// Multi-position or six-position calibration from static poses.
#[derive(Debug, clap::Args)]
#[command(after_help = EXAMPLE)]
pub struct Args {
    /// Readings CSV: t,vx,vy,vz with a 'pose' column, or a continuous log without one.
    file: PathBuf,
    /// The model.
    #[arg(long, value_enum, default_value = "9")]
    model: ModelArg,
    /// Where to write the calibration JSON.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    reading: ReadingArgs,
    /// Static detection (logs without a 'pose' column): moving-variance window, samples.
    #[arg(long, default_value_t = 21, value_parser = laserprof_cli::args::usize_in(1..=1_000_000))]
    window: usize,
    /// Static detection: shortest static interval, samples.
    #[arg(long, default_value_t = 50, value_parser = laserprof_cli::args::usize_in(1..=100_000_000))]
    min_samples: usize,
    /// Six-position from a log: the order of the six detected intervals.
    #[arg(long, default_value = "+x,-x,+y,-y,+z,-z", allow_hyphen_values = true)]
    order: String,
    /// A level readings CSV, to add the mounting alignment to the file.
    #[arg(long)]
    level: Option<PathBuf>,
    /// Reference readings at known tilts for the alignment (repeatable).
    #[arg(long, requires = "level")]
    reference: Vec<PathBuf>,
    /// The tilt of each reference, deg.
    #[arg(long, allow_hyphen_values = true, value_parser = laserprof_cli::args::f64_in(-180.0..=180.0))]
    tilt_deg: Vec<f64>,
    /// The axis of the reference tilts.
    #[arg(long, value_enum)]
    axis: Vec<AxisArg>,
    /// Report format on stdout.
    #[arg(long, value_enum, default_value = "text")]
    format: Format,
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let setup = args.reading.setup()?;
    let samples = read_readings_csv(&args.file, setup.unit)?;
    let labelled = samples.iter().all(|s| s.pose.is_some());
    let mut detection = None;
    let mut poses: Vec<StaticPose> = if labelled {
        average_labelled_poses(&samples, &setup.normalisation)?
    } else {
        let params = DetectionParams {
            window: args.window,
            min_samples: args.min_samples,
            ..DetectionParams::default()
        };
        let d = detect_static_intervals(&samples, &params)
            .with_context(|| format!("finding static intervals in {}", args.file.display()))?;
        let poses = d
            .intervals
            .iter()
            .enumerate()
            .map(|(i, r)| {
                average_window(
                    &samples[r.clone()],
                    &format!("interval-{}", i + 1),
                    &setup.normalisation,
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        if args.model != ModelArg::SixPosition && poses.len() < 10 {
            let tried: Vec<String> = d
                .trials
                .iter()
                .map(|t| format!("{:.3e}: {}", t.threshold, t.intervals))
                .collect();
            bail!(
                "{}: found only {} static intervals, need at least 10 poses (thresholds tried, with the intervals each found: {}); is this a log of still poses with moves between them?",
                args.file.display(),
                poses.len(),
                tried.join(", ")
            );
        }
        detection = Some(d);
        poses
    };
    let (cal, comparison) = match args.model {
        ModelArg::SixPosition => {
            if !labelled {
                let order: Vec<&str> = args.order.split(',').map(str::trim).collect();
                if order.len() != poses.len() {
                    bail!(
                        "{}: found {} static intervals, the six-position model needs exactly 6 (in the order {})",
                        args.file.display(),
                        poses.len(),
                        args.order
                    );
                }
                for (p, label) in poses.iter_mut().zip(order) {
                    p.label = label.to_string();
                }
            }
            let cal = calibrate_six_position(&poses)?;
            let summary = ModelSummary::of(&cal);
            (cal, vec![summary])
        }
        ModelArg::Nine | ModelArg::Twelve => {
            let (main, other) = if args.model == ModelArg::Nine {
                (CalibrationModel::Triangular9, CalibrationModel::Affine12)
            } else {
                (CalibrationModel::Affine12, CalibrationModel::Triangular9)
            };
            let cal = calibrate_multi_position(&poses, main)
                .with_context(|| format!("calibrating from {}", args.file.display()))?;
            let mut comparison = vec![ModelSummary::of(&cal)];
            if let Ok(c) = calibrate_multi_position(&poses, other) {
                comparison.push(ModelSummary::of(&c));
            }
            (cal, comparison)
        }
    };
    let alignment = match &args.level {
        Some(level) => Some(alignment_from_files(
            &AlignmentInputs {
                level,
                references: &args.reference,
                tilts_deg: &args.tilt_deg,
                axes: &args.axis,
            },
            &setup,
            Some(&cal),
        )?),
        None => None,
    };
    let mut file = CalibrationFile::new(env!("CARGO_PKG_VERSION"), setup, cal);
    file.alignment = alignment;
    file.comparison = comparison;
    file.static_detection = detection;
    let json = file.to_json()?;
    laserprof_cli::write_atomic(&args.out, json.as_bytes())
        .with_context(|| format!("writing {}", args.out.display()))?;
    let mut out = std::io::stdout().lock();
    match args.format {
        Format::Json => writeln!(out, "{json}")?,
        Format::Text | Format::Csv => report(&mut out, &file, &args.out.display().to_string())?,
    }
    out.flush()?;
    Ok(ExitCode::SUCCESS)
}

fn report(out: &mut impl Write, file: &CalibrationFile, path: &str) -> anyhow::Result<()> {
    let cal: &Calibration = &file.calibration;
    writeln!(
        out,
        "model {} from {} poses -> {path}",
        cal.model.as_str(),
        cal.poses.len()
    )?;
    if let Some(d) = &file.static_detection {
        writeln!(
            out,
            "static detection: noise floor {:.3e}; thresholds tried:",
            d.noise_floor
        )?;
        for (i, t) in d.trials.iter().enumerate() {
            let mark = if i == d.chosen { "  <- chosen" } else { "" };
            writeln!(
                out,
                "  {:>6.1} x floor = {:.3e}: {} intervals{mark}",
                t.factor, t.threshold, t.intervals
            )?;
        }
    }
    writeln!(out, "{:<12} {:>14} {:>12} unit", "parameter", "value", "SE")?;
    for p in &cal.parameters {
        writeln!(
            out,
            "{:<12} {:>14.8} {:>12.3e} {}",
            p.name, p.value, p.se, p.unit
        )?;
    }
    writeln!(
        out,
        "residual RMS {:.3e} g, SER {} g, rank {}, condition {}, {} iterations",
        cal.residual_rms_g,
        cal.ser_g.map_or("undefined".into(), |x| format!("{x:.3e}")),
        cal.rank,
        cal.condition
            .map_or("infinite".into(), |x| format!("{x:.2e}")),
        cal.iterations
    )?;
    for m in &file.comparison {
        writeln!(
            out,
            "  {:<13} k={:<2} rank={} RMS {:.3e} g AIC {:.2}",
            m.model.as_str(),
            m.parameters,
            m.rank,
            m.residual_rms_g,
            m.aic
        )?;
    }
    if let Some(best) = file
        .comparison
        .iter()
        .min_by(|a, b| a.aic.total_cmp(&b.aic))
    {
        writeln!(out, "lowest AIC: {}", best.model.as_str())?;
    }
    for n in &cal.notes {
        writeln!(out, "note: {n}")?;
    }
    if let Some(a) = &file.alignment {
        let show = |x: Option<f64>| x.map_or("unobservable".to_string(), |v| format!("{v:.4} deg"));
        writeln!(
            out,
            "alignment: {:?}, mount roll {}, pitch {}, yaw {}",
            a.method,
            show(a.mount_roll_deg),
            show(a.mount_pitch_deg),
            show(a.mount_yaw_deg)
        )?;
    }
    Ok(())
}
