//! Scan records: the seed's raw data file (Table 6.1), the seed's image names (6.2.4), and the
//! formatted scan-point CSV of this crate (one row per measured point, after repair).
//!
//! # The raw data file (seed Table 6.1)
//! Three header lines, a column-name line, then one record per angular stop and head:
//!
//! ```text
//! C:\Data Collection\36in scan set2 raw.csv
//! 10/26/2006,08:28:,PM
//! Image file type:,PNG
//! Stop #,Front/Rear,Angular Stop,Distance Traveled,Roll Angle,Pitch Angle,Tactile Probe Measurement
//! 1,F,0,5.74E-01,-1.13E+00,-2.54E-01,9.94E-01
//! 1,R,0,5.74E-01,-1.13E+00,-2.54E-01,9.00E-01
//! ```
//!
//! `Distance Traveled` is the increment logged by the axial encoder since the previous stop,
//! inches; `Roll Angle` and `Pitch Angle` are the accelerometer's, degrees; the tactile probe
//! measurement is the rack travel, inches (a logged zero, or an empty cell, is a missed reading).
//!
//! # Image names (seed 6.2.4)
//! `{stop}{F|R}{B|L}{angular stop}.{bmp|jpg|png}`, e.g. `12FL37.png`: stop 12, front camera,
//! laser image, angular stop 37. Digits may be zero-padded when parsed.
//!
//! # The scan-point CSV (ours)
//! Header `stop,head,angular_stop,angle_deg,distance_in,roll_deg,pitch_deg,source,radius_in,status,defect`:
//! one row per point of every ring; `head` is `F` or `R`; `source` is `laser` or `tactile`;
//! `radius_in` is the radius from the head's point of measurement (P or Q) after repair (empty
//! when it could not be repaired); `status` is `measured`, `repaired_ring`,
//! `repaired_adjacent` or `unrepaired`; `defect` is empty, `missing`, `zero` or `outlier`.

use std::collections::HashMap;
use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::repair::{Defect, PointStatus};
use crate::ring::Head;

/// The seed's letters for the heads (`F` front, `R` rear), on the crate's [`Head`].
impl Head {
    /// Both heads, front first (the order of the seed's records).
    pub const BOTH: [Head; 2] = [Head::Front, Head::Rear];

    /// The seed's letter: `F` or `R`.
    pub fn letter(self) -> char {
        match self {
            Self::Front => 'F',
            Self::Rear => 'R',
        }
    }

    /// The head of a letter (`F`/`R`, either case).
    pub fn from_letter(c: char) -> Option<Self> {
        match c.to_ascii_uppercase() {
            'F' => Some(Self::Front),
            'R' => Some(Self::Rear),
            _ => None,
        }
    }

    /// A lowercase word for file names and reports.
    pub fn word(self) -> &'static str {
        match self {
            Self::Front => "front",
            Self::Rear => "rear",
        }
    }
}

/// Serialises a [`Head`] as its seed letter in CSV files.
mod head_letter {
    use serde::{Deserialize, Deserializer, Serializer};

    use crate::ring::Head;

    pub fn serialize<S: Serializer>(head: &Head, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_char(head.letter())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Head, D::Error> {
        let text = String::deserialize(d)?;
        let mut chars = text.trim().chars();
        match (chars.next(), chars.next()) {
            (Some(c), None) => Head::from_letter(c),
            _ => None,
        }
        .ok_or_else(|| {
            serde::de::Error::custom(format!("head '{text}': expected F (front) or R (rear)"))
        })
    }
}

/// Which illumination an image was taken with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Light {
    /// The halogen backlight (letter `B`).
    Backlight,
    /// The line laser (letter `L`).
    Laser,
}

impl Light {
    /// The seed's letter.
    pub fn letter(self) -> char {
        match self {
            Self::Backlight => 'B',
            Self::Laser => 'L',
        }
    }
}

/// An image file type the seed's software could write.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ImageType {
    /// Windows bitmap.
    Bmp,
    /// JPEG.
    Jpg,
    /// PNG.
    Png,
}

