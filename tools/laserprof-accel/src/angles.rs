//! `laserprof-accel angles`: pitch and roll with standard uncertainties for every reading.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use laserprof_accel::{
    AlignmentFile, CalibrationFile, Tilt, TiltForm, TiltPipeline, read_readings_csv,
};
use laserprof_cli::{EXIT_SOME_FAILED, Output};
use nalgebra::Vector3;

use crate::common::{Format, ReadingArgs};

const EXAMPLE: &str = "Examples:
  laserprof-accel angles --cal accel.json --align align.json readings.csv -o angles.csv
  # The seed's Eq. 6.9/6.10 through its own matrix (90 deg when level)
  laserprof-accel angles --align seed-align.json --form seed readings.csv

Output columns: t,pitch_deg,roll_deg,u_pitch_deg,u_roll_deg (u = standard uncertainty from
the reading noise and the calibration covariance). atan2 form: pitch positive nose (+x) down,
roll positive left side (+y) up, both 0 level and upright; roll is left empty within 0.5 deg
of pitch +/-90 deg, where it is undefined (exit code 1). Seed form: theta_y = 90 - pitch and
theta_x = 90 + roll for a pure tilt.";

/// The angle formulas.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum FormArg {
    /// pitch = atan2(-Gx, sqrt(Gy^2 + Gz^2)), roll = atan2(Gy, Gz).
    Atan2,
    /// The dissertation's Eq. 6.9/6.10 (0-180 deg; 90 when level).
    Seed,
}

/// Pitch and roll with standard uncertainties for every reading.
#[derive(Debug, clap::Args)]
#[command(after_help = EXAMPLE)]
pub struct Args {
    /// Readings CSV (t,vx,vy,vz).
    readings: PathBuf,
    /// Calibration file (its normalisation, unit and reading noise are used).
    #[arg(long)]
    cal: Option<PathBuf>,
    /// Alignment file (otherwise the calibration file's alignment, if any).
    #[arg(long)]
    align: Option<PathBuf>,
    /// Angle formulas.
    #[arg(long, value_enum, default_value = "atan2")]
    form: FormArg,
    #[command(flatten)]
    reading: ReadingArgs,
    /// Noise of one raw reading (standard deviation, raw units, all axes); default: the
    /// calibration file's pooled static noise, else 0.
    #[arg(long, value_parser = laserprof_cli::args::positive, allow_negative_numbers = true)]
    noise_sd: Option<f64>,
    /// Output file (default stdout), written atomically.
    #[arg(short = 'o', long)]
    output: Option<PathBuf>,
    /// Output format.
    #[arg(long, value_enum, default_value = "csv")]
    format: Format,
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let cal_file = args
        .cal
        .as_ref()
        .map(|p| CalibrationFile::load(p))
        .transpose()?;
    let align_file = args
        .align
        .as_ref()
        .map(|p| AlignmentFile::load(p))
        .transpose()?;
    let setup = match (&cal_file, &align_file) {
        (Some(c), _) => c.reading.clone(),
        (None, Some(a)) => a.reading.clone(),
        (None, None) => args.reading.setup()?,
    };
    let uncalibrated_alignment = align_file.as_ref().is_some_and(|a| {
        a.calibration_file.is_none()
            && a.alignment.method != laserprof_accel::AlignmentMethod::SeedMatrix
    });
    if cal_file.is_some() && uncalibrated_alignment {
        eprintln!(
            "note: the alignment was made from uncalibrated readings and is applied to calibrated ones"
        );
    }
    let noise_sd = match (args.noise_sd, &cal_file) {
        (Some(sd), _) => {
            if !(sd.is_finite() && sd >= 0.0) {
                bail!("--noise-sd {sd} must be finite and not negative");
            }
            setup.normalisation.gain() * sd
        }
        (None, Some(c)) => Vector3::from(c.calibration.reading_noise_sd),
        (None, None) => {
            eprintln!("note: no --noise-sd and no calibration: uncertainties are 0");
            Vector3::zeros()
        }
    };
    let alignment = align_file
        .map(|a| a.alignment)
        .or_else(|| cal_file.as_ref().and_then(|c| c.alignment.clone()));
    let pipeline = TiltPipeline {
        normalisation: setup.normalisation,
        calibration: cal_file.map(|c| c.calibration),
        alignment,
        noise_sd,
    };
    let samples = read_readings_csv(&args.readings, setup.unit)?;
    let raws: Vec<Vector3<f64>> = samples.iter().map(|s| s.v).collect();
    let form = match args.form {
        FormArg::Atan2 => TiltForm::Atan2,
        FormArg::Seed => TiltForm::Seed,
    };
    let tilts = pipeline.tilt_batch(&raws, form);
    let mut out = Output::open(args.output.as_deref()).context("opening the output")?;
    let mut undefined = 0usize;
    let cell = |a: Option<f64>| a.map_or(String::new(), |x| format!("{x:.6}"));
    match args.format {
        Format::Csv => writeln!(out, "t,pitch_deg,roll_deg,u_pitch_deg,u_roll_deg")?,
        Format::Text => writeln!(
            out,
            "{:>12} {:>11} {:>11} {:>11} {:>11}",
            "t", "pitch_deg", "roll_deg", "u_pitch_deg", "u_roll_deg"
        )?,
        Format::Json => writeln!(out, "[")?,
    }
    for (i, (s, t)) in samples.iter().zip(&tilts).enumerate() {
        let [p, r, up, ur] = degrees(t);
        if p.is_none() || r.is_none() {
            undefined += 1;
            eprintln!(
                "{}: line {}: angle undefined (reading along a tilt axis)",
                args.readings.display(),
                s.line
            );
        }
        match args.format {
            Format::Csv => writeln!(
                out,
                "{},{},{},{},{}",
                s.t,
                cell(p),
                cell(r),
                cell(up),
                cell(ur)
            )?,
            Format::Text => writeln!(
                out,
                "{:>12} {:>11} {:>11} {:>11} {:>11}",
                s.t,
                cell(p),
                cell(r),
                cell(up),
                cell(ur)
            )?,
            Format::Json => {
                let row = serde_json::json!({ "t": s.t, "line": s.line, "pitch_deg": p, "roll_deg": r, "u_pitch_deg": up, "u_roll_deg": ur });
                let sep = if i + 1 < samples.len() { "," } else { "" };
                writeln!(out, "  {row}{sep}")?;
            }
        }
    }
    if args.format == Format::Json {
        writeln!(out, "]")?;
    }
    out.finish().context("writing the angles")?;
    Ok(if undefined > 0 {
        ExitCode::from(EXIT_SOME_FAILED)
    } else {
        ExitCode::SUCCESS
    })
}

fn degrees(t: &Tilt) -> [Option<f64>; 4] {
    let d = |a: Option<f64>| a.map(f64::to_degrees);
    [
        d(t.pitch.map(|a| a.value_rad)),
        d(t.roll.map(|a| a.value_rad)),
        d(t.pitch.map(|a| a.u_rad)),
        d(t.roll.map(|a| a.u_rad)),
    ]
}
