//! The scan pipeline: raw records (and laser images through the head models) to readings,
//! repaired and pose-corrected rings, one series per source.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use laserprof_peak::PeakOptions;
use laserprof_pipe::ChainKind;
use laserprof_pipe::raw_file::{RawScan, read_raw_scan};
use laserprof_pipe::readings::{TactileZero, tactile_readings};
use laserprof_pipe::repair::RepairOptions;
use laserprof_pipe::scan::{
    SEED_LASER_UNCERTAINTY_IN, SEED_TACTILE_UNCERTAINTY_IN, ScanConfig, SeriesResult, attitude_of,
    process_series,
};
use laserprof_pipe::scan_layout::{ScanLayout, StopInfo};
use laserprof_pipe::stepper::{StepMode, StepperConfig};

use crate::ScanError;
use crate::laser::{ImageCounts, LaserImage, LaserInputs, Progress, laser_readings};

/// A raw data file, parsed and checked: its records indexed by (stop, head, angular stop).
#[derive(Debug, Clone)]
pub struct ScanRecords {
    /// The file the records came from (names it in messages and the summary).
    pub path: PathBuf,
    /// The records.
    pub raw: RawScan,
    /// The records by stop, head and angular stop.
    pub layout: ScanLayout,
}

impl ScanRecords {
    /// Checks and indexes parsed records; `stops_per_rev` is the ring resolution (`None`: one
    /// more than the largest angular stop in the file).
    ///
    /// # Errors
    /// [`ScanError::Pipe`] naming the line of a stop out of order, a duplicate record, an
    /// angular stop outside the ring or a stop whose distance or angles change.
    pub fn new(path: &Path, raw: RawScan, stops_per_rev: Option<u32>) -> Result<Self, ScanError> {
        let layout = ScanLayout::new(&raw, path, stops_per_rev)?;
        Ok(Self {
            path: path.to_path_buf(),
            raw,
            layout,
        })
    }

    /// Reads, parses and checks a raw data file (dissertation Table 6.1).
    ///
    /// # Errors
    /// [`ScanError::Pipe`] when it cannot be read, passes an input limit or is not text, and
    /// naming the line (and column) of the first problem, as [`ScanRecords::new`].
    pub fn read(path: &Path, stops_per_rev: Option<u32>) -> Result<Self, ScanError> {
        let raw = read_raw_scan(path)?;
        Self::new(path, raw, stops_per_rev)
    }

    /// True when some record logged a tactile reading.
    pub fn has_tactile(&self) -> bool {
        self.raw.records.iter().any(|r| r.tactile_in.is_some())
    }
}

/// What a scan is processed from.
#[derive(Debug, Clone)]
pub struct ScanInputs {
    /// The raw data file's records.
    pub records: ScanRecords,
    /// The stops with pitch and roll from a calibrated accelerometer
    /// ([`crate::accelerometer_stops`]), one per stop of the records; `None` takes the angles
    /// the raw data file logged.
    pub accelerometer: Option<Vec<StopInfo>>,
    /// The laser images and head models; `None` processes the tactile readings alone.
    pub laser: Option<LaserInputs>,
}

/// How a scan is processed.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanOptions {
    /// Distance |PQ| between the rear and front points of measurement, inches.
    pub pq_in: f64,
    /// Angle of angular stop 0, radians counter-clockwise from the robot's right.
    pub angle_offset_rad: f64,
    /// The transform chain: exact, or the dissertation's Eq. 4.40 and 4.43 as printed.
    pub chain: ChainKind,
    /// Outlier detection and repair.
    pub repair: RepairOptions,
    /// The tactile probes' radius at zero rack travel; `None` leaves the tactile readings out.
    pub tactile_zero: Option<TactileZero>,
    /// Peak detection in the laser images.
    pub peak: PeakOptions,
    /// Analyse each head's images on the row its model was calibrated on (when the model
    /// records one) instead of `peak.rows`.
    pub rows_from_model: bool,
    /// Threads reading images (0: one per core).
    pub jobs: usize,
}

