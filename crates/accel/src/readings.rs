//! Accelerometer readings: the CSV format, the unit check, the dissertation's normalisation (Eq.
//! 6.3) with an optional ratiometric correction, and averaging of static windows.

use std::path::Path;

use laserprof_stats::text_table::{HeaderRow, InputLimits, TableFormat, TextTable, read_text_file};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::{AccelError, Result};

/// The unit the raw readings are in, as declared by the user.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ReadingUnit {
    /// Volts from the analog outputs (the dissertation's Voutx, Vouty, Voutz).
    Volts,
    /// Whole ADC counts (a 14-bit DAQ gives 0..16383 or -8192..8191).
    Counts,
}

impl ReadingUnit {
    /// The unit's name as written in files and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Volts => "volts",
            Self::Counts => "counts",
        }
    }
}

/// Largest magnitude accepted as a voltage: a DAQ input range is at most +/-10 V, so anything
/// beyond 30 "V" is a count (or garbage), not a voltage.
pub const MAX_PLAUSIBLE_VOLTS: f64 = 30.0;

/// One sample of the three analog channels.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Time in seconds (the sample index when the file has no `t` column).
    pub t: f64,
    /// The three channels (x, y, z) in the declared unit.
    pub v: Vector3<f64>,
    /// The pose label from a `pose` column, if the file has one.
    pub pose: Option<String>,
    /// The 1-based line of the sample in its file.
    pub line: u64,
}

/// Parses readings from CSV text.
///
/// Accepted layouts: a header naming `vx,vy,vz` (aliases `ai0,ai1,ai2`, the dissertation's three
/// DAQ analog inputs) with optional `t` and `pose` columns in any order; or no header, with three
/// columns `vx,vy,vz` or four columns `t,vx,vy,vz`. Without a `t` column, `t` is the sample
/// index. Lines starting with `#` are comments. The text is read strictly by
/// [`TextTable`] (distinct column names, every row as wide as the header). `source_name`
/// names the input in error messages.
///
/// # Errors
/// [`AccelError::Input`] for text past a limit, a duplicated or empty column name, a row of
/// the wrong width, a missing, non-numeric or non-finite value (naming line and column) or a
/// missing column; as [`samples_from_table`].
pub fn parse_readings_csv(text: &str, source_name: &str, unit: ReadingUnit) -> Result<Vec<Sample>> {
    let format = TableFormat::default()
        .with_header(HeaderRow::UnlessNumeric)
        .with_comments();
    samples_from_table(&TextTable::parse(text, source_name, &format)?, unit)
}

/// The samples of a readings table (see [`parse_readings_csv`] for its layouts); other
/// columns of the table are ignored.
///
/// # Errors
/// [`AccelError::Input`] for a missing column or a missing, non-numeric or non-finite value
/// (naming line and column); [`AccelError::WrongUnit`] when volts exceed
/// [`MAX_PLAUSIBLE_VOLTS`] or counts are not whole numbers; [`AccelError::TooFew`] for a table
/// with no samples.
pub fn samples_from_table(table: &TextTable, unit: ReadingUnit) -> Result<Vec<Sample>> {
    let layout = Layout::of(table)?;
    let mut samples = Vec::with_capacity(table.rows().len());
    for row in table.rows() {
        let t = match layout.t {
            Some(i) => table.number(row, i)?,
            None => samples.len() as f64,
        };
        let v = Vector3::new(
            table.number(row, layout.v[0])?,
            table.number(row, layout.v[1])?,
            table.number(row, layout.v[2])?,
        );
        check_unit(&v, unit, table.source_name(), row.line)?;
        let pose = match layout.pose {
            Some(i) if row.cell(i).is_empty() => {
                return Err(table.cell_error(row, i, "missing pose label").into());
            }
            Some(i) => Some(row.cell(i).to_string()),
            None => None,
        };
        samples.push(Sample {
            t,
            v,
            pose,
            line: row.line,
        });
    }
    if samples.is_empty() {
        return Err(AccelError::TooFew {
            what: format!("samples in {}", table.source_name()),
            got: 0,
            need: 1,
        });
    }
    Ok(samples)
}

/// Reads and parses a readings CSV file (see [`parse_readings_csv`]) within the default
/// [`InputLimits`].
///
/// # Errors
/// [`AccelError::Input`] when the file cannot be read, passes a limit or is not text, else as
/// [`parse_readings_csv`].
pub fn read_readings_csv(path: &Path, unit: ReadingUnit) -> Result<Vec<Sample>> {
    let text = read_text_file(path, &InputLimits::default())?;
    parse_readings_csv(&text, &path.display().to_string(), unit)
}

