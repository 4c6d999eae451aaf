//! Laser radii from the scan's images: for every record, its image (named as the dissertation names
//! them), the laser peak on each analysed row, and the head model's distance there.
//!
//! A 1-D head model (`poly:N`, `pinhole1d[:N]`) maps a column of its calibration row to a
//! distance and is valid on that row only: asking it for other rows is an error
//! ([`ScanError::RowsOutsideModel`]). A `pinhole` model maps any pixel to a 3-D point of the
//! laser plane and so a radius; with several rows each row's peak is a point, and the reading
//! is the median of their radii (see [`ImageOutcome::Radius`]).
//!
//! [`read_laser_image`] does one image; [`read_laser_images`] runs it over a batch on several
//! threads and gives the same outcomes in input order.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use laserprof_jig::{JigModel, ModelParams};
use laserprof_peak::{PeakOptions, RowRecord, RowSpec, RowStatus, detect_batch, detect_file};
use laserprof_pipe::image_name::{ImageName, Light};
use laserprof_pipe::raw_file::RawScan;
use laserprof_pipe::readings::HeadReadings;
use laserprof_pipe::repair::{Defect, Reading};
use laserprof_pipe::scan_layout::ScanLayout;
use laserprof_pipe::{Head, Source};
use serde::Serialize;

use crate::ScanError;

/// The scan's laser images and the head model of each head.
#[derive(Debug, Clone)]
pub struct LaserInputs {
    /// Directory of the images, named `{stop}{F|R}L{angular stop}.{ext}` (dissertation 6.2.4), the
    /// extension being the raw data file's image type.
    pub images: PathBuf,
    /// The front head's model.
    pub front: JigModel,
    /// The rear head's model.
    pub rear: JigModel,
}

impl LaserInputs {
    /// Reads the two head model files.
    ///
    /// # Errors
    /// [`ScanError::HeadModel`] when a model file cannot be read or is not a head model.
    pub fn load(images: &Path, front: &Path, rear: &Path) -> Result<Self, ScanError> {
        let load = |path: &Path, head: &'static str| {
            JigModel::from_json_file(path).map_err(|source| ScanError::HeadModel { head, source })
        };
        Ok(Self {
            images: images.to_path_buf(),
            front: load(front, "front")?,
            rear: load(rear, "rear")?,
        })
    }

    /// The model of `head`.
    pub fn model(&self, head: Head) -> &JigModel {
        match head {
            Head::Front => &self.front,
            Head::Rear => &self.rear,
        }
    }
}

/// What became of one laser image.
#[derive(Debug, Clone, PartialEq)]
pub enum ImageOutcome {
    /// The radius the head model gives at the laser peak, inches: with a 1-D model the peak
    /// of its calibration row; with a pinhole model the median radius of the peaks of every
    /// analysed row that has one. The median because a row can see a reflection, a weld edge
    /// or the wrong peak, and the median ignores up to half the rows going astray (a mean or
    /// a least-squares fit would follow them); on a wall straight across the few rows a laser
    /// line spans, every row sees the same radius, so nothing is lost.
    Radius {
        /// Radius from the head's point of measurement, inches.
        radius_in: f64,
        /// The peak lay outside the range the model was calibrated on: its pixel range (1-D
        /// models) or its distance range (pinhole models, calibrated on any row).
        extrapolated: bool,
        /// The image rows whose peaks made the radius (1 with a 1-D model).
        rows_used: usize,
    },
    /// The record calls for an image that is not there.
    Missing,
    /// The image could not be read or decoded; the message names the file.
    Unreadable(String),
    /// The row was read but holds no laser peak.
    NoPeak,
    /// The head model has no distance at the peak; the message names the file.
    ModelFailed(String),
}

impl ImageOutcome {
    /// The reading repair sees: the radius, or a missing value.
    pub fn reading(&self) -> Reading {
        match self {
            Self::Radius { radius_in, .. } => Ok(*radius_in),
            _ => Err(Defect::Missing),
        }
    }
}

/// One record's laser image and its outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct LaserImage {
    /// Index of the record in the raw data file's records.
    pub record: usize,
    /// Robot stop number.
    pub stop: u32,
    /// Front or rear head.
    pub head: Head,
    /// Stepper angular stop.
    pub angular_stop: u32,
    /// The image file.
    pub path: PathBuf,
    /// What became of it.
    pub outcome: ImageOutcome,
}

