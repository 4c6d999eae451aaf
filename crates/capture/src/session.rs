//! A guided jig session: one averaged, checked frame per planned distance, saved as it is taken,
//! so that a session stopped at any point (a camera unplugged, the operator quitting, the power
//! failing) resumes where it stopped when started again with the same folder.
//!
//! # The folder
//!
//! - `<head>_NN.png` (+ `<head>_NN.json`, its metadata): the frame of plan row `NN`;
//! - `distances.csv`: `image,distance_in`, one row per captured frame, the table
//!   `laserprof-jig calibrate --distances` reads;
//! - `session.json`: the head, the plan and every position done (captured or skipped), with
//!   what the check saw.
//!
//! Each file is written atomically after each position, frame first, so whatever stops the
//! session, the folder is consistent and every frame already saved is kept: the position being
//! captured when it stopped is the one taken again.

use std::path::{Path, PathBuf};

use laserprof_stats::text_table::{TableFormat, TextTable};
use serde::{Deserialize, Serialize};

use crate::average::{CaptureMetadata, grab_average, save_frame};
use crate::check::{LaserCheck, Refusal};
use crate::{CaptureError, FrameSource};

/// The file that records a session.
pub const SESSION_FILE: &str = "session.json";
/// The distances table of a session.
pub const DISTANCES_FILE: &str = "distances.csv";

/// Reads a plan: a CSV with a `distance_in` or a `distance_mm` column (other columns are
/// ignored; blank lines and `#` comments skipped), one row per jig position, in order.
/// Distances are returned in inches.
///
/// # Errors
///
/// [`CaptureError::Session`] naming the file and line: no such column, both, no row, or a
/// distance that is not a positive number.
pub fn read_plan(path: &Path) -> Result<Vec<f64>, CaptureError> {
    let fail = |message: String| CaptureError::Session {
        path: path.to_path_buf(),
        message,
    };
    let table = TextTable::read(path, &TableFormat::default().with_comments())
        .map_err(|e| fail(e.to_string()))?;
    let (column, to_inches) = match (
        table.column_index("distance_in"),
        table.column_index("distance_mm"),
    ) {
        (Some(_), Some(_)) => {
            return Err(fail(
                "both distance_in and distance_mm columns: keep one".into(),
            ));
        }
        (Some(c), None) => (c, 1.0),
        (None, Some(c)) => (c, 1.0 / laserprof_cli::MM_PER_IN),
        (None, None) => {
            return Err(fail(format!(
                "no distance_in or distance_mm column (columns: {})",
                table.headers().join(", ")
            )));
        }
    };
    table.require_rows().map_err(|e| fail(e.to_string()))?;
    table
        .rows()
        .iter()
        .map(|row| {
            let value = table.number(row, column).map_err(|e| fail(e.to_string()))?;
            if value > 0.0 {
                Ok(value * to_inches)
            } else {
                Err(fail(format!(
                    "line {}: distance {value} is not positive",
                    row.line
                )))
            }
        })
        .collect()
}

/// What became of one planned position.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PositionStatus {
    /// Its frame was saved and is in the distances table.
    Captured,
    /// The operator skipped it.
    Skipped,
}

/// One position done.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PositionRecord {
    /// Row of the plan (0-based).
    pub index: usize,
    /// The plan's distance, inches.
    pub planned_in: f64,
    /// The distance recorded in the distances table (the plan's, or the reading the operator
    /// typed), inches.
    pub distance_in: f64,
    /// Captured or skipped.
    pub status: PositionStatus,
    /// The frame's file name in the session folder (`None` when skipped).
    pub image: Option<String>,
    /// Frames averaged.
    pub frames: usize,
    /// Frames taken at this position, refused ones included, divided by `frames`: 1 when the
    /// first frame was accepted.
    pub attempts: usize,
    /// The calibration row.
    pub row: u32,
    /// The laser's column on it, px.
    pub column_px: Option<f64>,
    /// The laser's amplitude, device DN.
    pub amplitude_dn: Option<f64>,
    /// Clipped samples on the row.
    pub clipped: usize,
}