/// Where the channels, the time and the pose label are in a table.
#[derive(Debug, Clone)]
struct Layout {
    t: Option<usize>,
    v: [usize; 3],
    pose: Option<usize>,
}

impl Layout {
    fn of(table: &TextTable) -> Result<Self> {
        if table.header_line().is_some() {
            return Self::from_header(table.headers())
                .map_err(|message| table.header_error(message).into());
        }
        let columns = table.headers().len();
        match columns {
            // An empty table: no columns to lay out, and no samples.
            0 | 3 => Ok(Self {
                t: None,
                v: [0, 1, 2],
                pose: None,
            }),
            4 => Ok(Self {
                t: Some(0),
                v: [1, 2, 3],
                pose: None,
            }),
            _ => Err(table
                .header_error(format!(
                    "{columns} columns without a header: expected 3 (vx,vy,vz) or 4 (t,vx,vy,vz)"
                ))
                .into()),
        }
    }

    /// The layout named by a header row, or what is wrong with it: a missing channel, or
    /// two columns (aliases) for one.
    fn from_header(headers: &[String]) -> std::result::Result<Self, String> {
        let find = |names: &[&str]| -> std::result::Result<Option<usize>, String> {
            let mut found = headers
                .iter()
                .enumerate()
                .filter(|(_, h)| names.iter().any(|n| h.eq_ignore_ascii_case(n)));
            match (found.next(), found.next()) {
                (Some((i, _)), None) => Ok(Some(i)),
                (None, _) => Ok(None),
                (Some((_, a)), Some((_, b))) => Err(format!(
                    "columns '{a}' and '{b}' both name {}: keep one",
                    names[0]
                )),
            }
        };
        let channel = |names: &[&str]| {
            find(names)?.ok_or_else(|| {
                format!(
                    "no '{}' column: expected a header with vx,vy,vz (or ai0,ai1,ai2) and optional t, pose",
                    names[0]
                )
            })
        };
        Ok(Self {
            t: find(&["t", "time", "t_s"])?,
            v: [
                channel(&["vx", "ai0", "voutx"])?,
                channel(&["vy", "ai1", "vouty"])?,
                channel(&["vz", "ai2", "voutz"])?,
            ],
            pose: find(&["pose"])?,
        })
    }
}

fn check_unit(v: &Vector3<f64>, unit: ReadingUnit, source_name: &str, line: u64) -> Result<()> {
    let wrong = |message: String| AccelError::WrongUnit {
        source_name: source_name.to_string(),
        line,
        message,
    };
    match unit {
        ReadingUnit::Volts => {
            if let Some(x) = v.iter().find(|x| x.abs() > MAX_PLAUSIBLE_VOLTS) {
                return Err(wrong(format!(
                    "{x} is not a plausible voltage (|v| > {MAX_PLAUSIBLE_VOLTS} V); these look like ADC counts: declare them with --unit counts"
                )));
            }
        }
        ReadingUnit::Counts => {
            if let Some(x) = v.iter().find(|x| (*x - x.round()).abs() > 1e-9) {
                return Err(wrong(format!(
                    "{x} is not a whole ADC count; these look like volts: declare them with --unit volts"
                )));
            }
        }
    }
    Ok(())
}

/// A ratiometric correction: the sensor's zero-g level and sensitivity both scale with its
/// supply, so a reading taken at `measured_supply_v` is scaled by
/// `nominal_supply_v / measured_supply_v` to what it would be at the nominal supply.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Ratiometric {
    /// The supply the normalisation limits (Vmin, Vmax) refer to, in volts.
    pub nominal_supply_v: f64,
    /// The supply measured while the readings were taken, in volts.
    pub measured_supply_v: f64,
}

/// The dissertation's normalisation (Eq. 6.3), `Vnorm = 2 (V - Vmin) / (Vmax - Vmin) - 1` per axis,
/// after an optional ratiometric correction. `Vmin`/`Vmax` are the outputs at -1 g and +1 g.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Normalisation {
    /// Per-axis output at -1 g (the seed: -1).
    pub vmin: [f64; 3],
    /// Per-axis output at +1 g (the seed: 1).
    pub vmax: [f64; 3],
    /// Optional supply correction applied before Eq. 6.3.
    pub ratiometric: Option<Ratiometric>,
}