/// What happened to the images of one head (the `images` entries of `summary.json`).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ImageCounts {
    /// (stop, angular stop) slots of the head, with a record or not.
    pub expected: usize,
    /// Images a record calls for that are not there.
    pub missing: usize,
    /// Images that could not be read.
    pub unreadable: usize,
    /// Images without a laser peak on the analysed row.
    pub no_peak: usize,
    /// Images whose peak the head model could not convert.
    pub model_failed: usize,
    /// Radii from peaks outside the model's calibrated range.
    pub extrapolated: usize,
    /// The first ten problems, each naming its file.
    pub first_problems: Vec<String>,
}

impl ImageCounts {
    /// Problems kept for the report: enough to find the bad files, few enough to read.
    const PROBLEMS_KEPT: usize = 10;

    fn note(&mut self, message: String) {
        if self.first_problems.len() < Self::PROBLEMS_KEPT {
            self.first_problems.push(message);
        }
    }

    /// Counts one image outcome (a missing image is counted where it is found missing).
    fn count(&mut self, outcome: &ImageOutcome) {
        match outcome {
            ImageOutcome::Radius { extrapolated, .. } => {
                self.extrapolated += usize::from(*extrapolated)
            }
            ImageOutcome::Missing => {}
            ImageOutcome::Unreadable(message) => {
                self.unreadable += 1;
                self.note(message.clone());
            }
            ImageOutcome::NoPeak => self.no_peak += 1,
            ImageOutcome::ModelFailed(message) => {
                self.model_failed += 1;
                self.note(message.clone());
            }
        }
    }
}

/// Told how far the per-image work has got (a progress bar, or nothing: `&()`).
pub trait Progress {
    /// The work ahead: `total` images.
    fn start(&self, _total: u64) {}
    /// One more image dealt with (read, or found missing).
    fn advance(&self) {}
    /// All images dealt with.
    fn finish(&self) {}
}

impl Progress for () {}

/// The peak options for one head: `options`, analysing the row the head model was calibrated
/// on when `rows_from_model` is set and the model records one.
pub fn peak_options_for(
    model: &JigModel,
    options: &PeakOptions,
    rows_from_model: bool,
) -> PeakOptions {
    let mut options = options.clone();
    if let (true, Some(row)) = (rows_from_model, model.row) {
        options.rows = RowSpec::List(vec![row.round().max(0.0) as usize]);
    }
    options
}

/// True for the head-model kinds valid on their calibration row only.
fn is_one_dimensional(model: &JigModel) -> bool {
    !matches!(model.model, ModelParams::Pinhole(_))
}

/// The rows of `rows` in the words of the peak flags every tool shares.
fn rows_flag(rows: &RowSpec) -> String {
    match rows {
        RowSpec::Centre => "the centre row".to_string(),
        RowSpec::List(list) => format!(
            "--row {}",
            list.iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(",")
        ),
        RowSpec::Range { first, last } => format!("--rows {first}-{last}"),
        RowSpec::All => "--all-rows".to_string(),
    }
}

/// Checks that `model` can read the rows `options` asks for: a pinhole model reads any row; a
/// 1-D model only its calibration row (any single row when the model does not record it).
/// The centre row is accepted as the one row of a 1-D model: which row it is depends on the
/// image height, and [`read_laser_image`] then refuses an image whose centre row is another.
///
/// # Errors
/// [`ScanError::RowsOutsideModel`] when a 1-D model is asked for other rows.
pub fn check_model_rows(
    model: &JigModel,
    head: Head,
    options: &PeakOptions,
) -> Result<(), ScanError> {
    if !is_one_dimensional(model) {
        return Ok(());
    }
    let calibration_row = model.row.map(|r| r.round().max(0.0) as usize);
    let rows = match &options.rows {
        RowSpec::Centre => return Ok(()),
        RowSpec::All => None,
        spec => spec.known_rows(),
    };
    let fits = match (&rows, calibration_row) {
        (Some(rows), Some(valid)) => rows.iter().all(|&r| r == valid),
        (Some(rows), None) => rows.windows(2).all(|w| w[0] == w[1]),
        (None, _) => false,
    };
    if fits {
        return Ok(());
    }
    Err(ScanError::RowsOutsideModel {
        head: head.word(),
        kind: model.model.label(),
        valid_on: calibration_row.map_or("its calibration row".to_string(), |r| format!("row {r}")),
        asked: rows_flag(&options.rows),
    })
}