/// The record of a session, `session.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionRecord {
    /// `laserprof/capture-session`.
    pub format: String,
    /// Version of this layout (1).
    pub version: u32,
    /// The head's name (the frames' file-name prefix).
    pub head: String,
    /// The source text of the run that last wrote the file.
    pub source: String,
    /// The planned distances, inches, in order.
    pub plan_in: Vec<f64>,
    /// Every position done, in plan order.
    pub positions: Vec<PositionRecord>,
    /// `laserprof-capture <version>` of the run that last wrote the file.
    pub software: String,
}

const SESSION_FORMAT: &str = "laserprof/capture-session";

/// The settings of a session.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionOptions {
    /// The session folder.
    pub dir: PathBuf,
    /// The head's name.
    pub head: String,
    /// Planned distances, inches.
    pub plan_in: Vec<f64>,
    /// Frames averaged per position.
    pub frames: usize,
    /// The calibration row (`None`: the middle row, `height / 2`, as `laserprof-jig calibrate`).
    pub row: Option<u32>,
    /// A frame with more clipped samples on the row is refused.
    pub max_clipped: usize,
}

/// What the operator says when a position is ready to be taken.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Ready {
    /// Take it; `Some` records that distance (a caliper reading) instead of the plan's.
    Capture(Option<f64>),
    /// Leave this position out.
    Skip,
    /// Stop here; the session resumes from this position next time.
    Quit,
}

/// What the operator says about a refused frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AfterRefusal {
    /// Take the position again.
    Retry,
    /// Leave this position out.
    Skip,
    /// Stop here.
    Quit,
}

/// The operator of a session: the terminal's prompts, or [`Unattended`].
pub trait Operator {
    /// The session is at plan row `index`, planned at `planned_in` inches: move the target
    /// and say when ready.
    ///
    /// # Errors
    ///
    /// A failure to ask (the terminal is gone).
    fn ready(&mut self, index: usize, planned_in: f64) -> Result<Ready, CaptureError>;

    /// The frame of `index` was refused for `refusal` (attempt `attempt`, from 1).
    ///
    /// # Errors
    ///
    /// A failure to ask, or giving up (an unattended session after its retries).
    fn refused(
        &mut self,
        index: usize,
        check: &LaserCheck,
        refusal: Refusal,
        attempt: usize,
    ) -> Result<AfterRefusal, CaptureError>;

    /// A position is done (shown on the status line).
    fn done(&mut self, record: &PositionRecord);
}

/// An operator that takes every position at its planned distance and, on a refused frame,
/// retries up to `retries` times, then stops the session with [`CaptureError::Refused`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Unattended {
    /// Retries of a refused position before giving up.
    pub retries: usize,
}

impl Operator for Unattended {
    fn ready(&mut self, _index: usize, _planned_in: f64) -> Result<Ready, CaptureError> {
        Ok(Ready::Capture(None))
    }

    fn refused(
        &mut self,
        index: usize,
        _check: &LaserCheck,
        refusal: Refusal,
        attempt: usize,
    ) -> Result<AfterRefusal, CaptureError> {
        if attempt > self.retries {
            return Err(CaptureError::Refused {
                index,
                attempts: attempt,
                reason: refusal.to_string(),
            });
        }
        Ok(AfterRefusal::Retry)
    }

    fn done(&mut self, _record: &PositionRecord) {}
}

/// How a session ended.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionOutcome {
    /// Everything done, in plan order.
    pub record: SessionRecord,
    /// Positions already done when this run started (a resumed session).
    pub resumed_from: usize,
    /// True when every planned position is done.
    pub complete: bool,
}

/// The name of the frame of plan row `index`.
pub fn frame_name(head: &str, index: usize) -> String {
    format!("{head}_{index:02}.png")
}

impl SessionRecord {
    fn new(options: &SessionOptions, source: &str) -> Self {
        Self {
            format: SESSION_FORMAT.to_owned(),
            version: 1,
            head: options.head.clone(),
            source: source.to_owned(),
            plan_in: options.plan_in.clone(),
            positions: Vec::new(),
            software: format!("laserprof-capture {}", env!("CARGO_PKG_VERSION")),
        }
    }