impl ScanOptions {
    /// The defaults for a robot of the given |PQ|: angular stop 0 at the robot's right, the
    /// exact chain, the dissertation's repair rule, tactile probes zeroed at 0, the default peak
    /// detector on the row each head model was calibrated on, one thread per core.
    pub fn new(pq_in: f64) -> Self {
        Self {
            pq_in,
            angle_offset_rad: 0.0,
            chain: ChainKind::Exact,
            repair: RepairOptions::default(),
            tactile_zero: Some(TactileZero {
                front_in: 0.0,
                rear_in: 0.0,
            }),
            peak: PeakOptions::default(),
            rows_from_model: true,
            jobs: 0,
        }
    }

    /// The series configuration for rings of `stops_per_rev` angular stops (one full step
    /// each) and a source of radius uncertainty `radius_uncertainty_in`.
    fn series_config(&self, stops_per_rev: u32, radius_uncertainty_in: f64) -> ScanConfig {
        ScanConfig {
            stepper: StepperConfig {
                full_steps_per_rev: stops_per_rev,
                mode: StepMode::Full,
                stops_per_rev,
            },
            angle_offset_rad: self.angle_offset_rad,
            chain: self.chain,
            repair: self.repair,
            radius_uncertainty_in,
            ..ScanConfig::seed_laser(self.pq_in)
        }
    }
}

/// Where the stops' pitch and roll came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AttitudeSource {
    /// The angles the raw data file logged.
    RawFile,
    /// A calibrated accelerometer.
    Accelerometer,
}

impl AttitudeSource {
    /// The words of the summary and report: `raw file` or `accelerometer`.
    pub fn words(self) -> &'static str {
        match self {
            Self::RawFile => "raw file",
            Self::Accelerometer => "accelerometer",
        }
    }
}

/// A processed scan.
#[derive(Debug, Clone)]
pub struct ScanResult {
    /// The raw data file.
    pub raw_path: PathBuf,
    /// The path the robot wrote on the raw data file's first line.
    pub logged_path: String,
    /// The stops, with the attitude used.
    pub stops: Vec<StopInfo>,
    /// Angular stops per ring.
    pub stops_per_rev: u32,
    /// Records in the raw data file.
    pub records: usize,
    /// (stop, head, angular stop) slots without a record.
    pub missing_records: usize,
    /// |PQ|, inches.
    pub pq_in: f64,
    /// Where pitch and roll came from.
    pub attitude_source: AttitudeSource,
    /// Every laser image the records call for, in record order, with its outcome.
    pub images: Vec<LaserImage>,
    /// Image counts per head (`front`, `rear`); empty without laser images.
    pub image_counts: BTreeMap<&'static str, ImageCounts>,
    /// The laser series (when there are images), then the tactile series (when the records
    /// have tactile readings and they are not left out).
    pub series: Vec<SeriesResult>,
    /// Time spent on the images, seconds.
    pub peak_seconds: f64,
}

impl ScanResult {
    /// True when something was lost: an image missing, unreadable or without a model
    /// distance, a missing record, a point left unrepaired or a stop without a pose.
    pub fn has_failures(&self) -> bool {
        !self.failures().is_empty()
    }

    /// What was lost, one line per kind and head or source (what [`ScanResult::has_failures`]
    /// looks at): `front images: 3 missing, 1 unreadable, 0 without a model distance`.
    pub fn failures(&self) -> Vec<String> {
        let mut lines = Vec::new();
        for (head, c) in &self.image_counts {
            if c.missing + c.unreadable + c.model_failed > 0 {
                lines.push(format!(
                    "{head} images: {} missing, {} unreadable, {} without a model distance",
                    c.missing, c.unreadable, c.model_failed
                ));
            }
        }
        if self.missing_records > 0 {
            lines.push(format!(
                "{} (stop, head, angular stop) slots without a record",
                self.missing_records
            ));
        }
        for s in &self.series {
            let (unrepaired, without_pose) = (s.repair.unrepaired, s.stops_without_pose());
            if unrepaired + without_pose > 0 {
                lines.push(format!(
                    "{}: {unrepaired} points unrepaired, {without_pose} stops without a pose",
                    s.source.word()
                ));
            }
        }
        lines
    }

