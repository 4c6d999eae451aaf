//! Arguments and steps shared by the subcommands: how raw readings are read and normalised,
//! and how reference files become an alignment.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use laserprof_accel::{
    Alignment, Calibration, Normalisation, Ratiometric, ReadingSetup, ReadingUnit, Reference,
    StaticPose, TiltAxis, align_level, align_references, average_window, read_readings_csv,
    reference_direction,
};
use nalgebra::Vector3;

/// The unit of the raw readings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum UnitArg {
    /// Volts.
    Volts,
    /// Whole ADC counts.
    Counts,
}

/// How raw readings are read and normalised (Eq. 6.3).
#[derive(Debug, Clone, clap::Args)]
pub struct ReadingArgs {
    /// Unit of the raw readings (a mismatch is reported, e.g. counts read as volts).
    #[arg(long, value_enum, default_value = "volts")]
    pub unit: UnitArg,
    /// Per-axis output at -1 g for Eq. 6.3: one value or 'x,y,z' (the seed: -1).
    #[arg(long, default_value = "-1", allow_hyphen_values = true)]
    pub vmin: String,
    /// Per-axis output at +1 g for Eq. 6.3: one value or 'x,y,z' (the seed: 1).
    #[arg(long, default_value = "1", allow_hyphen_values = true)]
    pub vmax: String,
    /// Ratiometric correction: the supply voltage Vmin/Vmax refer to.
    #[arg(long, requires = "supply_measured", value_parser = laserprof_cli::args::positive, allow_negative_numbers = true)]
    pub supply_nominal: Option<f64>,
    /// Ratiometric correction: the supply voltage measured with the readings.
    #[arg(long, requires = "supply_nominal", value_parser = laserprof_cli::args::positive, allow_negative_numbers = true)]
    pub supply_measured: Option<f64>,
}

fn three(text: &str, what: &str) -> anyhow::Result<[f64; 3]> {
    let parts: Vec<f64> = text
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--{what} '{text}': expected a number or 'x,y,z'"))?;
    match parts.as_slice() {
        [v] => Ok([*v; 3]),
        [x, y, z] => Ok([*x, *y, *z]),
        _ => bail!("--{what} '{text}': expected one value or three (x,y,z)"),
    }
}

impl ReadingArgs {
    /// The reading setup these arguments describe.
    pub fn setup(&self) -> anyhow::Result<ReadingSetup> {
        let ratiometric = match (self.supply_nominal, self.supply_measured) {
            (Some(n), Some(m)) => Some(Ratiometric {
                nominal_supply_v: n,
                measured_supply_v: m,
            }),
            _ => None,
        };
        let normalisation = Normalisation::new(
            three(&self.vmin, "vmin")?,
            three(&self.vmax, "vmax")?,
            ratiometric,
        )?;
        let unit = match self.unit {
            UnitArg::Volts => ReadingUnit::Volts,
            UnitArg::Counts => ReadingUnit::Counts,
        };
        Ok(ReadingSetup {
            unit,
            normalisation,
        })
    }
}

/// Averages every sample of a file as one static window (normalised).
pub fn static_window(path: &Path, setup: &ReadingSetup) -> anyhow::Result<StaticPose> {
    let samples = read_readings_csv(path, setup.unit)?;
    let label = path.display().to_string();
    Ok(average_window(&samples, &label, &setup.normalisation)?)
}

/// The alignment from a level file and optional tilted references.
pub struct AlignmentInputs<'a> {
    /// The level reading file.
    pub level: &'a Path,
    /// Reference files at known tilts.
    pub references: &'a [PathBuf],
    /// The tilt of each reference, deg.
    pub tilts_deg: &'a [f64],
    /// The axis of each reference's tilt (one value applies to all).
    pub axes: &'a [AxisArg],
}

/// The axis of a reference tilt.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum AxisArg {
    /// Roll about the robot's x axis.
    X,
    /// Pitch about the robot's y axis.
    Y,
}

/// Computes the level or Wahba alignment from files.
pub fn alignment_from_files(
    inputs: &AlignmentInputs<'_>,
    setup: &ReadingSetup,
    cal: Option<&Calibration>,
) -> anyhow::Result<Alignment> {
    let level = static_window(inputs.level, setup)?;
    if inputs.references.is_empty() {
        return align_level(&level.specific_force(cal))
            .with_context(|| format!("aligning from {}", inputs.level.display()));
    }
    if inputs.tilts_deg.len() != inputs.references.len() {
        bail!(
            "{} --reference files but {} --tilt-deg values: give one tilt per reference",
            inputs.references.len(),
            inputs.tilts_deg.len()
        );
    }
    if !(inputs.axes.len() == 1 || inputs.axes.len() == inputs.references.len()) {
        bail!("give one --axis for all references or one per reference");
    }
    let mut refs = vec![Reference::from_window(&level, cal, Vector3::z())];
    for (i, path) in inputs.references.iter().enumerate() {
        let pose = static_window(path, setup)?;
        let axis = match inputs.axes[if inputs.axes.len() == 1 { 0 } else { i }] {
            AxisArg::X => TiltAxis::X,
            AxisArg::Y => TiltAxis::Y,
        };
        let tilt = inputs.tilts_deg[i];
        if !tilt.is_finite() {
            bail!("--tilt-deg {tilt} is not a finite angle");
        }
        refs.push(Reference::from_window(
            &pose,
            cal,
            reference_direction(tilt.to_radians(), axis),
        ));
    }
    Ok(align_references(&refs)?)
}

/// The table formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// Aligned text for people.
    Text,
    /// JSON.
    Json,
    /// CSV with a header row.
    Csv,
}

/// Renders a [`nalgebra::Matrix3`]-like row array for text output.
pub fn matrix_text(m: &[[f64; 3]; 3]) -> String {
    m.iter()
        .map(|r| format!("  [{:>11.7}, {:>11.7}, {:>11.7}]", r[0], r[1], r[2]))
        .collect::<Vec<_>>()
        .join("\n")
}
