//! Laser-line extraction from image files, one file at a time or in parallel batches.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Condvar, Mutex, PoisonError, mpsc};

use crate::background::{Background, BackgroundFrames};
use crate::noise::NoiseScratch;
use crate::profile::detect_reusing;
use crate::raster::{Channel, RowSpec};
use crate::{DetectorOptions, Peak, PeakError};

/// Everything that says how to find the laser in an image file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PeakOptions {
    /// The 1-D detector applied to each row's profile.
    pub detector: DetectorOptions,
    /// The channel that makes the profile.
    pub channel: Channel,
    /// The rows to analyse.
    pub rows: RowSpec,
    /// Average rows `row - band ..= row + band` (clipped to the image) into each profile.
    pub band: usize,
    /// A laser-off frame to subtract from each image's profiles (see [`Background`]).
    pub background: Option<Background>,
}

/// The outcome of one (image, row).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RowStatus {
    /// At least one peak was found.
    Ok,
    /// The row was read but no peak passed the detector.
    NoPeak,
    /// The file or the row could not be read; see the message.
    Error,
}

impl RowStatus {
    /// `ok`, `no_peak` or `error`, as written in the tool's output.
    pub fn as_str(self) -> &'static str {
        match self {
            RowStatus::Ok => "ok",
            RowStatus::NoPeak => "no_peak",
            RowStatus::Error => "error",
        }
    }
}

/// One output record: the result for one row of one image.
#[derive(Debug, Clone, PartialEq)]
pub struct RowRecord {
    /// The image file, as given.
    pub path: PathBuf,
    /// The row; `None` when the file could not be read and the row it was asked for depends
    /// on its height (the centre row, all rows).
    pub row: Option<usize>,
    /// Ok, no peak, or error.
    pub status: RowStatus,
    /// The selected peaks (empty unless the status is `Ok`), in pixels along the row.
    pub peaks: Vec<Peak>,
    /// How many peaks the detector found before selection.
    pub peaks_found: usize,
    /// The window width used by the `ni` detector (after the fallback), if it ran.
    pub width_used: Option<usize>,
    /// The threshold the detector applied to the row ([`crate::Detection::threshold`]);
    /// `None` when the row could not be read.
    pub threshold: Option<f64>,
    /// Empty when `Ok`; otherwise what happened, naming the file.
    pub message: String,
}

impl RowRecord {
    fn error(path: &Path, row: Option<usize>, err: &PeakError) -> Self {
        Self {
            path: path.to_path_buf(),
            row,
            status: RowStatus::Error,
            peaks: Vec::new(),
            peaks_found: 0,
            width_used: None,
            threshold: None,
            message: err.to_string(),
        }
    }
}

/// Finds the laser in the requested rows of one image file: one record per requested row,
/// in request order, or, when the file cannot be read, one error record per requested row
/// (a single record with `row: None` for the centre row or all rows). Never fails and never
/// panics on bad input: every problem becomes an error record, a background frame that is
/// missing or does not match the image included.
pub fn detect_file(path: &Path, options: &PeakOptions) -> Vec<RowRecord> {
    detect_file_with(path, options, &BackgroundFrames::prepare(options))
}

/// [`detect_file`] with the run's background frames already prepared.
fn detect_file_with(
    path: &Path,
    options: &PeakOptions,
    backgrounds: &BackgroundFrames,
) -> Vec<RowRecord> {
    let mut detector = options.detector.clone();
    let mut scratch = NoiseScratch::default();
    let mut records: Vec<Option<RowRecord>> = Vec::new();
    let read = backgrounds.read_laser_rows(path, options, |index, row, profile, saturation| {
        detector.saturation = saturation;
        let record = match profile.and_then(|p| detect_reusing(p, &detector, &mut scratch)) {
            Err(err) => RowRecord::error(path, Some(row), &err),
            Ok(found) => RowRecord {
                path: path.to_path_buf(),
                row: Some(row),
                status: if found.peaks.is_empty() {
                    RowStatus::NoPeak
                } else {
                    RowStatus::Ok
                },
                peaks: found.peaks,
                peaks_found: found.peaks_found,
                width_used: found.width_used,
                threshold: Some(found.threshold),
                message: String::new(),
            },
        };
        if records.len() <= index {
            records.resize_with(index + 1, || None);
        }
        records[index] = Some(record);
    });
    match read {
        // Every requested row is handed over exactly once.
        Ok(()) => records.into_iter().flatten().collect(),
        Err(err) => match options.rows.known_rows() {
            Some(rows) => rows
                .into_iter()
                .map(|r| RowRecord::error(path, Some(r), &err))
                .collect(),
            None => vec![RowRecord::error(path, None, &err)],
        },
    }
}