    /// Reads the session record of `dir`, `None` when the folder has none.
    ///
    /// # Errors
    ///
    /// [`CaptureError::Session`] when it cannot be read or is not a session record.
    pub fn read(dir: &Path) -> Result<Option<Self>, CaptureError> {
        let path = dir.join(SESSION_FILE);
        let text = match std::fs::read_to_string(&path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => return Err(CaptureError::Io { path, source }),
        };
        let record: Self = serde_json::from_str(&text).map_err(|e| CaptureError::Session {
            path: path.clone(),
            message: format!("not a session record: {e}"),
        })?;
        if record.format != SESSION_FORMAT || record.version != 1 {
            return Err(CaptureError::Session {
                path,
                message: format!(
                    "format {} version {}: expected {SESSION_FORMAT} version 1",
                    record.format, record.version
                ),
            });
        }
        Ok(Some(record))
    }

    /// The distances table of the captured positions.
    pub fn distances_csv(&self) -> String {
        let mut table = String::from("image,distance_in\n");
        for p in &self.positions {
            if let (PositionStatus::Captured, Some(image)) = (p.status, &p.image) {
                table.push_str(&format!("{image},{}\n", p.distance_in));
            }
        }
        table
    }

    /// Writes `distances.csv`, then `session.json`, each atomically.
    fn save(&self, dir: &Path) -> Result<(), CaptureError> {
        let write = |name: &str, bytes: &[u8]| {
            let path = dir.join(name);
            laserprof_cli::write_atomic(&path, bytes)
                .map_err(|source| CaptureError::Io { path, source })
        };
        write(DISTANCES_FILE, self.distances_csv().as_bytes())?;
        let mut json = serde_json::to_string_pretty(self).unwrap_or_default();
        json.push('\n');
        write(SESSION_FILE, json.as_bytes())
    }

    /// The first plan row not done.
    fn next_index(&self) -> usize {
        (0..self.plan_in.len())
            .find(|i| !self.positions.iter().any(|p| p.index == *i))
            .unwrap_or(self.plan_in.len())
    }
}

/// Starts a session in `options.dir`, or resumes the one recorded there.
///
/// A recorded session must be of the same head and plan. A recorded position whose frame file
/// has gone is taken again.
///
/// # Errors
///
/// [`CaptureError::Session`] when the folder's session is of another head or plan; I/O errors
/// creating the folder or reading the record.
pub fn open_session(options: &SessionOptions, source: &str) -> Result<SessionRecord, CaptureError> {
    std::fs::create_dir_all(&options.dir).map_err(|source| CaptureError::Io {
        path: options.dir.clone(),
        source,
    })?;
    let Some(mut record) = SessionRecord::read(&options.dir)? else {
        return Ok(SessionRecord::new(options, source));
    };
    let mismatch = |what: &str| CaptureError::Session {
        path: options.dir.join(SESSION_FILE),
        message: format!(
            "this folder holds a session of {what}; resume it with the same --head and --plan, \
             or start a new one in another --out"
        ),
    };
    if record.head != options.head {
        return Err(mismatch(&format!("head {}", record.head)));
    }
    let same_plan = record.plan_in.len() == options.plan_in.len()
        && record
            .plan_in
            .iter()
            .zip(&options.plan_in)
            .all(|(a, b)| (a - b).abs() < 1e-9);
    if !same_plan {
        return Err(mismatch(&format!(
            "another plan ({} positions)",
            record.plan_in.len()
        )));
    }
    record.positions.retain(|p| match &p.image {
        Some(image) => options.dir.join(image).is_file(),
        None => true,
    });
    record.source = source.to_owned();
    Ok(record)
}