    /// The first problems of each head's images, front then rear, each naming its file.
    pub fn problems(&self) -> impl Iterator<Item = &str> {
        self.image_counts
            .values()
            .flat_map(|c| c.first_problems.iter().map(String::as_str))
    }
}

/// Processes a scan: the laser radii of every image through its head's model (when there are
/// images), the tactile radii of the records (unless left out), and for each source the
/// repaired series with every stop's pose, transform chain and ring geometry. `progress` hears
/// of every image.
///
/// Problems of single images, rings or stops do not stop the scan: they are kept in the result
/// (see [`ScanResult::images`], the stops' poses, [`ScanResult::has_failures`]).
///
/// # Errors
/// [`ScanError::NothingToProcess`] without images and tactile readings;
/// [`ScanError::AttitudeCount`] when the accelerometer stops do not match the records;
/// [`ScanError::RowsOutsideModel`] when the peak options ask a 1-D head model for rows other
/// than its calibration row (before any image is read);
/// [`ScanError::Pipe`] for a configuration laserprof-pipe rejects (a |PQ| that is not
/// positive); [`ScanError::Peak`] when the image threads cannot start.
pub fn process_scan(
    inputs: &ScanInputs,
    options: &ScanOptions,
    progress: &dyn Progress,
) -> Result<ScanResult, ScanError> {
    let records = &inputs.records;
    let layout = &records.layout;
    let tactile_zero = options.tactile_zero.filter(|_| records.has_tactile());
    if inputs.laser.is_none() && tactile_zero.is_none() {
        return Err(ScanError::NothingToProcess {
            path: records.path.clone(),
        });
    }
    let stops = match &inputs.accelerometer {
        Some(stops) if stops.len() != layout.stops.len() => {
            return Err(ScanError::AttitudeCount {
                expected: layout.stops.len(),
                given: stops.len(),
            });
        }
        Some(stops) => stops.clone(),
        None => layout.stops.clone(),
    };
    let attitudes: Vec<_> = stops.iter().map(attitude_of).collect();
    let mut series = Vec::new();
    let mut images = Vec::new();
    let mut image_counts = BTreeMap::new();
    let mut peak_seconds = 0.0;
    if let Some(laser) = &inputs.laser {
        let started = Instant::now();
        let run = laser_readings(
            &records.raw,
            layout,
            laser,
            &options.peak,
            options.rows_from_model,
            options.jobs,
            progress,
        )?;
        peak_seconds = started.elapsed().as_secs_f64();
        let config = options.series_config(layout.stops_per_rev, SEED_LASER_UNCERTAINTY_IN);
        let mut laser = process_series(&stops, &attitudes, &run.readings, &config)?;
        for (s, stop) in laser.stops.iter_mut().enumerate() {
            for (ring, fewest) in stop.rings.iter_mut().zip(&run.fewest_rows) {
                ring.rows_used = fewest[s];
            }
        }
        series.push(laser);
        images = run.images;
        image_counts = run.counts;
    }
    if let Some(zero) = &tactile_zero {
        let readings = tactile_readings(&records.raw, layout, zero);
        let config = options.series_config(layout.stops_per_rev, SEED_TACTILE_UNCERTAINTY_IN);
        series.push(process_series(&stops, &attitudes, &readings, &config)?);
    }
    Ok(ScanResult {
        raw_path: records.path.clone(),
        logged_path: records.raw.header.path.clone(),
        stops,
        stops_per_rev: layout.stops_per_rev,
        records: records.raw.records.len(),
        missing_records: layout.missing_records(),
        pq_in: options.pq_in,
        attitude_source: if inputs.accelerometer.is_some() {
            AttitudeSource::Accelerometer
        } else {
            AttitudeSource::RawFile
        },
        images,
        image_counts,
        series,
        peak_seconds,
    })
}