impl ImageType {
    /// The file extension, lowercase, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            Self::Bmp => "bmp",
            Self::Jpg => "jpg",
            Self::Png => "png",
        }
    }

    /// The type named by an extension or by the raw file's `Image file type:` cell
    /// (`PNG`, `.png`, `jpeg`, ...).
    pub fn from_name(name: &str) -> Option<Self> {
        match name
            .trim()
            .trim_start_matches('.')
            .to_ascii_lowercase()
            .as_str()
        {
            "bmp" => Some(Self::Bmp),
            "jpg" | "jpeg" => Some(Self::Jpg),
            "png" => Some(Self::Png),
            _ => None,
        }
    }
}

/// The name of one scan image (seed 6.2.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ImageName {
    /// Robot stop number (1-based in the seed).
    pub stop: u32,
    /// Front or rear camera.
    pub head: Head,
    /// Backlight or laser.
    pub light: Light,
    /// Stepper angular stop (0-based).
    pub angular_stop: u32,
    /// File type.
    pub image_type: ImageType,
}

impl fmt::Display for ImageName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}{}{}{}.{}",
            self.stop,
            self.head.letter(),
            self.light.letter(),
            self.angular_stop,
            self.image_type.extension()
        )
    }
}

impl FromStr for ImageName {
    type Err = Error;

    fn from_str(name: &str) -> Result<Self, Error> {
        let bad = |message: String| Error::ImageName {
            name: name.to_string(),
            message,
        };
        let (stem, ext) = name
            .rsplit_once('.')
            .ok_or_else(|| bad("no extension: expected e.g. 12FL37.png".into()))?;
        let image_type = ImageType::from_name(ext)
            .ok_or_else(|| bad(format!("extension '{ext}' is not bmp, jpg or png")))?;
        let digits_end = stem
            .find(|c: char| !c.is_ascii_digit())
            .unwrap_or(stem.len());
        let stop: u32 = stem[..digits_end]
            .parse()
            .map_err(|_| bad("expected the stop number first".into()))?;
        let mut rest = stem[digits_end..].chars();
        let head_letter = rest
            .next()
            .ok_or_else(|| bad("expected F or R after the stop number".into()))?;
        let head = Head::from_letter(head_letter).ok_or_else(|| {
            bad(format!(
                "unknown head letter '{head_letter}': expected F (front) or R (rear)"
            ))
        })?;
        let light = match rest.next().map(|c| c.to_ascii_uppercase()) {
            Some('B') => Light::Backlight,
            Some('L') => Light::Laser,
            other => {
                return Err(bad(format!(
                    "expected B (backlight) or L (laser) after the head letter, found {}",
                    other.map_or("nothing".to_string(), |c| format!("'{c}'"))
                )));
            }
        };
        let tail: String = rest.collect();
        let angular_stop: u32 = tail
            .parse()
            .map_err(|_| bad(format!("angular stop '{tail}' is not a whole number")))?;
        Ok(Self {
            stop,
            head,
            light,
            angular_stop,
            image_type,
        })
    }
}

/// The three header lines of a raw data file.
#[derive(Debug, Clone, PartialEq)]
pub struct RawHeader {
    /// The file name and path the robot wrote (first line).
    pub path: String,
    /// The date and time as written (second line, its cells joined by spaces).
    pub date_time: String,
    /// The image file type (third line).
    pub image_type: ImageType,
}

/// One record of a raw data file: one head at one angular stop of one robot stop.
#[derive(Debug, Clone, PartialEq)]
pub struct RawRecord {
    /// 1-based line number in the file it was read from (0 when made in memory).
    pub line: usize,
    /// Robot stop number.
    pub stop: u32,
    /// Front or rear head.
    pub head: Head,
    /// Stepper angular stop (0-based).
    pub angular_stop: u32,
    /// Distance travelled since the previous stop, inches.
    pub distance_traveled_in: f64,
    /// Robot roll from the accelerometer, degrees.
    pub roll_deg: f64,
    /// Robot pitch from the accelerometer, degrees.
    pub pitch_deg: f64,
    /// Tactile probe rack travel, inches; `None` when the cell is empty.
    pub tactile_in: Option<f64>,
}