impl Default for Normalisation {
    /// The dissertation's limits, Vmin = -1 and Vmax = 1 on every axis (so Eq. 6.3 is the
    /// identity).
    fn default() -> Self {
        Self {
            vmin: [-1.0; 3],
            vmax: [1.0; 3],
            ratiometric: None,
        }
    }
}

impl Normalisation {
    /// A normalisation with per-axis limits and an optional ratiometric correction.
    ///
    /// # Errors
    /// [`AccelError::InvalidParameter`] when a limit is not finite, `Vmax == Vmin` on an axis,
    /// or a supply voltage is not finite and positive.
    pub fn new(vmin: [f64; 3], vmax: [f64; 3], ratiometric: Option<Ratiometric>) -> Result<Self> {
        for axis in 0..3 {
            let (lo, hi) = (vmin[axis], vmax[axis]);
            if !lo.is_finite()
                || !hi.is_finite()
                || (hi - lo).abs() < f64::EPSILON * hi.abs().max(1.0)
            {
                return Err(AccelError::InvalidParameter(format!(
                    "axis {}: Vmin = {lo} and Vmax = {hi} must be finite and different",
                    AXIS_NAMES[axis]
                )));
            }
        }
        if let Some(r) = ratiometric {
            for (name, x) in [
                ("nominal", r.nominal_supply_v),
                ("measured", r.measured_supply_v),
            ] {
                if !(x.is_finite() && x > 0.0) {
                    return Err(AccelError::InvalidParameter(format!(
                        "the {name} supply voltage {x} must be finite and positive"
                    )));
                }
            }
        }
        Ok(Self {
            vmin,
            vmax,
            ratiometric,
        })
    }

    /// The per-axis derivative of the normalised reading by the raw reading (the map is
    /// linear, so this is its diagonal matrix).
    pub fn gain(&self) -> Vector3<f64> {
        let ratio = self
            .ratiometric
            .map_or(1.0, |r| r.nominal_supply_v / r.measured_supply_v);
        Vector3::from_fn(|i, _| 2.0 * ratio / (self.vmax[i] - self.vmin[i]))
    }

    /// Applies the ratiometric correction and Eq. 6.3 to a raw reading.
    pub fn apply(&self, v: &Vector3<f64>) -> Vector3<f64> {
        let ratio = self
            .ratiometric
            .map_or(1.0, |r| r.nominal_supply_v / r.measured_supply_v);
        Vector3::from_fn(|i, _| {
            2.0 * (v[i] * ratio - self.vmin[i]) / (self.vmax[i] - self.vmin[i]) - 1.0
        })
    }
}

/// The axis names used in messages and parameter names.
pub const AXIS_NAMES: [&str; 3] = ["x", "y", "z"];

/// A static window of samples reduced to its mean and per-axis standard deviation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StaticPose {
    /// The pose's label (from the `pose` column, or `interval-N` for detected intervals).
    pub label: String,
    /// Time of the first sample, s.
    pub t_start: f64,
    /// Time of the last sample, s.
    pub t_end: f64,
    /// Number of samples averaged.
    pub n: usize,
    /// Mean reading per axis (in the unit the samples were in when averaged).
    pub mean: [f64; 3],
    /// Sample standard deviation per axis (n - 1 denominator).
    pub sd: [f64; 3],
}

impl StaticPose {
    /// The mean as a vector.
    pub fn mean_vector(&self) -> Vector3<f64> {
        Vector3::from(self.mean)
    }

    /// The standard error of the mean per axis, `sd / sqrt(n)`.
    pub fn standard_error(&self) -> Vector3<f64> {
        Vector3::from(self.sd) / (self.n as f64).sqrt()
    }
}

/// Averages a window of samples, after normalising each with `norm`.
///
/// # Errors
/// [`AccelError::TooFew`] with fewer than two samples (no standard deviation).
pub fn average_window(samples: &[Sample], label: &str, norm: &Normalisation) -> Result<StaticPose> {
    if samples.len() < 2 {
        return Err(AccelError::TooFew {
            what: format!("samples in static window '{label}'"),
            got: samples.len(),
            need: 2,
        });
    }
    let normalised: Vec<Vector3<f64>> = samples.iter().map(|s| norm.apply(&s.v)).collect();
    let mut mean = [0.0; 3];
    let mut sd = [0.0; 3];
    for axis in 0..3 {
        let column: Vec<f64> = normalised.iter().map(|v| v[axis]).collect();
        let summary = laserprof_stats::Summary::of(&column).map_err(|e| {
            AccelError::InvalidParameter(format!(
                "static window '{label}', axis {}: {e}",
                AXIS_NAMES[axis]
            ))
        })?;
        mean[axis] = summary.mean;
        sd[axis] = summary.sd;
    }
    let (t_start, t_end) = (samples[0].t, samples[samples.len() - 1].t);
    Ok(StaticPose {
        label: label.to_string(),
        t_start,
        t_end,
        n: samples.len(),
        mean,
        sd,
    })
}