/// Images in flight (claimed by a worker, or done and waiting for their turn in the output) per
/// worker thread: enough to keep every thread busy past a slow file, few enough that memory
/// stays bounded by the window, not by the batch.
const IMAGES_PER_THREAD_IN_FLIGHT: usize = 8;

/// Claims of the bounded pipeline: workers take input indices in order, but never more than
/// `window` ahead of the last image handed to the sink.
struct Claims {
    next: usize,
    delivered: usize,
    stop: bool,
}

/// Runs [`detect_file`] over `paths` on `jobs` threads (0: one per core) and hands each
/// image's records to `sink(index, records)` in input order, as soon as every earlier image
/// is done. At most `jobs x 8` images are in flight at once, however many paths there are, so
/// memory does not grow with the batch. The records are identical for every thread count.
///
/// ```
/// use laserprof_peak::{detect_batch, PeakOptions, RowStatus};
/// let paths = ["/no/such/image.png"];
/// let mut seen = Vec::new();
/// detect_batch(&paths, &PeakOptions::default(), 2, |index, records| {
///     seen.push((index, records[0].status));
///     Ok::<(), laserprof_peak::PeakError>(())
/// })
/// .unwrap();
/// assert_eq!(seen, vec![(0, RowStatus::Error)]);
/// ```
///
/// # Errors
/// [`PeakError::ThreadPool`] (converted into `E`) when the threads cannot start, or the first
/// error `sink` returns, which stops the batch (images already being read are finished and
/// dropped).
pub fn detect_batch<P, E, F>(
    paths: &[P],
    options: &PeakOptions,
    jobs: usize,
    sink: F,
) -> Result<(), E>
where
    P: AsRef<Path> + Sync,
    E: From<PeakError>,
    F: FnMut(usize, Vec<RowRecord>) -> Result<(), E>,
{
    let backgrounds = BackgroundFrames::prepare(options);
    ordered_batch(
        paths,
        jobs,
        |path| detect_file_with(path, options, &backgrounds),
        sink,
    )
}

/// Runs `work` over `paths` on `jobs` threads (0: one per core) and hands each result to
/// `sink(index, result)` in input order, as soon as every earlier one is done, with at most
/// `jobs x 8` inputs in flight (the engine of [`detect_batch`] and of the ring extraction).
///
/// # Errors
/// [`PeakError::ThreadPool`] (converted into `E`) when the threads cannot start, or the first
/// error `sink` returns, which stops the batch.
pub(crate) fn ordered_batch<P, T, E, W, F>(
    paths: &[P],
    jobs: usize,
    work: W,
    mut sink: F,
) -> Result<(), E>
where
    P: AsRef<Path> + Sync,
    T: Send,
    E: From<PeakError>,
    W: Fn(&Path) -> T + Sync,
    F: FnMut(usize, T) -> Result<(), E>,
{
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| PeakError::ThreadPool {
            jobs,
            detail: e.to_string(),
        })?;
    let threads = pool.current_num_threads().max(1);
    let window = threads * IMAGES_PER_THREAD_IN_FLIGHT;
    let claims = Mutex::new(Claims {
        next: 0,
        delivered: 0,
        stop: false,
    });
    let turn = Condvar::new();
    // A poisoned lock can only come from a panic in another worker, which rayon re-raises
    // anyway; the counters themselves are always consistent.
    let lock = || claims.lock().unwrap_or_else(PoisonError::into_inner);
    let (done_tx, done_rx) = mpsc::channel::<(usize, T)>();
    pool.in_place_scope(|scope| {
        for _ in 0..threads {
            let done_tx = done_tx.clone();
            let (lock, turn, work) = (&lock, &turn, &work);
            scope.spawn(move |_| {
                loop {
                    let index = {
                        let mut c = lock();
                        while !c.stop && c.next < paths.len() && c.next >= c.delivered + window {
                            c = turn.wait(c).unwrap_or_else(PoisonError::into_inner);
                        }
                        if c.stop || c.next >= paths.len() {
                            break;
                        }
                        c.next += 1;
                        c.next - 1
                    };
                    let result = work(paths[index].as_ref());
                    if done_tx.send((index, result)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(done_tx);
        // The caller's thread puts the records back in input order.
        let mut waiting: BTreeMap<usize, T> = BTreeMap::new();
        let mut expected = 0;
        let mut outcome = Ok(());
        for (index, result) in done_rx {
            waiting.insert(index, result);
            // The sink runs without the lock, so workers keep claiming while it writes.
            while let Some(result) = waiting.remove(&expected) {
                if outcome.is_ok() {
                    outcome = sink(expected, result);
                }
                expected += 1;
            }
            let mut c = lock();
            c.delivered = expected;
            c.stop |= outcome.is_err();
            drop(c);
            turn.notify_all();
        }
        outcome
    })
}