/// Runs (or resumes) a session: for each position not done, [`Operator::ready`], move the
/// source there ([`FrameSource::move_to`]), average `frames` frames, check the calibration row,
/// and save the frame, the distances table and the session record.
///
/// # Errors
///
/// The source's error (a camera unplugged mid-session), a refusal the operator gives up on, or
/// an I/O error; every position done before it is saved in the folder.
pub fn run_session(
    source: &mut dyn FrameSource,
    options: &SessionOptions,
    operator: &mut dyn Operator,
) -> Result<SessionOutcome, CaptureError> {
    let info = source.info().clone();
    let mut record = open_session(options, &info.source)?;
    let resumed_from = record.positions.len();
    let row = options.row.unwrap_or(info.height / 2);
    let mut index = record.next_index();
    while index < record.plan_in.len() {
        let planned_in = record.plan_in[index];
        let distance_in = match operator.ready(index, planned_in)? {
            Ready::Capture(reading) => reading.unwrap_or(planned_in),
            Ready::Skip => {
                let skipped = PositionRecord {
                    index,
                    planned_in,
                    distance_in: planned_in,
                    status: PositionStatus::Skipped,
                    image: None,
                    frames: 0,
                    attempts: 0,
                    row,
                    column_px: None,
                    amplitude_dn: None,
                    clipped: 0,
                };
                finish_position(&mut record, skipped, options, operator)?;
                index = record.next_index();
                continue;
            }
            Ready::Quit => break,
        };
        source.move_to(distance_in)?;
        let name = frame_name(&options.head, index);
        let mut attempt = 1;
        let taken = loop {
            let frame = grab_average(source, options.frames)?;
            let check = LaserCheck::of(&frame, row, &name)?;
            let Some(refusal) = check.refusal(options.max_clipped) else {
                break Some((frame, check));
            };
            match operator.refused(index, &check, refusal, attempt)? {
                AfterRefusal::Retry => attempt += 1,
                AfterRefusal::Skip => break None,
                AfterRefusal::Quit => {
                    return Ok(SessionOutcome {
                        complete: false,
                        record,
                        resumed_from,
                    });
                }
            }
        };
        let position = match taken {
            Some((frame, check)) => {
                save_frame(
                    &options.dir.join(&name),
                    &frame,
                    &CaptureMetadata::new(&info, &frame),
                )?;
                PositionRecord {
                    index,
                    planned_in,
                    distance_in,
                    status: PositionStatus::Captured,
                    image: Some(name),
                    frames: options.frames,
                    attempts: attempt,
                    row,
                    column_px: check.location,
                    amplitude_dn: check.amplitude,
                    clipped: check.clipped,
                }
            }
            None => PositionRecord {
                index,
                planned_in,
                distance_in,
                status: PositionStatus::Skipped,
                image: None,
                frames: options.frames,
                attempts: attempt,
                row,
                column_px: None,
                amplitude_dn: None,
                clipped: 0,
            },
        };
        finish_position(&mut record, position, options, operator)?;
        index = record.next_index();
    }
    let complete = record.next_index() == record.plan_in.len();
    Ok(SessionOutcome {
        record,
        resumed_from,
        complete,
    })
}