/// A whole raw data file.
#[derive(Debug, Clone, PartialEq)]
pub struct RawScan {
    /// The header lines.
    pub header: RawHeader,
    /// The records in file order.
    pub records: Vec<RawRecord>,
}

/// The column names of the seed's record table, in order.
pub const RAW_COLUMNS: [&str; 7] = [
    "Stop #",
    "Front/Rear",
    "Angular Stop",
    "Distance Traveled",
    "Roll Angle",
    "Pitch Angle",
    "Tactile Probe Measurement",
];

fn squash(s: &str) -> String {
    s.chars()
        .filter(|c| !c.is_whitespace())
        .flat_map(char::to_lowercase)
        .collect()
}

/// Parses a raw data file (seed Table 6.1). `file` names it in error messages.
///
/// # Errors
/// [`Error::ScanFile`] naming the line (and column) of the first problem: a missing header
/// line, an unknown image type, wrong column names, a cell that is not a number, an unknown
/// head letter, a non-finite value, or no records at all.
pub fn parse_raw_scan(text: &str, file: &str) -> Result<RawScan, Error> {
    let err = |line: usize, message: String| Error::ScanFile {
        file: file.to_string(),
        line,
        message,
    };
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(text.as_bytes());
    let mut rows = reader.records();
    let mut next_row = |what: &str| -> Result<(usize, csv::StringRecord), Error> {
        match rows.next() {
            Some(Ok(r)) => {
                let line = r.position().map_or(0, |p| p.line() as usize);
                Ok((line, r))
            }
            Some(Err(e)) => Err(err(
                e.position().map_or(0, |p| p.line() as usize),
                format!("not CSV: {e}"),
            )),
            None => Err(err(0, format!("file ends before the {what}"))),
        }
    };
    let (_, path_row) = next_row("path line (line 1)")?;
    let path = path_row
        .iter()
        .collect::<Vec<_>>()
        .join(",")
        .trim()
        .to_string();
    let (_, date_row) = next_row("date/time line (line 2)")?;
    let date_time = date_row
        .iter()
        .map(str::trim)
        .filter(|c| !c.is_empty())
        .collect::<Vec<_>>()
        .join(" ");
    let (line, type_row) = next_row("image type line (line 3)")?;
    let label = type_row.get(0).unwrap_or("");
    if !squash(label).starts_with("imagefiletype") {
        return Err(err(
            line,
            format!("expected 'Image file type:', found '{label}'"),
        ));
    }
    let type_cell = type_row.get(1).unwrap_or("");
    let image_type = ImageType::from_name(type_cell).ok_or_else(|| {
        err(
            line,
            format!("image file type '{type_cell}' is not BMP, JPG or PNG"),
        )
    })?;
    let (line, names) = next_row("column-name line (line 4)")?;
    for (i, expected) in RAW_COLUMNS.iter().enumerate() {
        let found = names.get(i).unwrap_or("");
        if squash(found) != squash(expected) {
            return Err(err(
                line,
                format!("column {} is '{found}': expected '{expected}'", i + 1),
            ));
        }
    }
    let mut records = Vec::new();
    for row in rows {
        let row = row.map_err(|e| {
            err(
                e.position().map_or(0, |p| p.line() as usize),
                format!("not CSV: {e}"),
            )
        })?;
        let line = row.position().map_or(0, |p| p.line() as usize);
        if row.iter().all(|c| c.trim().is_empty()) {
            continue;
        }
        if row.len() < 6 {
            return Err(err(
                line,
                format!(
                    "{} cells: expected 7 ({})",
                    row.len(),
                    RAW_COLUMNS.join(", ")
                ),
            ));
        }
        let cell = |i: usize| row.get(i).unwrap_or("").trim();
        let col_err = |i: usize, what: &str| {
            err(
                line,
                format!(
                    "column {} ({}) is '{}': expected {what}",
                    i + 1,
                    RAW_COLUMNS[i],
                    cell(i)
                ),
            )
        };
        let number = |i: usize| -> Result<f64, Error> {
            let v: f64 = cell(i).parse().map_err(|_| col_err(i, "a number"))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(col_err(i, "a finite number"))
            }
        };
        let stop: u32 = cell(0)
            .parse()
            .map_err(|_| col_err(0, "a whole stop number"))?;
        let head_cell = cell(1);
        let mut chars = head_cell.chars();
        let head = match (chars.next(), chars.next()) {
            (Some(c), None) => Head::from_letter(c),
            _ => None,
        }
        .ok_or_else(|| col_err(1, "F (front) or R (rear)"))?;
        let angular_stop: u32 = cell(2)
            .parse()
            .map_err(|_| col_err(2, "a whole angular stop number"))?;
        let tactile_in = if cell(6).is_empty() {
            None
        } else {
            Some(number(6)?)
        };
        records.push(RawRecord {
            line,
            stop,
            head,
            angular_stop,
            distance_traveled_in: number(3)?,
            roll_deg: number(4)?,
            pitch_deg: number(5)?,
            tactile_in,
        });
    }
    if records.is_empty() {
        return Err(err(line, "no records after the column-name line".into()));
    }
    Ok(RawScan {
        header: RawHeader {
            path,
            date_time,
            image_type,
        },
        records,
    })
}