/// The outcome of an image from its peak records: the first peak of each row through `model`
/// (the one row of a 1-D model, every row of a pinhole model, combined by their median
/// radius).
fn outcome_of(path: &Path, records: &[RowRecord], model: &JigModel) -> ImageOutcome {
    if records.is_empty() {
        return ImageOutcome::Unreadable(format!("{}: no row was analysed", path.display()));
    }
    // A 1-D model reads the first row asked for (the only one `check_model_rows` lets through).
    let rows_read = if is_one_dimensional(model) {
        &records[..1]
    } else {
        records
    };
    let mut radii = Vec::with_capacity(rows_read.len());
    let mut first_failure = None;
    let mut first_error = None;
    for record in rows_read {
        match (record.status, record.peaks.first()) {
            (RowStatus::Ok, Some(peak)) => {
                match radius_at_peak(model, peak.location, record.row, path) {
                    Ok((d, extrapolated)) => {
                        radii.push((d * (1.0 / model.unit.per_inch()), extrapolated));
                    }
                    Err(message) => {
                        first_failure.get_or_insert(message);
                    }
                }
            }
            (RowStatus::Ok | RowStatus::NoPeak, _) => {}
            (RowStatus::Error, _) => {
                first_error.get_or_insert_with(|| record.message.clone());
            }
        }
    }
    if radii.is_empty() {
        return match (first_failure, first_error) {
            (Some(message), _) => ImageOutcome::ModelFailed(message),
            (None, Some(message)) => ImageOutcome::Unreadable(message),
            (None, None) => ImageOutcome::NoPeak,
        };
    }
    radii.sort_by(|a, b| a.0.total_cmp(&b.0));
    let n = radii.len();
    let (radius_in, extrapolated) = if n % 2 == 1 {
        radii[n / 2]
    } else {
        let (lo, hi) = (radii[n / 2 - 1], radii[n / 2]);
        (0.5 * (lo.0 + hi.0), lo.1 || hi.1)
    };
    ImageOutcome::Radius {
        radius_in,
        extrapolated,
        rows_used: n,
    }
}

/// The distance, in the model's unit, that `model` gives for a peak at column `u` of `row`,
/// and whether it is extrapolated: a 1-D model on its calibration row (outside its pixel
/// range: extrapolated); a pinhole model on any row, through the 3-D point of the laser plane
/// the pixel sees (outside its calibrated distances: extrapolated). The message names the
/// image.
fn radius_at_peak(
    model: &JigModel,
    u: f64,
    row: Option<usize>,
    path: &Path,
) -> Result<(f64, bool), String> {
    match &model.model {
        ModelParams::Pinhole(raster) => {
            let row = row.ok_or_else(|| format!("{}: a peak without its row", path.display()))?;
            let point = raster
                .head
                .radius_at(&nalgebra::Vector2::new(u, row as f64))
                .map_err(|e| format!("{}: row {row}, column {u}: {e}", path.display()))?;
            let range = &model.valid_range;
            let extrapolated = !(range.distance_min..=range.distance_max).contains(&point.radius);
            Ok((point.radius, extrapolated))
        }
        _ => {
            let valid = model.row.map(|r| r.round().max(0.0) as usize);
            if let (Some(valid), Some(row)) = (valid, row)
                && row != valid
            {
                return Err(format!(
                    "{}: row {row} analysed, but the {} model is valid on row {valid} only",
                    path.display(),
                    model.model.label()
                ));
            }
            let d = model
                .distance_at(u)
                .map_err(|e| format!("{}: {e}", path.display()))?;
            Ok((d.distance, d.extrapolated))
        }
    }
}

/// The radius of one laser image: its peak (`options`, see [`peak_options_for`]) through
/// `model`. Never fails: an unreadable image or a peak the model cannot convert is an outcome.
pub fn read_laser_image(path: &Path, options: &PeakOptions, model: &JigModel) -> ImageOutcome {
    outcome_of(path, &detect_file(path, options), model)
}

