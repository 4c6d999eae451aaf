//! laserprof-peak: 1-D sub-pixel peak detectors, raster sources, laser-line extraction and
//! the parallel batch engine.
//!
//! # Conventions
//!
//! - Image pixel (0, 0) is the centre of the top-left pixel, u right, v down. A row's profile
//!   is indexed by u; sample `i` is pixel `i`, which covers `[i - 0.5, i + 0.5]`. Every
//!   location is a fractional pixel index in that coordinate; rows are 0-based (row 384 of a
//!   768-row image is the dissertation's "384th raster", the default centre row `height / 2`).
//! - Amplitudes are in the image's sample units (0–255, 0–65535, or EXR floats); second
//!   derivatives are per pixel squared (dt = 1), negative for peaks, positive for valleys.
//! - `f64` throughout.
//!
//! # The public API
//!
//! - 1-D: [`detect`] (`&[f64]`, [`DetectorOptions`]) -> [`Detection`] `{ peaks, peaks_found,
//!   width_used }`; [`ni_peaks`] and [`find_peaks`] for all peaks of one method; [`select`].
//! - Images: [`read_rows`] -> [`ImageRows`] (profiles of a [`Channel`] for a [`RowSpec`], band
//!   averaged).
//! - Backgrounds: [`PeakOptions::background`], a laser-off frame ([`Background`]) subtracted
//!   from every image, or each image's own, named by a [`BackgroundPattern`].
//! - A red laser on a bright scene: with a laser-off frame, [`Channel::Red`] less the frame;
//!   without one, [`Channel::RedLine`] (candidates from where red dominates, location from the
//!   intensity core), not a colour difference alone, whose peak a clipped white-ish core or
//!   half-resolution colour moves off the line.
//! - Files: [`detect_file`] (`&Path`, [`PeakOptions`]) -> `Vec<`[`RowRecord`]`>`, and
//!   [`detect_batch`] (paths, options, jobs, sink) — the same records in input order on any
//!   number of threads, streamed to `sink(index, records)`.
//! - Tables (feature `table`): [`table::write_detect_table`] writes the records as CSV or JSON
//!   lines, whole or as one shard of a run, and [`table::merge_shards`] puts shards back
//!   together byte for byte.
//! - Command line (feature `cli`): [`cli::PeakArgs`] and [`cli::DetectorArgs`], the flags of
//!   every tool that detects peaks, mapping onto [`PeakOptions`] and [`DetectorOptions`].
//!
//! # Methods
//!
//! [`Method::Ni`] (default), [`Method::Parabolic3`], [`Method::Gauss3`], [`Method::Com`],
//! [`Method::BlaisRioux`] and [`Method::GaussFit`]. `gauss-fit` is the accurate one, the method to use for
//! accuracy: it is the least-squares (maximum-likelihood under Gaussian noise) fit of the
//! pixel-integrated Gaussian on a local linear or quadratic background (window +-5 sigma), so it
//! has no bias on exact stripes over sloped, curved backgrounds and comes near the Cramér–Rao
//! bound in noise; clipped samples (at or above [`DetectorOptions::saturation`], set to the
//! image's full scale automatically) enter as censored ("at least the level"), so it stays
//! accurate on saturated, flat-topped stripes (the rules are in the `fit` module's source). The non-NI methods start from the local maxima (the middle of a
//! plateau) at or above the threshold that have a lower sample on each side (`com`: from the
//! runs of samples at or above the threshold) and report a peak only when its amplitude is at
//! or above the threshold. `gauss-fit` fits at most [`GAUSS_FIT_MAX_CANDIDATES`] (16)
//! candidates per profile, those with the highest samples, and gives one peak per stripe: two
//! fits closer than the larger of their fitted widths (sigma) and of one sample are one stripe
//! (speckle splits a stripe's top into several local maxima, and a candidate's wide window can
//! walk its fit to a brighter stripe beside it), of which the brighter is kept. Every method
//! gives its peaks in order of location.
//!
//! # The threshold
//!
//! By default ([`DetectorOptions::threshold`] `None`) each profile gets its own threshold from
//! its noise, [`noise_threshold`]: the median of its samples plus [`NOISE_THRESHOLD_SIGMAS`]
//! (5) noise standard deviations, the noise being 1.4826 x the median absolute deviation of
//! the first differences / sqrt 2 (a slope or a smooth texture barely changes the differences;
//! the few large ones on a stripe's flanks do not move their median). On pure Gaussian noise a
//! row of 1024 samples then shows a false peak about 3 times in 10,000, and a stripe of 10 x
//! the noise clears the threshold by as many standard deviations. A threshold given explicitly
//! is used as is; a threshold at or below the background (0 on an 8-bit image) keeps every
//! local maximum of the noise.
//!
//! # The NI detector
//!
//! The dissertation used LabVIEW's Peak Detector VI, whose documentation leaves several rules open.
//! [`ni_peaks`] resolves them as follows:
//!
//! 1. **Width** is coerced to at least 3. A profile shorter than the width has no window and
//!    so no peak (the fallback then tries smaller widths).
//! 2. **Windows**: a least-squares quadratic `a0 + a1 t + a2 t^2` is fitted to every run of
//!    `width` consecutive samples — the window advances one sample at a time — with `t`
//!    measured from the window's centre (a half-integer for even widths).
//! 3. **Acceptance**: a peak lies where the fitted slope `a1` changes sign from positive to
//!    negative between windows (windows of exactly zero slope in between belong to the same
//!    change). Of the windows from the last positive slope to the first negative one, the one
//!    with negative curvature (`a2 < 0`) whose vertex `-a1 / (2 a2)` lies nearest its own
//!    centre gives the peak: location = centre + vertex, amplitude = the fitted value at the
//!    vertex `a0 - a1^2 / (4 a2)`, second derivative = `2 a2`. The peak is kept when the
//!    vertex lies within the window (`|vertex| <= width / 2`), inside the profile, and the
//!    fitted amplitude is at or above the threshold (NI: "peaks with heights lower than the
//!    threshold are ignored").
//! 4. **Duplicates**: each sign change gives at most one peak, so a true peak is reported
//!    once.
//!    On a flat (saturated) top the windows inside the plateau have no curvature, so the peak
//!    comes from a window at the plateau's edge and is biased (see BENCHMARKS.md): use
//!    `gauss-fit` for saturated stripes.
//! 5. **Edges**: when the first non-zero slope is negative, the peak may lie in the first
//!    half-window: the windows up to it are tested as in 3; likewise a last slope that is
//!    positive tests the windows from it to the end. When every slope is exactly zero (one
//!    symmetric window), all windows are tested.
//! 6. **Valleys** are the peaks of the negated profile with the negated threshold ("valleys
//!    with troughs above the threshold are ignored"); their second derivatives are positive.
//! 7. **Fallback** (the dissertation's, section 6.1.4): when nothing is found and
//!    [`DetectorOptions::fallback`] is on (the default), the width is decremented by one down
//!    to 3 and the search repeated; [`Detection::width_used`] records the width that ran last.
//!
//! ```
//! use laserprof_peak::{detect, DetectorOptions, Method, Selection};
//! // Two stripes; the dissertation keeps the one of largest amplitude.
//! let y: Vec<f64> = (0..60)
//!     .map(|i| {
//!         let x = i as f64;
//!         200.0 * (-(x - 20.3f64).powi(2) / 8.0).exp() + 90.0 * (-(x - 45.0f64).powi(2) / 8.0).exp()
//!     })
//!     .collect();
//! let ni = detect(&y, &DetectorOptions::default()).unwrap();
//! assert_eq!(ni.peaks_found, 2);
//! assert!((ni.peaks[0].location - 20.3).abs() < 0.05);
//! let fit = detect(&y, &DetectorOptions { method: Method::GaussFit, selection: Selection::All,
//!     ..DetectorOptions::default() }).unwrap();
//! assert_eq!(fit.peaks.len(), 2);
//! ```

mod background;
mod batch;
mod channel_expr;
#[cfg(feature = "cli")]
pub mod cli;
mod completeness;
mod erf_table;
mod error;
mod fit;
mod folder;
mod noise;
mod profile;
mod raster;
mod red_line;
pub mod rings;
#[cfg(feature = "table")]
pub mod table;

pub use background::{Background, BackgroundPattern, NameField, TemplatePiece};
pub use batch::{PeakOptions, RowRecord, RowStatus, detect_batch, detect_file};
pub use completeness::image_truncation;
pub use error::PeakError;
pub use folder::{IMAGE_EXTENSIONS, has_image_extension, list_image_folder};
pub use noise::{NOISE_THRESHOLD_SIGMAS, noise_threshold};
pub use profile::{
    Detection, DetectorOptions, GAUSS_FIT_MAX_CANDIDATES, Method, Peak, Polarity, Selection,
    detect, find_peaks, ni_peaks, select,
};
pub use raster::{Channel, ImageRows, RowSpec, read_decoded, read_rows};