fn finish_position(
    record: &mut SessionRecord,
    position: PositionRecord,
    options: &SessionOptions,
    operator: &mut dyn Operator,
) -> Result<(), CaptureError> {
    operator.done(&position);
    record.positions.push(position);
    record.positions.sort_by_key(|p| p.index);
    record.save(&options.dir)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{SourceSpec, open};

    fn options(dir: &Path, plan_in: Vec<f64>) -> SessionOptions {
        SessionOptions {
            dir: dir.to_path_buf(),
            head: "front".into(),
            plan_in,
            frames: 2,
            row: None,
            max_clipped: 2,
        }
    }

    fn source(text: &str) -> Box<dyn FrameSource> {
        open(&SourceSpec::parse(text).unwrap()).unwrap()
    }

    #[test]
    fn a_session_cut_by_an_unplugged_camera_resumes_losing_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let plan = vec![4.5, 5.0, 5.5, 6.0, 6.5];
        let options = options(dir.path(), plan.clone());
        // Two frames per position: the camera dies during the third position.
        let err = run_session(
            &mut *source("sim:fail_after=5"),
            &options,
            &mut Unattended { retries: 2 },
        )
        .unwrap_err();
        assert!(matches!(err, CaptureError::Disconnected { .. }), "{err}");
        let first = SessionRecord::read(dir.path()).unwrap().unwrap();
        assert_eq!(first.positions.len(), 2);
        let kept = std::fs::read(dir.path().join("front_01.png")).unwrap();
        assert!(!dir.path().join("front_02.png").exists());

        let outcome = run_session(
            &mut *source("sim"),
            &options,
            &mut Unattended { retries: 2 },
        )
        .unwrap();
        assert_eq!(outcome.resumed_from, 2);
        assert!(outcome.complete);
        assert_eq!(
            std::fs::read(dir.path().join("front_01.png")).unwrap(),
            kept
        );
        let table =
            laserprof_jig::jigset::DistanceTable::from_csv(&dir.path().join(DISTANCES_FILE), None)
                .unwrap();
        let names: Vec<&str> = table.rows.iter().map(|r| r.image.as_str()).collect();
        assert_eq!(
            names,
            [
                "front_00.png",
                "front_01.png",
                "front_02.png",
                "front_03.png",
                "front_04.png"
            ]
        );
        let distances: Vec<f64> = table.rows.iter().map(|r| r.distance).collect();
        assert_eq!(distances, plan);
        // Each saved column follows the head's geometry: it grows with the distance.
        let columns: Vec<f64> = outcome
            .record
            .positions
            .iter()
            .map(|p| p.column_px.unwrap())
            .collect();
        assert!(
            columns.windows(2).all(|w| w[1] > w[0] + 10.0),
            "{columns:?}"
        );

        // Run again: nothing left to do, nothing rewritten.
        let again = run_session(
            &mut *source("sim"),
            &options,
            &mut Unattended { retries: 2 },
        )
        .unwrap();
        assert_eq!((again.resumed_from, again.complete), (5, true));
    }

    #[test]
    fn an_unattended_session_stops_on_a_frame_without_laser_keeping_the_folder_consistent() {
        let dir = tempfile::tempdir().unwrap();
        let options = options(dir.path(), vec![5.0, 6.0]);
        let err = run_session(
            &mut *source("sim:amplitude=0"),
            &options,
            &mut Unattended { retries: 2 },
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.starts_with("position 0: no laser found on the calibration row (3 attempt(s))"),
            "{err}"
        );
        let record = SessionRecord::read(dir.path()).unwrap();
        assert!(
            record.is_none(),
            "nothing was captured, so no session was written"
        );
    }

    #[test]
    fn a_folder_of_another_head_or_plan_is_not_resumed() {
        let dir = tempfile::tempdir().unwrap();
        let first = options(dir.path(), vec![5.0]);
        run_session(&mut *source("sim"), &first, &mut Unattended { retries: 0 }).unwrap();
        let other_plan = options(dir.path(), vec![5.0, 6.0]);
        let err = open_session(&other_plan, "sim").unwrap_err().to_string();
        assert!(err.contains("another plan (1 positions)"), "{err}");
        let other_head = SessionOptions {
            head: "rear".into(),
            ..first.clone()
        };
        let err = open_session(&other_head, "sim").unwrap_err().to_string();
        assert!(err.contains("a session of head front"), "{err}");
        // A frame deleted by hand is taken again.
        std::fs::remove_file(dir.path().join("front_00.png")).unwrap();
        assert_eq!(open_session(&first, "sim").unwrap().next_index(), 0);
    }

    #[test]
    fn plans_are_read_in_inches_or_millimetres_with_errors_naming_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let write = |name: &str, text: &str| {
            let path = dir.path().join(name);
            std::fs::write(&path, text).unwrap();
            path
        };
        assert_eq!(
            read_plan(&write("in.csv", "distance_in\n4.5\n# a note\n5\n")).unwrap(),
            [4.5, 5.0]
        );
        let mm = read_plan(&write("mm.csv", "step,distance_mm\n1,127\n")).unwrap();
        assert!((mm[0] - 5.0).abs() < 1e-12);
        for (text, needle) in [
            ("distance\n5\n", "no distance_in or distance_mm column"),
            (
                "distance_in\n5\n-1\n",
                "line 3: distance -1 is not positive",
            ),
            ("distance_in\nfive\n", "five"),
            ("distance_in\n", "no data rows"),
        ] {
            let err = read_plan(&write("bad.csv", text)).unwrap_err().to_string();
            assert!(err.contains("bad.csv") && err.contains(needle), "{err}");
        }
    }
}