/// [`read_laser_image`] over `paths` on `jobs` threads (0: one per core), the outcomes in
/// input order and identical for every thread count; `progress` advances once per image.
///
/// # Errors
/// [`ScanError::Peak`] when the threads cannot start.
pub fn read_laser_images<P: AsRef<Path> + Sync>(
    paths: &[P],
    options: &PeakOptions,
    model: &JigModel,
    jobs: usize,
    progress: &dyn Progress,
) -> Result<Vec<ImageOutcome>, ScanError> {
    let mut outcomes = Vec::with_capacity(paths.len());
    detect_batch(
        paths,
        options,
        jobs,
        |i, records| -> Result<(), ScanError> {
            progress.advance();
            outcomes.push(outcome_of(paths[i].as_ref(), &records, model));
            Ok(())
        },
    )?;
    Ok(outcomes)
}

/// The laser readings of a whole scan, every image's outcome (in record order), the counts
/// per head and, per head and stop, the fewest image rows behind one reading of the ring.
pub(crate) struct LaserRun {
    pub readings: HeadReadings,
    pub images: Vec<LaserImage>,
    pub counts: BTreeMap<&'static str, ImageCounts>,
    pub fewest_rows: [Vec<Option<usize>>; 2],
}

/// Reads every image the records call for, head by head.
pub(crate) fn laser_readings(
    raw: &RawScan,
    layout: &ScanLayout,
    laser: &LaserInputs,
    options: &PeakOptions,
    rows_from_model: bool,
    jobs: usize,
    progress: &dyn Progress,
) -> Result<LaserRun, ScanError> {
    let n_stops = layout.stops.len();
    let per_rev = layout.stops_per_rev as usize;
    let mut readings = HeadReadings {
        source: Source::Laser,
        front: vec![vec![Err(Defect::Missing); per_rev]; n_stops],
        rear: vec![vec![Err(Defect::Missing); per_rev]; n_stops],
    };
    let mut images = Vec::new();
    let mut counts = BTreeMap::new();
    let mut fewest_rows = [vec![None; n_stops], vec![None; n_stops]];
    // Both heads' rows are checked before any image is read.
    let head_options = Head::BOTH.map(|head| {
        let model = laser.model(head);
        let head_options = peak_options_for(model, options, rows_from_model);
        check_model_rows(model, head, &head_options).map(|()| head_options)
    });
    let [front_options, rear_options] = head_options;
    let head_options = [front_options?, rear_options?];
    progress.start((2 * n_stops * per_rev) as u64);
    for ((head, head_options), fewest_rows) in Head::BOTH
        .into_iter()
        .zip(&head_options)
        .zip(&mut fewest_rows)
    {
        let model = laser.model(head);
        let c: &mut ImageCounts = counts.entry(head.word()).or_default();
        // Images found missing are counted (and noted) before those read, head by head.
        let mut wanted: Vec<(usize, LaserImage)> = Vec::new();
        for (s, info) in layout.stops.iter().enumerate() {
            for k in 0..per_rev {
                c.expected += 1;
                let Some(record) = layout.record(s, head, k) else {
                    continue; // no record: counted as a missing record, not a missing image
                };
                let name = ImageName {
                    stop: info.stop,
                    head,
                    light: Light::Laser,
                    angular_stop: k as u32,
                    image_type: raw.header.image_type,
                };
                let path = laser.images.join(name.to_string());
                let image = LaserImage {
                    record,
                    stop: info.stop,
                    head,
                    angular_stop: k as u32,
                    path,
                    outcome: ImageOutcome::Missing,
                };
                if image.path.is_file() {
                    wanted.push((s, image));
                } else {
                    c.missing += 1;
                    c.note(format!("missing image {}", image.path.display()));
                    progress.advance();
                    images.push(image);
                }
            }
        }
        let paths: Vec<&Path> = wanted.iter().map(|(_, w)| w.path.as_path()).collect();
        let outcomes = read_laser_images(&paths, head_options, model, jobs, progress)?;
        let target = match head {
            Head::Front => &mut readings.front,
            Head::Rear => &mut readings.rear,
        };
        for ((s, mut image), outcome) in wanted.into_iter().zip(outcomes) {
            c.count(&outcome);
            if let ImageOutcome::Radius { rows_used, .. } = outcome {
                let fewest = &mut fewest_rows[s];
                *fewest = Some(fewest.map_or(rows_used, |f: usize| f.min(rows_used)));
            }
            target[s][image.angular_stop as usize] = outcome.reading();
            image.outcome = outcome;
            images.push(image);
        }
    }
    progress.finish();
    images.sort_by_key(|i| i.record);
    Ok(LaserRun {
        readings,
        images,
        counts,
        fewest_rows,
    })
}
