//! `laserprof-accel align`: the mounting alignment from a level reading (+ tilted references)
//! or a given direction-cosine matrix in the dissertation's layout.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use laserprof_accel::{AlignmentFile, CalibrationFile, SeedMatrix, tilt_atan2, tilt_seed};
use nalgebra::Matrix3;

use crate::common::{
    AlignmentInputs, AxisArg, Format, ReadingArgs, alignment_from_files, matrix_text, static_window,
};

const EXAMPLE: &str = "Examples:
  # Level reading plus one 30 deg nose-down reference: the full rotation (Wahba, SVD)
  laserprof-accel align --level level.csv --reference pitched.csv --tilt-deg 30 --axis y --out align.json
  # Level reading alone: mount pitch and roll; the yaw about gravity is unobservable (set to 0)
  laserprof-accel align --level level.csv --cal accel.json --out align.json
  # The seed's Eq. 6.7 as given (row vector times matrix, Eq. 6.8): its defect and nearest rotation
  laserprof-accel align --matrix '0.9922,-0.1233,-0.0182;0.1232,0.9924,-5.5546e-3;0.0191,3.0409e-3,1.0225' --out seed-align.json";

/// Mounting alignment from a level reading (+ tilted references) or a given matrix.
#[derive(Debug, clap::Args)]
#[command(after_help = EXAMPLE)]
pub struct Args {
    /// Readings CSV taken with the robot level (all samples are averaged).
    #[arg(long)]
    level: Option<PathBuf>,
    /// Readings CSV taken at a known tilt (repeatable, one --tilt-deg each).
    #[arg(long)]
    reference: Vec<PathBuf>,
    /// The tilt of each reference, deg (pitch positive nose down, roll positive left side up).
    #[arg(long, allow_hyphen_values = true, value_parser = laserprof_cli::args::f64_in(-180.0..=180.0))]
    tilt_deg: Vec<f64>,
    /// The axis of the reference tilts: y (pitch) or x (roll); one for all or one each.
    #[arg(long, value_enum)]
    axis: Vec<AxisArg>,
    /// A direction-cosine matrix in the dissertation's layout 'a,b,c;d,e,f;g,h,i', applied as the
    /// seed does (V' = v M); it is kept as given, its nearest rotation is only reported.
    #[arg(long, conflicts_with_all = ["level", "reference", "tilt_deg", "axis"])]
    matrix: Option<String>,
    /// A calibration file to apply to the readings first (its normalisation is used).
    #[arg(long)]
    cal: Option<PathBuf>,
    #[command(flatten)]
    reading: ReadingArgs,
    /// Where to write the alignment JSON.
    #[arg(long)]
    out: PathBuf,
    /// Report format on stdout.
    #[arg(long, value_enum, default_value = "text")]
    format: Format,
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let cal_file = args
        .cal
        .as_ref()
        .map(|p| CalibrationFile::load(p))
        .transpose()?;
    let setup = match &cal_file {
        Some(f) => f.reading.clone(),
        None => args.reading.setup()?,
    };
    let cal = cal_file.as_ref().map(|f| &f.calibration);
    let mut notes = Vec::new();
    let alignment = match (&args.matrix, &args.level) {
        (Some(text), level) => {
            if !args.reference.is_empty() {
                bail!("--matrix is used as given: do not combine it with --reference");
            }
            let seed = SeedMatrix::parse(text).with_context(|| "--matrix".to_string())?;
            if let Some(level) = level {
                // Check the given matrix against a level reading, as the dissertation's Eq. 6.4.
                let pose = static_window(level, &setup)?;
                let v = pose.specific_force(cal);
                let vp = seed.apply(&v);
                let g = -vp;
                let zero = Matrix3::zeros();
                let deg = |t: laserprof_accel::Tilt| {
                    (
                        t.pitch.map(|a| a.value_rad.to_degrees()),
                        t.roll.map(|a| a.value_rad.to_degrees()),
                    )
                };
                notes.push(format!(
                    "level reading through the matrix: V' = ({:.5}, {:.5}, {:.5}) (Eq. 6.4 wants (0, 0, -1)); seed angles (theta_y, theta_x) = {:?} deg; atan2 (pitch, roll) = {:?} deg",
                    vp.x,
                    vp.y,
                    vp.z,
                    deg(tilt_seed(&g, &zero)),
                    deg(tilt_atan2(&g, &zero))
                ));
            }
            seed.alignment()
        }
        (None, Some(level)) => alignment_from_files(
            &AlignmentInputs {
                level,
                references: &args.reference,
                tilts_deg: &args.tilt_deg,
                axes: &args.axis,
            },
            &setup,
            cal,
        )?,
        (None, None) => bail!(
            "give --level FILE (with optional --reference FILE --tilt-deg A --axis x|y) or --matrix 'a,b,c;d,e,f;g,h,i'"
        ),
    };
    let file = AlignmentFile::new(
        env!("CARGO_PKG_VERSION"),
        setup,
        args.cal.as_ref().map(|p| p.display().to_string()),
        alignment,
    );
    let json = file.to_json()?;
    laserprof_cli::write_atomic(&args.out, json.as_bytes())
        .with_context(|| format!("writing {}", args.out.display()))?;

    let mut out = std::io::stdout().lock();
    match args.format {
        Format::Json => writeln!(out, "{json}")?,
        Format::Text | Format::Csv => {
            let a = &file.alignment;
            writeln!(out, "alignment: {:?} -> {}", a.method, args.out.display())?;
            writeln!(out, "convention: {}", a.convention)?;
            writeln!(out, "G_robot = matrix * s:\n{}", matrix_text(&a.matrix))?;
            let show =
                |x: Option<f64>| x.map_or("unobservable".to_string(), |v| format!("{v:.4} deg"));
            if a.mount_pitch_deg.is_some() {
                writeln!(
                    out,
                    "mount roll {}, pitch {}, yaw {}",
                    show(a.mount_roll_deg),
                    show(a.mount_pitch_deg),
                    show(a.mount_yaw_deg)
                )?;
            }
            if !a.residuals_deg.is_empty() {
                let r: Vec<String> = a.residuals_deg.iter().map(|x| format!("{x:.5}")).collect();
                writeln!(out, "reference residuals: {} deg", r.join(", "))?;
            }
            if let (Some(d), Some(n)) = (&a.defect, &a.nearest_rotation) {
                writeln!(
                    out,
                    "orthonormality defect: column norms {:.4} {:.4} {:.4}, row norms {:.4} {:.4} {:.4}, max column cosine {:.4}, |M^T M - I| {:.4}, det {:.4}",
                    d.column_norms[0],
                    d.column_norms[1],
                    d.column_norms[2],
                    d.row_norms[0],
                    d.row_norms[1],
                    d.row_norms[2],
                    d.max_column_cosine,
                    d.frobenius,
                    d.determinant
                )?;
                writeln!(
                    out,
                    "nearest rotation (offered, not applied; seed layout):\n{}",
                    matrix_text(n)
                )?;
            }
            for n in &notes {
                writeln!(out, "{n}")?;
            }
        }
    }
    out.flush()?;
    Ok(ExitCode::SUCCESS)
}