/// Writes a raw data file in the seed's layout (numbers in the seed's `5.74E-01` style with
/// full precision so that parsing gives the same values back).
pub fn write_raw_scan(scan: &RawScan) -> String {
    let mut out = String::new();
    let h = &scan.header;
    out.push_str(&csv_cell(&h.path));
    out.push('\n');
    out.push_str(&csv_cell(&h.date_time));
    out.push('\n');
    out.push_str("Image file type:,");
    out.push_str(&h.image_type.extension().to_ascii_uppercase());
    out.push('\n');
    out.push_str(&RAW_COLUMNS.join(","));
    out.push('\n');
    for r in &scan.records {
        let tactile = r.tactile_in.map_or(String::new(), sci);
        out.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            r.stop,
            r.head.letter(),
            r.angular_stop,
            sci(r.distance_traveled_in),
            sci(r.roll_deg),
            sci(r.pitch_deg),
            tactile
        ));
    }
    out
}

fn sci(v: f64) -> String {
    format!("{v:E}")
}

fn csv_cell(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The per-stop values of a scan, from its first record at each stop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StopInfo {
    /// Robot stop number.
    pub stop: u32,
    /// Distance travelled since the previous stop, inches.
    pub increment_in: f64,
    /// Cumulative distance from the start of the scan (seed 7.1.1 step 1), inches.
    pub distance_in: f64,
    /// Accelerometer roll, degrees.
    pub roll_deg: f64,
    /// Accelerometer pitch, degrees.
    pub pitch_deg: f64,
    /// Standard uncertainty of `roll_deg`, degrees, when the angles come from a calibrated
    /// accelerometer ([`crate::accel`]); `None` for the raw file's logged angles.
    #[serde(default)]
    pub u_roll_deg: Option<f64>,
    /// Standard uncertainty of `pitch_deg`, degrees (as `u_roll_deg`).
    #[serde(default)]
    pub u_pitch_deg: Option<f64>,
}

/// A raw scan checked and indexed: stops in order, each record at its (stop, head, angular
/// stop) slot.
#[derive(Debug, Clone)]
pub struct ScanLayout {
    /// One entry per stop, in scan order.
    pub stops: Vec<StopInfo>,
    /// Angular stops per ring (one more than the largest angular stop in the file, or the
    /// stepper's setting when given).
    pub stops_per_rev: u32,
    /// `slots[stop index][head][angular stop]`: index into the scan's records, or `None`
    /// when the file has no record there (a missing record, flagged downstream).
    pub slots: Vec<[Vec<Option<usize>>; 2]>,
}

fn head_index(head: Head) -> usize {
    match head {
        Head::Front => 0,
        Head::Rear => 1,
    }
}

impl ScanLayout {
    /// Checks a raw scan and indexes its records.
    ///
    /// `stops_per_rev` is the ring resolution; `None` takes one more than the largest angular
    /// stop in the file.
    ///
    /// # Errors
    /// [`Error::ScanFile`] naming the line when stops go backwards (out of order), when a
    /// (stop, head, angular stop) appears twice, when an angular stop is not below
    /// `stops_per_rev`, or when the distance, roll or pitch changes within one stop.
    pub fn new(scan: &RawScan, file: &str, stops_per_rev: Option<u32>) -> Result<Self, Error> {
        let err = |line: usize, message: String| Error::ScanFile {
            file: file.to_string(),
            line,
            message,
        };
        let max_angular = scan
            .records
            .iter()
            .map(|r| r.angular_stop)
            .max()
            .unwrap_or(0);
        let per_rev = stops_per_rev.unwrap_or(max_angular + 1);
        let mut stops: Vec<StopInfo> = Vec::new();
        let mut slots: Vec<[Vec<Option<usize>>; 2]> = Vec::new();
        let mut first_line: HashMap<(u32, Head, u32), usize> = HashMap::new();
        let mut distance = 0.0;
        for (i, r) in scan.records.iter().enumerate() {
            if r.angular_stop >= per_rev {
                return Err(err(
                    r.line,
                    format!(
                        "angular stop {} is outside the ring of {per_rev} stops (0..{})",
                        r.angular_stop,
                        per_rev - 1
                    ),
                ));
            }
            match stops.last() {
                Some(last) if r.stop < last.stop => {
                    return Err(err(
                        r.line,
                        format!(
                            "stops out of order: stop {} after stop {} (records must be in \
                             increasing stop order)",
                            r.stop, last.stop
                        ),
                    ));
                }
                Some(last) if r.stop == last.stop => {
                    for (what, a, b) in [
                        (
                            "distance traveled",
                            last.increment_in,
                            r.distance_traveled_in,
                        ),
                        ("roll angle", last.roll_deg, r.roll_deg),
                        ("pitch angle", last.pitch_deg, r.pitch_deg),
                    ] {
                        if a != b {
                            return Err(err(
                                r.line,
                                format!(
                                    "{what} {b} differs from {a} earlier in stop {}: one value \
                                     per stop is expected",
                                    r.stop
                                ),
                            ));
                        }
                    }
                }
                _ => {
                    distance += r.distance_traveled_in;
                    stops.push(StopInfo {
                        stop: r.stop,
                        increment_in: r.distance_traveled_in,
                        distance_in: distance,
                        roll_deg: r.roll_deg,
                        pitch_deg: r.pitch_deg,
                        u_roll_deg: None,
                        u_pitch_deg: None,
                    });
                    let n = per_rev as usize;
                    slots.push([vec![None; n], vec![None; n]]);
                }
            }
            if let Some(&prev) = first_line.get(&(r.stop, r.head, r.angular_stop)) {
                return Err(err(
                    r.line,
                    format!(
                        "stop {} head {} angular stop {} appears twice (first at line {prev})",
                        r.stop,
                        r.head.letter(),
                        r.angular_stop
                    ),
                ));
            }
            first_line.insert((r.stop, r.head, r.angular_stop), r.line);
            if let Some(slot) = slots.last_mut() {
                slot[head_index(r.head)][r.angular_stop as usize] = Some(i);
            }
        }
        Ok(Self {
            stops,
            stops_per_rev: per_rev,
            slots,
        })
    }

    /// The record index at (stop index, head, angular stop), if the file has one.
    pub fn record(&self, stop_index: usize, head: Head, angular_stop: usize) -> Option<usize> {
        self.slots
            .get(stop_index)
            .and_then(|s| s[head_index(head)].get(angular_stop).copied().flatten())
    }

    /// The number of (stop, head, angular stop) slots without a record.
    pub fn missing_records(&self) -> usize {
        self.slots
            .iter()
            .flat_map(|s| s.iter())
            .flat_map(|v| v.iter())
            .filter(|r| r.is_none())
            .count()
    }
}

/// Where a radius came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// The camera-laser head (images, peaks, a head model).
    Laser,
    /// The tactile probe.
    Tactile,
}