/// Groups samples by their `pose` label (in order of first appearance) and averages each group.
///
/// # Errors
/// [`AccelError::InvalidParameter`] when a sample has no pose label; as [`average_window`].
pub fn average_labelled_poses(samples: &[Sample], norm: &Normalisation) -> Result<Vec<StaticPose>> {
    let mut labels: Vec<&str> = Vec::new();
    for s in samples {
        let label = s.pose.as_deref().ok_or_else(|| {
            AccelError::InvalidParameter(format!("line {}: sample without a pose label", s.line))
        })?;
        if !labels.contains(&label) {
            labels.push(label);
        }
    }
    labels
        .iter()
        .map(|label| {
            let group: Vec<Sample> = samples
                .iter()
                .filter(|s| s.pose.as_deref() == Some(label))
                .cloned()
                .collect();
            average_window(&group, label, norm)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_in_any_order_with_pose_and_aliases() {
        let text = "pose,ai2,ai0,ai1,t\nA,0.9,0.1,0.2,0.0\nA,1.1,0.3,0.4,0.5\n";
        let s = parse_readings_csv(text, "x.csv", ReadingUnit::Volts).unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(s[1].v, Vector3::new(0.3, 0.4, 1.1));
        assert_eq!(s[1].t, 0.5);
        assert_eq!(s[0].pose.as_deref(), Some("A"));
        assert_eq!(s[1].line, 3);
    }

    #[test]
    fn headerless_three_and_four_columns() {
        let s = parse_readings_csv("1,2,3\n4,5,6\n", "a", ReadingUnit::Volts).unwrap();
        assert_eq!(s[1].t, 1.0);
        assert_eq!(s[1].v.z, 6.0);
        let s = parse_readings_csv("0.5,1,2,3\n", "a", ReadingUnit::Volts).unwrap();
        assert_eq!(s[0].t, 0.5);
        let e = parse_readings_csv("1,2\n", "a", ReadingUnit::Volts).unwrap_err();
        assert_eq!(
            e.to_string(),
            "a: 2 columns without a header: expected 3 (vx,vy,vz) or 4 (t,vx,vy,vz)"
        );
    }

    #[test]
    fn nan_missing_and_garbage_name_line_and_column() {
        let message = |text: &str| {
            parse_readings_csv(text, "r.csv", ReadingUnit::Volts)
                .unwrap_err()
                .to_string()
        };
        assert_eq!(
            message("t,vx,vy,vz\n0,1,2,3\n1,1,NaN,3\n"),
            "r.csv:3: column 3 'vy': 'NaN' is not a finite number"
        );
        assert_eq!(
            message("t,vx,vy,vz\n0,1,,3\n"),
            "r.csv:2: column 3 'vy': empty cell; expected a number"
        );
        assert_eq!(
            message("t,vx,vy,vz\n0,1,abc,3\n"),
            "r.csv:2: column 3 'vy': 'abc' is not a number"
        );
        assert_eq!(
            message("t,vx,vy,vz\n0,1,2,inf\n"),
            "r.csv:2: column 4 'vz': 'inf' is not a finite number"
        );
        let e = parse_readings_csv("t,vx,vy,vz\n", "r.csv", ReadingUnit::Volts).unwrap_err();
        assert!(matches!(e, AccelError::TooFew { .. }), "{e}");
    }

    #[test]
    fn a_missing_channel_column_is_named() {
        let e = parse_readings_csv("t,vx,vq\n0,1,2\n", "r.csv", ReadingUnit::Volts).unwrap_err();
        assert_eq!(
            e.to_string(),
            "r.csv:1: no 'vy' column: expected a header with vx,vy,vz (or ai0,ai1,ai2) and optional t, pose"
        );
    }

    #[test]
    fn a_row_with_a_missing_cell_is_refused() {
        let e = parse_readings_csv("t,vx,vy,vz\n0,1,2\n", "r.csv", ReadingUnit::Volts).unwrap_err();
        assert_eq!(
            e.to_string(),
            "r.csv:2: column 4 'vz': missing cell: the row has 3 cells, the table 4 columns"
        );
    }

    #[test]
    fn a_row_with_an_extra_cell_is_refused() {
        let e = parse_readings_csv("1,2,3\n4,5,6,7\n", "r.csv", ReadingUnit::Volts).unwrap_err();
        assert_eq!(
            e.to_string(),
            "r.csv:2: column 4: extra cell: the row has 4 cells, the table 3 columns"
        );
    }

    #[test]
    fn a_duplicated_column_is_refused() {
        let e = parse_readings_csv("t,vx,vy,vz,VX\n0,1,2,3,4\n", "r.csv", ReadingUnit::Volts)
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "r.csv:1: column 5 'VX': duplicated column name (also column 2)"
        );
    }

    #[test]
    fn two_aliases_of_one_channel_are_refused() {
        let e =
            parse_readings_csv("vx,ai0,vy,vz\n0,1,2,3\n", "r.csv", ReadingUnit::Volts).unwrap_err();
        assert_eq!(
            e.to_string(),
            "r.csv:1: columns 'vx' and 'ai0' both name vx: keep one"
        );
    }

    #[test]
    fn an_empty_column_name_is_refused() {
        let e =
            parse_readings_csv("t,vx,vy,vz,\n0,1,2,3,\n", "r.csv", ReadingUnit::Volts).unwrap_err();
        assert_eq!(e.to_string(), "r.csv:1: column 5: empty column name");
    }

    #[test]
    fn a_binary_readings_file_is_not_text() {
        let e = parse_readings_csv("t,vx,vy,vz\n\0\0\0", "r.csv", ReadingUnit::Volts).unwrap_err();
        assert_eq!(
            e.to_string(),
            "r.csv: not a text/CSV file (it holds NUL bytes)"
        );
    }

    #[test]
    fn wrong_unit_is_caught_both_ways() {
        let counts = "t,vx,vy,vz\n0,8191,8200,12000\n";
        let e = parse_readings_csv(counts, "c.csv", ReadingUnit::Volts).unwrap_err();
        assert!(e.to_string().contains("--unit counts"), "{e}");
        assert!(parse_readings_csv(counts, "c.csv", ReadingUnit::Counts).is_ok());
        let volts = "t,vx,vy,vz\n0,1.65,1.64,2.31\n";
        let e = parse_readings_csv(volts, "v.csv", ReadingUnit::Counts).unwrap_err();
        assert!(e.to_string().contains("--unit volts"), "{e}");
    }

    #[test]
    fn normalisation_is_eq_6_3_and_the_seed_default_is_identity() {
        let v = Vector3::new(0.3, -0.7, 0.98);
        assert!((Normalisation::default().apply(&v) - v).norm() < 1e-15);
        let n = Normalisation::new([0.99, 1.0, 1.01], [2.31, 2.3, 2.29], None).unwrap();
        let out = n.apply(&Vector3::new(2.31, 1.0, 1.65));
        assert!((out.x - 1.0).abs() < 1e-12 && (out.y + 1.0).abs() < 1e-12);
        assert!((out.z - (2.0 * (1.65 - 1.01) / 1.28 - 1.0)).abs() < 1e-12);
        // Ratiometric: at a 5 % high supply every output is 5 % high; the correction undoes it.
        let r = Ratiometric {
            nominal_supply_v: 3.3,
            measured_supply_v: 3.465,
        };
        let nr = Normalisation::new([0.99, 1.0, 1.01], [2.31, 2.3, 2.29], Some(r)).unwrap();
        let high = Vector3::new(2.31, 1.0, 1.65) * 1.05;
        assert!((nr.apply(&high) - out).norm() < 1e-12);
        assert!(Normalisation::new([1.0; 3], [1.0; 3], None).is_err());
    }

    #[test]
    fn averaging_gives_mean_and_sample_sd() {
        let text = "pose,t,vx,vy,vz\nA,0,1,2,3\nA,1,3,2,3\nB,2,0,0,1\nB,3,0,0,-1\n";
        let s = parse_readings_csv(text, "p", ReadingUnit::Volts).unwrap();
        let poses = average_labelled_poses(&s, &Normalisation::default()).unwrap();
        assert_eq!(poses.len(), 2);
        assert_eq!(poses[0].mean, [2.0, 2.0, 3.0]);
        assert!((poses[0].sd[0] - 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(poses[1].mean[2], 0.0);
        assert_eq!((poses[1].t_start, poses[1].t_end), (2.0, 3.0));
    }
}
