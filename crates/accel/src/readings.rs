//! Accelerometer readings: the CSV format, the unit check, the dissertation's normalisation (Eq.
//! 6.3) with an optional ratiometric correction, and averaging of static windows.

use std::path::Path;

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
/// index. `source_name` names the input in error messages.
///
/// # Errors
/// [`AccelError::Parse`] for a missing, non-numeric or non-finite value (naming line and
/// column) or a missing column; [`AccelError::WrongUnit`] when volts exceed
/// [`MAX_PLAUSIBLE_VOLTS`] or counts are not whole numbers; [`AccelError::TooFew`] for a file
/// with no samples.
pub fn parse_readings_csv(text: &str, source_name: &str, unit: ReadingUnit) -> Result<Vec<Sample>> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let parse_err = |line: u64, column: &str, message: String| AccelError::Parse {
        source_name: source_name.to_string(),
        line,
        column: column.to_string(),
        message,
    };
    let mut layout: Option<Layout> = None;
    let mut samples = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| {
            let line = e.position().map_or(0, csv::Position::line);
            parse_err(line, "-", format!("unreadable CSV record: {e}"))
        })?;
        let line = record.position().map_or(0, csv::Position::line);
        if record.iter().all(str::is_empty) {
            continue;
        }
        let current = match &layout {
            Some(l) => l.clone(),
            None => {
                let first_is_numeric = record.iter().all(|f| f.parse::<f64>().is_ok());
                let l = if first_is_numeric {
                    Layout::headerless(record.len()).ok_or_else(|| {
                        parse_err(
                            line,
                            "-",
                            format!(
                                "{} columns without a header: expected 3 (vx,vy,vz) or 4 (t,vx,vy,vz)",
                                record.len()
                            ),
                        )
                    })?
                } else {
                    let l = Layout::from_header(&record)
                        .map_err(|missing| parse_err(line, missing, "missing column: expected a header with vx,vy,vz (or ai0,ai1,ai2) and optional t, pose".into()))?;
                    layout = Some(l);
                    continue;
                };
                layout = Some(l.clone());
                l
            }
        };
        let field = |idx: usize, name: &str| -> Result<f64> {
            let raw = record.get(idx).unwrap_or("");
            if raw.is_empty() {
                return Err(parse_err(
                    line,
                    name,
                    "missing value: expected a number".into(),
                ));
            }
            let x: f64 = raw
                .parse()
                .map_err(|_| parse_err(line, name, format!("'{raw}' is not a number")))?;
            if !x.is_finite() {
                return Err(parse_err(
                    line,
                    name,
                    format!("'{raw}' is not a finite number"),
                ));
            }
            Ok(x)
        };
        let t = match current.t {
            Some(i) => field(i, "t")?,
            None => samples.len() as f64,
        };
        let v = Vector3::new(
            field(current.v[0], current.names[0])?,
            field(current.v[1], current.names[1])?,
            field(current.v[2], current.names[2])?,
        );
        check_unit(&v, unit, source_name, line)?;
        let pose = match current.pose {
            Some(i) => {
                let label = record.get(i).unwrap_or("");
                if label.is_empty() {
                    return Err(parse_err(line, "pose", "missing pose label".into()));
                }
                Some(label.to_string())
            }
            None => None,
        };
        samples.push(Sample { t, v, pose, line });
    }
    if samples.is_empty() {
        return Err(AccelError::TooFew {
            what: format!("samples in {source_name}"),
            got: 0,
            need: 1,
        });
    }
    Ok(samples)
}

/// Reads and parses a readings CSV file (see [`parse_readings_csv`]).
///
/// # Errors
/// [`AccelError::Io`] when the file cannot be read, else as [`parse_readings_csv`].
pub fn read_readings_csv(path: &Path, unit: ReadingUnit) -> Result<Vec<Sample>> {
    let text = std::fs::read_to_string(path).map_err(|source| AccelError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_readings_csv(&text, &path.display().to_string(), unit)
}

#[derive(Debug, Clone)]
struct Layout {
    t: Option<usize>,
    v: [usize; 3],
    names: [&'static str; 3],
    pose: Option<usize>,
}

impl Layout {
    fn headerless(columns: usize) -> Option<Self> {
        let names = ["vx", "vy", "vz"];
        match columns {
            3 => Some(Self {
                t: None,
                v: [0, 1, 2],
                names,
                pose: None,
            }),
            4 => Some(Self {
                t: Some(0),
                v: [1, 2, 3],
                names,
                pose: None,
            }),
            _ => None,
        }
    }

    /// The layout named by a header row; `Err` carries the first missing column's name.
    fn from_header(record: &csv::StringRecord) -> std::result::Result<Self, &'static str> {
        let find = |names: &[&str]| {
            record
                .iter()
                .position(|h| names.iter().any(|n| h.eq_ignore_ascii_case(n)))
        };
        let vx = find(&["vx", "ai0", "voutx"]).ok_or("vx")?;
        let vy = find(&["vy", "ai1", "vouty"]).ok_or("vy")?;
        let vz = find(&["vz", "ai2", "voutz"]).ok_or("vz")?;
        Ok(Self {
            t: find(&["t", "time", "t_s"]),
            v: [vx, vy, vz],
            names: ["vx", "vy", "vz"],
            pose: find(&["pose"]),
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
        assert!(parse_readings_csv("1,2\n", "a", ReadingUnit::Volts).is_err());
    }

    #[test]
    fn nan_missing_and_garbage_name_line_and_column() {
        let text = "t,vx,vy,vz\n0,1,2,3\n1,1,NaN,3\n";
        let e = parse_readings_csv(text, "r.csv", ReadingUnit::Volts).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("r.csv") && msg.contains("line 3") && msg.contains("'vy'"),
            "{msg}"
        );
        let e =
            parse_readings_csv("t,vx,vy,vz\n0,1,,3\n", "r.csv", ReadingUnit::Volts).unwrap_err();
        assert!(e.to_string().contains("missing value"), "{e}");
        let e = parse_readings_csv("t,vx,vy,vz\n0,1,2\n", "r.csv", ReadingUnit::Volts).unwrap_err();
        assert!(e.to_string().contains("'vz'"), "{e}");
        let e =
            parse_readings_csv("t,vx,vy,vz\n0,1,abc,3\n", "r.csv", ReadingUnit::Volts).unwrap_err();
        assert!(e.to_string().contains("'abc' is not a number"), "{e}");
        let e = parse_readings_csv("t,vx,vq\n0,1,2\n", "r.csv", ReadingUnit::Volts).unwrap_err();
        assert!(e.to_string().contains("missing column"), "{e}");
        let e = parse_readings_csv("t,vx,vy,vz\n", "r.csv", ReadingUnit::Volts).unwrap_err();
        assert!(matches!(e, AccelError::TooFew { .. }), "{e}");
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