impl Source {
    /// The word used in files.
    pub fn word(self) -> &'static str {
        match self {
            Self::Laser => "laser",
            Self::Tactile => "tactile",
        }
    }
}

/// One row of the scan-point CSV.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScanPoint {
    /// Robot stop number.
    pub stop: u32,
    /// Front or rear head (`F` or `R` in the file).
    #[serde(with = "head_letter")]
    pub head: Head,
    /// Stepper angular stop.
    pub angular_stop: u32,
    /// Head angle, degrees counter-clockwise from the robot's right (+z') toward its top.
    pub angle_deg: f64,
    /// Cumulative axial distance of the stop, inches.
    pub distance_in: f64,
    /// Accelerometer roll at the stop, degrees.
    pub roll_deg: f64,
    /// Accelerometer pitch at the stop, degrees.
    pub pitch_deg: f64,
    /// Laser or tactile.
    pub source: Source,
    /// Radius from the head's point of measurement after repair, inches; `None` when it could
    /// not be repaired.
    pub radius_in: Option<f64>,
    /// Measured or how it was repaired.
    pub status: PointStatus,
    /// What was wrong with the reading, if anything.
    pub defect: Option<Defect>,
}

/// Writes scan points as the scan-point CSV.
///
/// # Errors
/// [`Error::Output`] if the CSV writer fails (it writes to memory, so only on a serde error).
pub fn write_scan_points(points: &[ScanPoint]) -> Result<String, Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for p in points {
        w.serialize(p).map_err(|e| Error::Output {
            what: "scan-point CSV".into(),
            message: e.to_string(),
        })?;
    }
    let bytes = w.into_inner().map_err(|e| Error::Output {
        what: "scan-point CSV".into(),
        message: e.to_string(),
    })?;
    String::from_utf8(bytes).map_err(|e| Error::Output {
        what: "scan-point CSV".into(),
        message: e.to_string(),
    })
}

/// Reads the scan-point CSV.
///
/// # Errors
/// [`Error::ScanFile`] naming the line of a row that does not parse (a bad head letter, a
/// number that is not one, a non-finite value).
pub fn read_scan_points(text: &str, file: &str) -> Result<Vec<ScanPoint>, Error> {
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let mut out = Vec::new();
    for row in r.deserialize::<ScanPoint>() {
        let p = row.map_err(|e| Error::ScanFile {
            file: file.to_string(),
            line: e.position().map_or(0, |p| p.line() as usize),
            message: e.to_string(),
        })?;
        let finite = [p.angle_deg, p.distance_in, p.roll_deg, p.pitch_deg]
            .iter()
            .chain(p.radius_in.iter())
            .all(|v| v.is_finite());
        if !finite {
            return Err(Error::ScanFile {
                file: file.to_string(),
                line: out.len() + 2,
                message: "a value is not finite".into(),
            });
        }
        out.push(p);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SEED_TABLE: &str = "\
C:\\Documents and Settings\\andydettmer\\Desktop\\Data Collection 36in 20061026\\2nd set\\36in scan set2 raw.csv
10/26/2006,08:28:,PM
Image file type:,PNG
Stop #,Front/ Rear,Angular Stop,Distance Traveled,Roll Angle,Pitch Angle,Tactile Probe Measurement
1,F,0,5.74E-01,-1.13E+00,-2.54E-01,9.94E-01
1,R,0,5.74E-01,-1.13E+00,-2.54E-01,9.00E-01
1,F,1,5.74E-01,-1.13E+00,-2.54E-01,1.01E+00
1,R,1,5.74E-01,-1.13E+00,-2.54E-01,9.02E-01
1,F,2,5.74E-01,-1.13E+00,-2.54E-01,1.01E+00
1,R,2,5.74E-01,-1.13E+00,-2.54E-01,9.03E-01
1,F,3,5.74E-01,-1.13E+00,-2.54E-01,1.00E+00
1,R,3,5.74E-01,-1.13E+00,-2.54E-01,8.95E-01
1,F,4,5.74E-01,-1.13E+00,-2.54E-01,9.97E-01
1,R,4,5.74E-01,-1.13E+00,-2.54E-01,9.02E-01
";

    #[test]
    fn seed_table_6_1_parses_and_round_trips() {
        let scan = parse_raw_scan(SEED_TABLE, "t.csv").unwrap();
        assert!(scan.header.path.ends_with("36in scan set2 raw.csv"));
        assert_eq!(scan.header.date_time, "10/26/2006 08:28: PM");
        assert_eq!(scan.header.image_type, ImageType::Png);
        assert_eq!(scan.records.len(), 10);
        let r = &scan.records[3];
        assert_eq!((r.stop, r.head, r.angular_stop), (1, Head::Rear, 1));
        assert_eq!(r.tactile_in, Some(0.902));
        assert_eq!(r.roll_deg, -1.13);
        assert_eq!(r.line, 8);
        let again = parse_raw_scan(&write_raw_scan(&scan), "t2.csv").unwrap();
        // Line numbers are the same because the layout is the same.
        assert_eq!(again, scan);
        let layout = ScanLayout::new(&scan, "t.csv", None).unwrap();
        assert_eq!(layout.stops.len(), 1);
        assert_eq!(layout.stops_per_rev, 5);
        assert_eq!(layout.missing_records(), 0);
        assert_eq!(layout.record(0, Head::Rear, 4), Some(9));
    }

    #[test]
    fn exact_values_round_trip() {
        let mut scan = parse_raw_scan(SEED_TABLE, "t.csv").unwrap();
        scan.records[0].tactile_in = Some(std::f64::consts::PI / 3.0);
        scan.records[1].tactile_in = None;
        scan.records[0].distance_traveled_in = 0.1 + 0.2;
        let again = parse_raw_scan(&write_raw_scan(&scan), "t.csv").unwrap();
        assert_eq!(
            again.records[0].tactile_in,
            Some(std::f64::consts::PI / 3.0)
        );
        assert_eq!(again.records[1].tactile_in, None);
        assert_eq!(again.records[0].distance_traveled_in, 0.1 + 0.2);
    }

    fn with_line(n: usize, replacement: &str) -> String {
        SEED_TABLE
            .lines()
            .enumerate()
            .map(|(i, l)| if i + 1 == n { replacement } else { l })
            .collect::<Vec<_>>()
            .join("\n")
    }

    #[test]
    fn bad_records_name_their_line_and_column() {
        let e = parse_raw_scan(
            &with_line(7, "1,X,1,5.74E-01,-1.13E+00,-2.54E-01,1.01E+00"),
            "s.csv",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("s.csv:7"), "{e}");
        assert!(
            e.contains("column 2") && e.contains("F (front) or R (rear)"),
            "{e}"
        );
        let e = parse_raw_scan(
            &with_line(9, "1,F,2,5.74E-01,NaN,-2.54E-01,1.01E+00"),
            "s.csv",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("s.csv:9") && e.contains("Roll Angle"), "{e}");
        let e = parse_raw_scan(&with_line(4, "Stop,Head,Angle"), "s.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("s.csv:4") && e.contains("Stop #"), "{e}");
        let e = parse_raw_scan(&with_line(3, "Image file type:,TGA"), "s.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("TGA"), "{e}");
        let header_only: String = SEED_TABLE.lines().take(4).collect::<Vec<_>>().join("\n");
        assert!(
            parse_raw_scan(&header_only, "s.csv")
                .unwrap_err()
                .to_string()
                .contains("no records")
        );
        assert!(parse_raw_scan("", "s.csv").is_err());
    }

    #[test]
    fn stops_out_of_order_and_duplicates_are_errors() {
        let mut text = SEED_TABLE.to_string();
        text.push_str("2,F,0,5.0E-01,-1.1E+00,-2.5E-01,9.9E-01\n");
        text.push_str("1,F,1,5.0E-01,-1.1E+00,-2.5E-01,9.9E-01\n");
        let scan = parse_raw_scan(&text, "o.csv").unwrap();
        let e = ScanLayout::new(&scan, "o.csv", None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("o.csv:16") && e.contains("out of order"), "{e}");
        let dup = with_line(7, "1,F,0,5.74E-01,-1.13E+00,-2.54E-01,1.01E+00");
        let scan = parse_raw_scan(&dup, "d.csv").unwrap();
        let e = ScanLayout::new(&scan, "d.csv", None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("appears twice") && e.contains("line 5"), "{e}");
        let moved = with_line(7, "1,F,1,9.0E-01,-1.13E+00,-2.54E-01,1.01E+00");
        let scan = parse_raw_scan(&moved, "m.csv").unwrap();
        assert!(
            ScanLayout::new(&scan, "m.csv", None)
                .unwrap_err()
                .to_string()
                .contains("distance traveled")
        );
        let scan = parse_raw_scan(SEED_TABLE, "t.csv").unwrap();
        assert!(
            ScanLayout::new(&scan, "t.csv", Some(4))
                .unwrap_err()
                .to_string()
                .contains("outside the ring")
        );
    }

    #[test]
    fn missing_records_are_counted_and_distances_accumulate() {
        let mut text = SEED_TABLE.to_string();
        text.push_str("2,F,0,5.0E-01,-1.1E+00,-2.5E-01,9.9E-01\n");
        text.push_str("2,R,3,5.0E-01,-1.1E+00,-2.5E-01,9.9E-01\n");
        let scan = parse_raw_scan(&text, "o.csv").unwrap();
        let layout = ScanLayout::new(&scan, "o.csv", None).unwrap();
        assert_eq!(layout.stops.len(), 2);
        assert!((layout.stops[1].distance_in - 1.074).abs() < 1e-12);
        assert_eq!(layout.missing_records(), 8);
        assert_eq!(layout.record(1, Head::Front, 1), None);
    }

    #[test]
    fn image_names_round_trip_and_reject_unknown_letters() {
        let name = ImageName {
            stop: 12,
            head: Head::Front,
            light: Light::Laser,
            angular_stop: 37,
            image_type: ImageType::Png,
        };
        assert_eq!(name.to_string(), "12FL37.png");
        assert_eq!("12FL37.png".parse::<ImageName>().unwrap(), name);
        assert_eq!("012fl037.PNG".parse::<ImageName>().unwrap(), name);
        let back = "3RB0.bmp".parse::<ImageName>().unwrap();
        assert_eq!(
            (back.head, back.light, back.image_type),
            (Head::Rear, Light::Backlight, ImageType::Bmp)
        );
        assert!(
            "12XL37.png"
                .parse::<ImageName>()
                .unwrap_err()
                .to_string()
                .contains("unknown head letter 'X'")
        );
        assert!(
            "12FQ37.png"
                .parse::<ImageName>()
                .unwrap_err()
                .to_string()
                .contains("B (backlight) or L")
        );
        assert!("12FL.png".parse::<ImageName>().is_err());
        assert!("12FL3.gif".parse::<ImageName>().is_err());
        assert!("FL3.png".parse::<ImageName>().is_err());
    }

    #[test]
    fn scan_points_round_trip() {
        let points = vec![
            ScanPoint {
                stop: 1,
                head: Head::Front,
                angular_stop: 0,
                angle_deg: 0.0,
                distance_in: 0.574,
                roll_deg: -1.13,
                pitch_deg: -0.254,
                source: Source::Tactile,
                radius_in: Some(5.994),
                status: PointStatus::Measured,
                defect: None,
            },
            ScanPoint {
                stop: 1,
                head: Head::Rear,
                angular_stop: 1,
                angle_deg: 1.8,
                distance_in: 0.574,
                roll_deg: -1.13,
                pitch_deg: -0.254,
                source: Source::Laser,
                radius_in: None,
                status: PointStatus::Unrepaired,
                defect: Some(Defect::Missing),
            },
        ];
        let text = write_scan_points(&points).unwrap();
        assert!(text.starts_with(
            "stop,head,angular_stop,angle_deg,distance_in,roll_deg,pitch_deg,source,radius_in,status,defect\n"
        ));
        assert!(text.contains(",laser,,unrepaired,missing"), "{text}");
        assert_eq!(read_scan_points(&text, "p.csv").unwrap(), points);
        let bad = text.replace(",F,", ",Q,");
        assert!(
            read_scan_points(&bad, "p.csv")
                .unwrap_err()
                .to_string()
                .contains("p.csv:2")
        );
    }
}
