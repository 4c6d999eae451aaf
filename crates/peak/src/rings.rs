//! Radial extraction of ring-laser images: the ring's point on each of N rays from a centre,
//! with the same channels, laser-off frames and 1-D detectors as the rows of `detect`.
//!
//! # Rays
//!
//! Pixel (0, 0) is the centre of the top-left pixel, u right, v down. Ray `k` of `N` leaves the
//! centre at `angle_deg = 360 k / N`, counter-clockwise as seen, 0 along +u and 90 up: its point
//! at distance `r` is `centre + r (cos a, -sin a)`. Its profile is the channel (less the
//! laser-off frame) sampled bilinearly at the distances `r = j x step`, `j >= 1`, that lie inside
//! the image's grid of pixel centres (`[0, width - 1] x [0, height - 1]`); the default step is
//! 1 px, so the detectors see a profile in the pixel units they are tuned for (their windows,
//! widths and noise rule), and a location `x` along it is the distance `first + x step`. A sample
//! is clipped when one of the four pixels it interpolates is (by the row reader's rule): the
//! profile's saturation level is the lowest value among such samples, so `gauss-fit` leaves them
//! out as it does on rows.
//!
//! # The centre
//!
//! [`RingOptions::centre`], or estimated from the image: a coarse pass of [`COARSE_RAYS`] rays
//! from the image's centre, the ring found on it as below, the ellipse through its points
//! (algebraic, by the SVD, refitted without outliers; with a second curve in view, first
//! through the brighter of the two curves' points on each ray both are on, whichever curve
//! holds it, then through the points of either curve near that ellipse), the ellipse's centre
//! (when that ellipse is missing or does not contain the image's centre, whose rays cross the
//! ring twice or not at all, coarse passes from inside the ring: the first from the centre of
//! the circle through the ring's points (else their mean), each next one from the last one's
//! ellipse centre, until that centre lies within 2 px of its pass's start, at most 4), then the
//! full pass from there. With a second curve on the full pass, the ring is refound
//! among the candidates within 4 gates of that same ellipse (the curve found first can mix the
//! ring and its reflection), then once more within 4 gates of the ellipse through the refound
//! ring's own points (a first curve that is no ring at all, a lit wall's texture, pulls the
//! first ellipse off the ring over whole sectors), and the second curve is sought again beside
//! it. The first record
//! of each image (ray 0) says which centre was used in its message (`centre U,V (given)` or
//! `(estimated ...)`).
//!
//! # Choosing the ring's peak on each ray
//!
//! Every peak the detector finds on a ray is a candidate. With `gauss-fit` the candidates are
//! first screened: every local maximum at or above the ray's threshold that also stands 5 noise
//! SDs above the higher of its two flanks' lowest samples within 10 samples, located by its
//! 3-point parabola (no cap on their number); the ring is chosen among them as below, then the fit runs
//! on the screened candidates within 4 gates of the ring's curve (and of a second curve's),
//! those whose fit fails are dropped, and the choice is made again on the fitted peaks, until
//! every candidate it rests on is fitted. The points given are the fit's; the fits of the
//! wall's own maxima that no curve comes near (on a lit, textured wall most of them, and
//! most of those fits fail) are never run. The ring is the smooth closed curve `r(angle)` (a Fourier series
//! of at most [`RingOptions::harmonics`] harmonics about the centre) that the most rays agree
//! on: a seeded random-sample search of second-order curves through 5 candidates of rays spread
//! around the circle (each ray's candidate drawn with probability in proportion to its height
//! beyond the ray's threshold, so that the ring's peaks are drawn far more often than a lit
//! wall's many faint maxima), scored on a subset of rays within 4 gates, then least-squares refits
//! (Givens QR) over the nearest candidates, the gate narrowing to 3 robust standard deviations of
//! the residuals and never below [`RingOptions::gate`], the order raised as far as the widest
//! gap between the rays that see the ring allows (`pi / gap` harmonics). Each ray then keeps the
//! candidate nearest the curve if it lies within the gate (`ok`); a ray whose candidates all lie
//! off it is `off_ring`, one with none `no_peak`: no point is ever made up. An image on which
//! fewer than [`MIN_RING_RAYS`] rays (and 5 % of them) agree on a curve has no ring: every ray
//! is `no_ring`. When the candidates left off the curve agree on a second curve (a reflection, a
//! second ring) on at least half as many rays, the ring is the brighter of the two (the one
//! with the larger peak on most of the rays both are on: a reflection is a dimmer copy, however
//! many rays see it), the other's peaks are never taken, and ray 0's message names it.
//!
//! # A centre outside the ring
//!
//! A given centre can lie outside the ring: each ray then crosses it twice or not at all. When
//! the centre lies outside the ellipse through the ring's points, each ray keeps the candidate
//! at the first crossing of that ellipse inside the image and its message names the other
//! crossing; a ray that misses the ellipse is `no_peak` (see the `crossing` module).

use std::cell::RefCell;
use std::ops::Range;
use std::path::{Path, PathBuf};

use crate::background::BackgroundFrames;
use crate::batch::ordered_batch;
use crate::noise::NoiseScratch;
use crate::profile::{Screened, detect_reusing, refine_screened, screen_reusing};
use crate::raster::RowSpec;
use crate::{
    Background, Channel, DetectorOptions, Method, Peak, PeakError, PeakOptions, Polarity, Selection,
};

mod crossing;
mod curve;
mod plane;
#[cfg(feature = "table")]
pub mod table;

use curve::{RadiusCurve, fit_radius_curve};
use plane::{ChannelPlane, RaySpan};

/// The columns of a ring record, in order (the table's header, and what readers of ring
/// tables require).
pub const RING_COLUMNS: [&str; 10] = [
    "path",
    "ray",
    "angle_deg",
    "status",
    "u",
    "v",
    "radius_px",
    "amplitude",
    "width_used",
    "message",
];

/// Rays of the coarse pass that estimates the centre.
pub const COARSE_RAYS: usize = 180;
/// Most coarse passes from inside the ring when the image's centre lies outside it.
const INSIDE_PASSES: usize = 4;
/// A coarse pass from inside the ring whose ellipse centre lies this near its start (px)
/// ends the passes.
const SETTLED_CENTRE_PX: f64 = 2.0;
/// The fewest rays that must agree on a curve for an image to have a ring (and at least 5 % of
/// the rays).
pub const MIN_RING_RAYS: usize = 12;
/// The most rays accepted (a ray every 0.00036 degrees).
pub const MAX_RAYS: usize = 1_000_000;
/// The range of the sampling step along a ray, px.
pub const STEP_RANGE: std::ops::RangeInclusive<f64> = 0.1..=4.0;
/// The range of the gate, px.
pub const GATE_RANGE: std::ops::RangeInclusive<f64> = 0.1..=100.0;
/// The most harmonics of the ring's curve.
pub const MAX_HARMONICS: usize = 32;

/// How to extract a ring from an image.
#[derive(Debug, Clone, PartialEq)]
pub struct RingOptions {
    /// The 1-D detector applied to each ray's profile; its selection is ignored (every peak is
    /// a candidate, the ring's curve chooses) and its saturation is the level of the image's
    /// colours.
    pub detector: DetectorOptions,
    /// The channel that makes the profiles.
    pub channel: Channel,
    /// A laser-off frame subtracted from each image (see [`Background`]).
    pub background: Option<Background>,
    /// How many rays, at `360 k / rays` degrees.
    pub rays: usize,
    /// The rays' centre (u, v) in pixels; `None`: estimated from each image.
    pub centre: Option<(f64, f64)>,
    /// The distance between samples along a ray, px.
    pub step: f64,
    /// How far (px, along the ray) a candidate may lie from the ring's curve and be kept.
    pub gate: f64,
    /// The most harmonics of the ring's curve `r(angle)`.
    pub harmonics: usize,
}

impl Default for RingOptions {
    /// `gauss-fit` with the threshold from each profile's noise, red, no background, 1080 rays
    /// from an estimated centre, step 1 px, gate 2 px, up to 6 harmonics.
    fn default() -> Self {
        Self {
            detector: DetectorOptions {
                method: Method::GaussFit,
                ..DetectorOptions::default()
            },
            channel: Channel::Red,
            background: None,
            rays: 1080,
            centre: None,
            step: 1.0,
            gate: 2.0,
            harmonics: 6,
        }
    }
}

impl RingOptions {
    /// Checks the numbers against their ranges.
    ///
    /// # Errors
    /// [`PeakError::InvalidOption`] naming the option and its allowed range.
    pub fn check(&self) -> Result<(), PeakError> {
        let bad = |what: String| Err(PeakError::InvalidOption(what));
        if !(1..=MAX_RAYS).contains(&self.rays) {
            return bad(format!("rays {} is outside 1..={MAX_RAYS}", self.rays));
        }
        if !STEP_RANGE.contains(&self.step) {
            return bad(format!(
                "step {} px is outside {}..={} px",
                self.step,
                STEP_RANGE.start(),
                STEP_RANGE.end()
            ));
        }
        if !GATE_RANGE.contains(&self.gate) {
            return bad(format!(
                "gate {} px is outside {}..={} px",
                self.gate,
                GATE_RANGE.start(),
                GATE_RANGE.end()
            ));
        }
        if !(1..=MAX_HARMONICS).contains(&self.harmonics) {
            return bad(format!(
                "harmonics {} is outside 1..={MAX_HARMONICS}",
                self.harmonics
            ));
        }
        if let Some((u, v)) = self.centre
            && !(u.is_finite() && v.is_finite())
        {
            return bad(format!("centre {u},{v} is not a finite point"));
        }
        Ok(())
    }

    /// The row reader's options for the whole image: every row on its own.
    fn row_options(&self) -> PeakOptions {
        PeakOptions {
            detector: self.detector.clone(),
            channel: self.channel,
            rows: RowSpec::All,
            band: 0,
            background: self.background.clone(),
        }
    }

    /// The angle of ray `k`, degrees.
    pub fn angle_deg(&self, ray: usize) -> f64 {
        360.0 * ray as f64 / self.rays as f64
    }
}

/// The outcome of one (image, ray).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RayStatus {
    /// The ring's point on the ray.
    Ok,
    /// No peak on the ray (the ring hidden, beyond the image, or the ray outside it).
    NoPeak,
    /// Peaks, but none on the ring's curve (within the gate): a reflection, a highlight; or
    /// one on it that stands alone amid rays without a point (an isolated point: the message
    /// says so).
    OffRing,
    /// The image has no ring: too few rays agree on a curve.
    NoRing,
    /// The file could not be read, or the profile not searched; see the message.
    Error,
}

impl RayStatus {
    /// `ok`, `no_peak`, `off_ring`, `no_ring` or `error`, as written in the table.
    pub fn as_str(self) -> &'static str {
        match self {
            RayStatus::Ok => "ok",
            RayStatus::NoPeak => "no_peak",
            RayStatus::OffRing => "off_ring",
            RayStatus::NoRing => "no_ring",
            RayStatus::Error => "error",
        }
    }
}

/// The ring's point on one ray.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayPoint {
    /// Image position, px.
    pub u: f64,
    /// Image position, px.
    pub v: f64,
    /// Distance from the centre along the ray, px.
    pub radius: f64,
    /// The detector's amplitude of the peak, in the profile's units.
    pub amplitude: f64,
}

/// One output record: the result for one ray of one image.
#[derive(Debug, Clone, PartialEq)]
pub struct RayRecord {
    /// The image file, as given.
    pub path: PathBuf,
    /// The ray's index, `0..rays`.
    pub ray: usize,
    /// The ray's angle, degrees counter-clockwise from +u.
    pub angle_deg: f64,
    /// What was found.
    pub status: RayStatus,
    /// The ring's point (`Some` exactly when the status is `Ok`).
    pub point: Option<RayPoint>,
    /// The `ni` detector's window width after its fallback, if it ran.
    pub width_used: Option<usize>,
    /// Why there is no point; on ray 0 also the centre used. Empty otherwise.
    pub message: String,
}

/// A peak on a ray: its distance from the centre and amplitude.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    radius: f64,
    amplitude: f64,
    /// `Some`: a screened `gauss-fit` candidate (its radius and amplitude the 3-point
    /// parabola's), not yet fitted; `None`: the detector's peak.
    screened: Option<Screened>,
}

impl Candidate {
    /// The candidate of a peak at sample location `peak.location` of a profile with `span`.
    fn on(span: &RaySpan, step: f64, peak: &Peak, screened: Option<Screened>) -> Self {
        Self {
            radius: span.first + peak.location * step,
            amplitude: peak.amplitude,
            screened,
        }
    }
}

/// One ray's profile as searched.
struct RayScan {
    angle: f64,
    span: RaySpan,
    /// Its candidates in the pass's list.
    candidates: Range<usize>,
    /// Its samples in the scratch's profiles (kept while the pass has screened candidates).
    samples: Range<usize>,
    /// The detector's threshold on the profile.
    threshold: f64,
    width_used: Option<usize>,
    error: Option<PeakError>,
}

/// Every ray of one pass.
struct Pass {
    centre: (f64, f64),
    rays: Vec<RayScan>,
    candidates: Vec<Candidate>,
}

impl Pass {
    fn candidates(&self, ray: usize) -> &[Candidate] {
        &self.candidates[self.rays[ray].candidates.clone()]
    }

    /// The image point of candidate `c` of ray `ray`.
    fn point(&self, ray: usize, c: Candidate) -> RayPoint {
        let (sin, cos) = self.rays[ray].angle.sin_cos();
        RayPoint {
            u: self.centre.0 + c.radius * cos,
            v: self.centre.1 - c.radius * sin,
            radius: c.radius,
            amplitude: c.amplitude,
        }
    }
}

thread_local! {
    /// Each thread's buffers, reused from image to image: a frame's profiles take megabytes,
    /// and fresh pages for them on every frame cost more than sampling a tenth of its rays.
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

/// Buffers reused from pass to pass.
#[derive(Default)]
struct Scratch {
    /// Every ray's samples, ray after ray.
    profiles: Vec<f64>,
    spans: Vec<(RaySpan, Range<usize>)>,
    screened: Vec<Screened>,
    noise: NoiseScratch,
}

/// Samples and searches `count` rays from `centre`. With `gauss-fit` (peaks) the candidates
/// are screened, not fitted ([`crate::profile::screen_reusing`]): [`settle`] fits those the
/// ring's choice needs.
fn scan_rays(
    plane: &ChannelPlane,
    centre: (f64, f64),
    count: usize,
    options: &RingOptions,
    scratch: &mut Scratch,
) -> Pass {
    let mut detector = options.detector.clone();
    detector.selection = Selection::All;
    let screen = detector.method == Method::GaussFit && detector.polarity == Polarity::Peaks;
    let mut rays = Vec::with_capacity(count);
    let mut candidates = Vec::new();
    let angles: Vec<f64> = (0..count)
        .map(|k| (360.0 * k as f64 / count as f64).to_radians())
        .collect();
    scratch.profiles.clear();
    plane.sample_rays(
        centre,
        &angles,
        options.step,
        &mut scratch.profiles,
        &mut scratch.spans,
    );
    for (&angle, (span, samples)) in angles.iter().zip(&scratch.spans) {
        let profile = &scratch.profiles[samples.clone()];
        let start = candidates.len();
        let (mut width_used, mut error, mut threshold) = (None, None, f64::NAN);
        detector.saturation = span.clip_level;
        if profile.is_empty() {
            // The ray misses the image: no samples, no candidates.
        } else if screen {
            match screen_reusing(
                profile,
                &detector,
                &mut scratch.noise,
                &mut scratch.screened,
            ) {
                Ok(t) => {
                    threshold = t;
                    candidates.extend(
                        scratch
                            .screened
                            .iter()
                            .map(|c| Candidate::on(span, options.step, &c.peak, Some(*c))),
                    );
                }
                Err(err) => error = Some(err),
            }
        } else {
            match detect_reusing(profile, &detector, &mut scratch.noise) {
                Ok(found) => {
                    width_used = found.width_used;
                    threshold = found.threshold;
                    candidates.extend(
                        found
                            .peaks
                            .iter()
                            .map(|p| Candidate::on(span, options.step, p, None)),
                    );
                }
                Err(err) => error = Some(err),
            }
        }
        rays.push(RayScan {
            angle,
            span: *span,
            candidates: start..candidates.len(),
            samples: samples.clone(),
            threshold,
            width_used,
            error,
        });
    }
    Pass {
        centre,
        rays,
        candidates,
    }
}

/// What was decided on a pass: the ring, a second curve beside it, and (for a centre outside
/// the ring) the rays' crossings of its ellipse.
struct Decision {
    ring: Option<RingFit>,
    second: Option<RingFit>,
    crossings: Option<crossing::NearerCrossings>,
}

/// Decides `pass` until every candidate the decision rests on is the detector's own: each
/// round fits the screened candidates within 4 gates of the ring's or the second curve's
/// radius curve, or taken at a crossing, dropping those whose fit fails, and decides again.
/// The screening only spares the fits of candidates no curve comes near (on a lit, textured
/// wall most local maxima above the threshold are the wall's, and most of their fits fail);
/// the points given are the detector's.
fn settle(
    pass: &mut Pass,
    profiles: &[f64],
    options: &RingOptions,
    decide: impl Fn(&Pass) -> Decision,
) -> Decision {
    loop {
        let decision = decide(pass);
        let loose = 4.0 * options.gate;
        let curves: Vec<&RadiusCurve> = [&decision.ring, &decision.second]
            .into_iter()
            .flatten()
            .map(|fit| &fit.curve)
            .collect();
        let mut wanted = vec![false; pass.candidates.len()];
        for (k, scan) in pass.rays.iter().enumerate() {
            for (i, c) in pass.candidates(k).iter().enumerate() {
                wanted[scan.candidates.start + i] = c.screened.is_some()
                    && curves
                        .iter()
                        .any(|curve| (c.radius - curve.radius(scan.angle)).abs() <= loose);
            }
        }
        if let Some(crossings) = &decision.crossings {
            for (k, i) in crossings.chosen() {
                let at = pass.rays[k].candidates.start + i;
                wanted[at] |= pass.candidates[at].screened.is_some();
            }
        }
        if !wanted.contains(&true) {
            return decision;
        }
        refine(pass, profiles, options, &wanted);
    }
}

/// Fits the detector to the `wanted` screened candidates (flags over the pass's list) and
/// drops those whose fit fails; the others stay as they are.
fn refine(pass: &mut Pass, profiles: &[f64], options: &RingOptions, wanted: &[bool]) {
    let mut candidates = Vec::with_capacity(pass.candidates.len());
    for scan in &mut pass.rays {
        let profile = &profiles[scan.samples.clone()];
        let start = candidates.len();
        for at in scan.candidates.clone() {
            let c = pass.candidates[at];
            match c.screened {
                Some(screened) if wanted[at] => {
                    let fitted =
                        refine_screened(profile, &screened, scan.threshold, scan.span.clip_level);
                    candidates
                        .extend(fitted.map(|p| Candidate::on(&scan.span, options.step, &p, None)));
                }
                _ => candidates.push(c),
            }
        }
        // In order along the ray, as the detector gives them.
        candidates[start..].sort_by(|a: &Candidate, b: &Candidate| a.radius.total_cmp(&b.radius));
        scan.candidates = start..candidates.len();
    }
    pass.candidates = candidates;
}

/// A small, seeded generator (SplitMix64) for the curve search: the same choices on every run
/// and platform.
struct SplitMix(u64);

impl SplitMix {
    /// A uniform draw from `[0, 1)`.
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A uniform draw from `0..n` (0 when `n` is 0).
    fn below(&mut self, n: usize) -> usize {
        (self.unit() * n as f64) as usize % n.max(1)
    }

    /// An item of `items` drawn with probability proportional to its `weight` (uniformly when
    /// every weight is 0); `None` when there are none.
    fn weighted<T: Copy>(
        &mut self,
        mut items: impl Iterator<Item = T> + Clone,
        weight: impl Fn(T) -> f64,
    ) -> Option<T> {
        let total: f64 = items.clone().map(&weight).sum();
        if total > 0.0 {
            let mut left = self.unit() * total;
            // The last item with a weight when rounding leaves `left` a hair above the sum.
            let mut last = None;
            for item in items {
                let w = weight(item);
                if w > 0.0 {
                    left -= w;
                    last = Some(item);
                    if left < 0.0 {
                        break;
                    }
                }
            }
            last
        } else {
            let count = items.clone().count();
            items.nth(self.below(count))
        }
    }
}

/// Most samples of the curve search.
const SEARCH_TRIALS: usize = 400;
/// Rays the search scores each curve on (evenly spaced among the rays with candidates).
const SEARCH_SCORED_RAYS: usize = 120;
/// Least-squares refits after the search.
const REFITS: usize = 6;

/// The ring's curve on a pass, and how many rays lie on it.
struct RingFit {
    curve: RadiusCurve,
    /// Per ray: the candidate index (within the ray's) on the curve within the gate.
    chosen: Vec<Option<usize>>,
    support: usize,
}

/// The candidate of `candidates` nearest `radius`, and its distance.
fn nearest(candidates: &[Candidate], radius: f64) -> Option<(usize, f64)> {
    candidates
        .iter()
        .enumerate()
        .map(|(i, c)| (i, (c.radius - radius).abs()))
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

/// The fewest rays that make a ring among `rays`.
fn min_support(rays: usize) -> usize {
    MIN_RING_RAYS.max(rays.div_ceil(20))
}

/// Finds the ring's curve among the candidates of the rays for which `usable(ray)` holds.
fn find_ring(
    pass: &Pass,
    options: &RingOptions,
    usable: &dyn Fn(usize, usize) -> bool,
) -> Option<RingFit> {
    let rays = pass.rays.len();
    let with: Vec<usize> = (0..rays)
        .filter(|&k| (0..pass.candidates(k).len()).any(|i| usable(k, i)))
        .collect();
    let needed = min_support(rays);
    if with.len() < needed {
        return None;
    }
    let loose = 4.0 * options.gate;
    let stride = with.len().div_ceil(SEARCH_SCORED_RAYS);
    let scored: Vec<usize> = with.iter().copied().step_by(stride).collect();
    let usable_of = |k: usize| {
        pass.candidates(k)
            .iter()
            .enumerate()
            .filter(move |(i, _)| usable(k, *i))
            .map(|(_, c)| *c)
    };
    let score = |curve: &RadiusCurve| -> f64 {
        scored
            .iter()
            .map(|&k| {
                let r = curve.radius(pass.rays[k].angle);
                usable_of(k)
                    .map(|c| (c.radius - r).abs())
                    .filter(|d| *d <= loose)
                    .map(|d| 1.0 - (d / loose).powi(2))
                    .fold(0.0, f64::max)
            })
            .sum()
    };
    // A candidate is drawn with probability in proportion to how far it stands beyond its
    // ray's threshold (guided sampling, as PROSAC orders its draws by quality). On a lit,
    // textured wall most candidates are the wall's, barely beyond the threshold: with `m` of
    // them on a ray, a uniform draw put all of a trial's points on the ring in about one trial
    // in `m^5`, and the search settled on a curve through the ring on some sectors and its
    // reflection on others, or on the reflection alone.
    let height = |k: usize| {
        let threshold = pass.rays[k].threshold;
        move |c: Candidate| (c.amplitude - threshold).abs()
    };
    let mut random = SplitMix(0x005e_ed0f_419e);
    let mut best: Option<(f64, RadiusCurve)> = None;
    let strata = 5;
    let mut trials_needed = SEARCH_TRIALS;
    let mut trial = 0;
    while trial < trials_needed {
        trial += 1;
        let offset = random.below(with.len());
        let mut sample = [(0.0, 0.0); 5];
        for (s, point) in sample.iter_mut().enumerate() {
            let from = s * with.len() / strata;
            let to = ((s + 1) * with.len() / strata).max(from + 1);
            let k = with[(offset + from + random.below(to - from)) % with.len()];
            let c = random
                .weighted(usable_of(k), height(k))
                .unwrap_or(pass.candidates(k)[0]);
            *point = (pass.rays[k].angle, c.radius);
        }
        let Some(curve) = fit_radius_curve(sample, 2) else {
            continue;
        };
        let s = score(&curve);
        if best.as_ref().is_none_or(|(b, _)| s > *b) {
            // Trials enough to draw 5 rays on the curve with 99.9 % probability.
            let inliers = (s / scored.len() as f64).clamp(1e-3, 1.0 - 1e-9);
            let needed = (0.001f64.ln() / (1.0 - inliers.powi(strata as i32)).ln()).ceil();
            trials_needed = trials_needed.min((needed as usize).max(30));
            best = Some((s, curve));
        }
    }
    let (_, mut curve) = best?;
    // Refits on the nearest candidates, narrowing the gate and raising the order.
    let mut gate = loose;
    let mut chosen: Vec<Option<usize>> = vec![None; rays];
    let mut previous: Vec<Option<usize>> = Vec::new();
    let mut previous_gate = f64::NAN;
    for _ in 0..REFITS {
        let mut points = Vec::with_capacity(with.len());
        let mut residuals = Vec::with_capacity(with.len());
        chosen.iter_mut().for_each(|c| *c = None);
        for &k in &with {
            let r = curve.radius(pass.rays[k].angle);
            let near = pass
                .candidates(k)
                .iter()
                .enumerate()
                .filter(|(i, _)| usable(k, *i))
                .map(|(i, c)| (i, c.radius - r))
                .min_by(|a, b| a.1.abs().total_cmp(&b.1.abs()));
            if let Some((i, d)) = near.filter(|(_, d)| d.abs() <= gate) {
                chosen[k] = Some(i);
                points.push((pass.rays[k].angle, pass.candidates(k)[i].radius));
                residuals.push(d.abs());
            }
        }
        if points.len() < needed {
            return None;
        }
        // The same candidates under the same gate: the same fit again.
        if chosen == previous && gate == previous_gate {
            break;
        }
        let order = harmonics_for(&points, options.harmonics);
        curve = fit_radius_curve(points.iter().copied(), order)?;
        residuals.sort_by(f64::total_cmp);
        let spread = 1.4826 * residuals[residuals.len() / 2];
        previous_gate = gate;
        gate = (3.0 * spread).clamp(options.gate, loose);
        previous.clone_from(&chosen);
    }
    // The final choice, within the stated gate.
    let mut support = 0;
    for (k, choice) in chosen.iter_mut().enumerate() {
        let r = curve.radius(pass.rays[k].angle);
        *choice = pass
            .candidates(k)
            .iter()
            .enumerate()
            .filter(|(i, _)| usable(k, *i))
            .map(|(i, c)| (i, (c.radius - r).abs()))
            .filter(|(_, d)| *d <= options.gate)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i);
        support += usize::from(choice.is_some());
    }
    (support >= needed).then_some(RingFit {
        curve,
        chosen,
        support,
    })
}

/// The harmonics the points support: at most `most`, at most `pi / gap` for the widest gap
/// between consecutive angles (a curve of more would swing freely across the gap), at least 2,
/// and at most a quarter of the points' count per coefficient.
fn harmonics_for(points: &[(f64, f64)], most: usize) -> usize {
    let tau = std::f64::consts::TAU;
    let mut angles: Vec<f64> = points.iter().map(|p| p.0.rem_euclid(tau)).collect();
    angles.sort_by(f64::total_cmp);
    let gap = angles
        .windows(2)
        .map(|w| w[1] - w[0])
        .chain(angles.first().zip(angles.last()).map(|(a, b)| a + tau - b))
        .fold(0.0, f64::max);
    let by_gap = if gap > 0.0 {
        (std::f64::consts::PI / gap).floor() as usize
    } else {
        most
    };
    let by_count = (points.len() / 4).saturating_sub(1) / 2;
    by_gap.min(by_count).min(most).max(2.min(most))
}

/// The centre of the rays, and what it came from.
enum CentreSource {
    Given,
    Estimated,
    /// The image's centre: no ring (or no ellipse through it) was found to estimate from.
    ImageCentre,
}

/// Estimates the centre: a coarse pass from the image's centre, the ellipse through the ring's
/// points on it, and its centre. Rays from a point outside the ring cross it twice or not at
/// all while the curve holds one crossing per ray, so when that ellipse is missing or does not
/// contain the image's centre, coarse passes start from the centre of the circle through the
/// ring's points (else their mean, inside the ring's convex hull, so inside it) and then from
/// each pass's ellipse centre, and the last ellipse that contains its start is taken (else the
/// first ellipse, if any).
fn estimate_centre(
    plane: &ChannelPlane,
    options: &RingOptions,
    scratch: &mut Scratch,
) -> ((f64, f64), CentreSource) {
    let (w, h) = (plane.width as f64, plane.height as f64);
    let image_centre = ((w - 1.0) / 2.0, (h - 1.0) / 2.0);
    let reach = 4.0 * w.max(h);
    let near_the_image = |e: &curve::Ellipse| {
        (e.centre.0 - image_centre.0).abs() < reach && (e.centre.1 - image_centre.1).abs() < reach
    };
    let (first, inner_start) = coarse_ellipse(plane, image_centre, options, scratch);
    let first = first.filter(near_the_image);
    if let Some(e) = first.filter(|e| e.contains(image_centre)) {
        return (e.centre, CentreSource::Estimated);
    }
    // From inside the ring, each pass's ellipse centre is the next pass's start while it moves:
    // a start near the ring (the mean of the points of an arc seen from outside lies near the
    // arc itself) sees it at every radius from 0 to its diameter, whose curve a few harmonics
    // may not follow (on a ring partly off the image, one candidate more or less on the first
    // pass put the estimate 236 px from the centre).
    let mut inside = None;
    let mut start = inner_start;
    for _ in 0..INSIDE_PASSES {
        let Some(from) = start else { break };
        let (again, _) = coarse_ellipse(plane, from, options, scratch);
        let Some(e) = again.filter(|e| near_the_image(e) && e.contains(from)) else {
            break;
        };
        let moved = (e.centre.0 - from.0).hypot(e.centre.1 - from.1);
        start = (moved > SETTLED_CENTRE_PX).then_some(e.centre);
        inside = Some(e);
    }
    let inside = inside.or(first);
    match inside {
        Some(e) => (e.centre, CentreSource::Estimated),
        None => (image_centre, CentreSource::ImageCentre),
    }
}

/// The ring's ellipse on a coarse pass from `origin` ([`curve::ring_ellipse`]), and a start
/// inside the ring for another pass: the centre of the circle through the ring's points (else
/// their mean).
fn coarse_ellipse(
    plane: &ChannelPlane,
    origin: (f64, f64),
    options: &RingOptions,
    scratch: &mut Scratch,
) -> (Option<curve::Ellipse>, Option<(f64, f64)>) {
    let mut coarse = scan_rays(plane, origin, COARSE_RAYS, options, scratch);
    let decision = settle(&mut coarse, &scratch.profiles, options, |pass| {
        let (ring, second) = curve::ring_and_second(pass, options);
        Decision {
            ring,
            second,
            crossings: None,
        }
    });
    let Some(ring) = decision.ring else {
        return (None, None);
    };
    // A start inside the ring: the centre of the circle through its points, which an arc seen
    // from outside still fixes, else their mean.
    let points = ring_uv(&coarse, &ring);
    let start = curve::circle_centre(&points).unwrap_or_else(|| curve::mean_point(&points));
    (
        curve::ring_ellipse(&coarse, options, &ring, decision.second.as_ref()),
        Some(start),
    )
}

/// The chosen points of a ring, by ray.
fn ring_points<'a>(
    pass: &'a Pass,
    ring: &'a RingFit,
) -> impl Iterator<Item = (usize, RayPoint)> + 'a {
    ring.chosen
        .iter()
        .enumerate()
        .filter_map(move |(k, chosen)| Some((k, pass.point(k, pass.candidates(k)[(*chosen)?]))))
}

/// The image positions `(u, v)` of a ring's chosen points, in ray order (for an ellipse).
fn ring_uv(pass: &Pass, ring: &RingFit) -> Vec<(f64, f64)> {
    ring_points(pass, ring).map(|(_, p)| (p.u, p.v)).collect()
}

/// Extracts the ring from one image file: one record per ray, in ray order. Never fails and
/// never panics on bad input: a file that cannot be read gives an error record on every ray.
///
/// # Errors
/// None: options out of range ([`RingOptions::check`]) give an error record on every ray.
pub fn extract_rings_file(path: &Path, options: &RingOptions) -> Vec<RayRecord> {
    extract_with(
        path,
        options,
        &BackgroundFrames::prepare(&options.row_options()),
    )
}

fn error_records(path: &Path, options: &RingOptions, err: &PeakError) -> Vec<RayRecord> {
    (0..options.rays.clamp(1, MAX_RAYS))
        .map(|ray| RayRecord {
            path: path.to_path_buf(),
            ray,
            angle_deg: options.angle_deg(ray),
            status: RayStatus::Error,
            point: None,
            width_used: None,
            message: err.to_string(),
        })
        .collect()
}

fn extract_with(
    path: &Path,
    options: &RingOptions,
    backgrounds: &BackgroundFrames,
) -> Vec<RayRecord> {
    if let Err(err) = options.check() {
        return error_records(path, options, &err);
    }
    let plane = match ChannelPlane::read(path, &options.row_options(), backgrounds) {
        Ok(plane) => plane,
        Err(err) => return error_records(path, options, &err),
    };
    let (centre, source, pass, decision) = SCRATCH.with_borrow_mut(|scratch| {
        let (centre, source) = match options.centre {
            Some(c) => (c, CentreSource::Given),
            None => estimate_centre(&plane, options, scratch),
        };
        let mut pass = scan_rays(&plane, centre, options.rays, options, scratch);
        let decision = settle(&mut pass, &scratch.profiles, options, |pass| {
            let (mut ring, mut second) = curve::ring_and_second(pass, options);
            if let (Some(named), Some(other)) = (&ring, &second)
                && let Some(refound) = curve::ring_near_its_ellipse(pass, options, named, other)
            {
                // The second curve beside the ring refound, not beside the curve named first.
                second = curve::second_beside(pass, options, &refound);
                ring = Some(refound);
            }
            let crossings =
                crossing::nearer_crossings(pass, ring.as_ref(), second.as_ref(), options);
            Decision {
                ring,
                second,
                crossings,
            }
        });
        (centre, source, pass, decision)
    });
    let Decision {
        ring,
        mut second,
        crossings,
    } = decision;
    let mut records: Vec<RayRecord> = pass
        .rays
        .iter()
        .enumerate()
        .map(|(k, scan)| RayRecord {
            path: path.to_path_buf(),
            ray: k,
            angle_deg: options.angle_deg(k),
            status: RayStatus::NoPeak,
            point: None,
            width_used: scan.width_used,
            message: String::new(),
        })
        .collect();
    for (k, record) in records.iter_mut().enumerate() {
        let scan = &pass.rays[k];
        let candidates = pass.candidates(k);
        let (status, message) = if let Some(err) = &scan.error {
            (
                RayStatus::Error,
                format!("{}: ray {k}: {err}", path.display()),
            )
        } else if scan.span.exit.is_none() {
            (
                RayStatus::NoPeak,
                "the ray does not cross the image".to_string(),
            )
        } else if let Some(ring) = &ring {
            let r = ring.curve.radius(scan.angle);
            let exit = scan.span.exit.unwrap_or(0.0);
            match (ring.chosen[k], candidates.is_empty()) {
                (Some(_), _) => (RayStatus::Ok, String::new()),
                (None, true) if r > exit + options.gate || r < scan.span.first - options.gate => (
                    RayStatus::NoPeak,
                    format!(
                        "the ring lies outside the image on this ray (its curve at {r:.1} px, \
                         the ray inside the image from {:.1} to {exit:.1} px)",
                        scan.span.first
                    ),
                ),
                (None, true) => (RayStatus::NoPeak, "no peak on the ray".to_string()),
                (None, false) => {
                    let off = nearest(candidates, r).map_or(0.0, |n| n.1);
                    (
                        RayStatus::OffRing,
                        format!(
                            "{} peak(s), the nearest {off:.1} px off the ring's curve (gate {} px)",
                            candidates.len(),
                            options.gate
                        ),
                    )
                }
            }
        } else {
            (
                RayStatus::NoRing,
                format!(
                    "no ring: fewer than {} of the {} rays have a peak on a common closed curve",
                    min_support(options.rays),
                    options.rays
                ),
            )
        };
        record.status = status;
        record.message = message;
    }
    if let Some(ring) = &ring {
        for (k, point) in ring_points(&pass, ring) {
            records[k].point = Some(point);
        }
    }
    if let Some(crossings) = &crossings {
        crossings.apply(&pass, &mut records);
        if crossings.second_is_far_side {
            second = None;
        }
    }
    drop_isolated_points(&mut records);
    // Ray 0 names the centre, and a second ring left out.
    let mut note = format!(
        "centre {:.3},{:.3} ({})",
        centre.0,
        centre.1,
        match source {
            CentreSource::Given => "given",
            CentreSource::Estimated => "estimated: the centre of the ellipse through the ring",
            CentreSource::ImageCentre => {
                "the image's centre: no ring, or no ellipse through it, to estimate it from"
            }
        }
    );
    if let (Some(ring), Some(second)) = (&ring, &second) {
        {
            let shift = median_difference(&pass, ring, second);
            note.push_str(&format!(
                "; a second ring {:.1} px {} on {} rays was left out (a reflection?), \
                 the ring kept is on {} rays",
                shift.abs(),
                if shift > 0.0 { "outside" } else { "inside" },
                second.support,
                ring.support
            ));
        }
    }
    let first = &mut records[0];
    first.message = if first.message.is_empty() {
        note
    } else {
        format!("{note}; {}", first.message)
    };
    records
}

/// A run of rays with a point no longer than this (degrees) ...
const ISOLATED_RUN_DEG: f64 = 1.0;
/// ... between at least this many degrees of rays without one on each side gives no point ...
const ISOLATED_FLANK_DEG: f64 = 3.0;
/// ... when the rays are at most a degree apart.
const ISOLATED_FINEST_RAYS: usize = 360;

/// Drops the points of isolated runs: at most [`ISOLATED_RUN_DEG`] of rays with a point (3 of
/// 1080) amid at least [`ISOLATED_FLANK_DEG`] without one on each side (9 of 1080), the ray
/// order read round the circle; with at least [`ISOLATED_FINEST_RAYS`] rays. Where the ring is
/// hidden (a cable, the mount), rays hold the cable's light, speckle or compression noise, and
/// across the gap the curve passes some of it within the gate: on the rendered scenes with
/// cables, every point so dropped lay on a ray the truth marks hidden, up to 2.7 px off the
/// ring, and no point on a visible ray was dropped (BENCHMARKS.md, "Isolated points").
fn drop_isolated_points(records: &mut [RayRecord]) {
    let n = records.len();
    // Rays more than a degree apart (fewer than 360) see too little of a gap to call a ray in
    // it alone.
    if n < ISOLATED_FINEST_RAYS {
        return;
    }
    // With 360 rays or more both are at least 1 and 3.
    let run_max = (n as f64 * ISOLATED_RUN_DEG / 360.0).round() as usize;
    let flank = (n as f64 * ISOLATED_FLANK_DEG / 360.0).ceil() as usize;
    let has = |k: usize| records[k % n].status == RayStatus::Ok;
    let mut isolated = Vec::new();
    for start in (0..n).filter(|&k| has(k) && !has(k + n - 1)) {
        let len = (0..=run_max).take_while(|&i| has(start + i)).count();
        let alone = len <= run_max
            && (1..=flank).all(|i| !has(start + n - i))
            && (0..flank).all(|i| !has(start + len + i));
        if alone {
            isolated.push((start, len));
        }
    }
    for (start, len) in isolated {
        for i in 0..len {
            let record = &mut records[(start + i) % n];
            record.status = RayStatus::OffRing;
            record.point = None;
            record.message = format!(
                "a peak on the ring's curve, not taken: an isolated point ({len} ray(s) with \
                 one, amid {flank} or more rays without on each side)"
            );
        }
    }
}

/// The median of the second curve's radius less the first's, over the rays.
fn median_difference(pass: &Pass, first: &RingFit, second: &RingFit) -> f64 {
    let mut d: Vec<f64> = pass
        .rays
        .iter()
        .map(|s| second.curve.radius(s.angle) - first.curve.radius(s.angle))
        .collect();
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}

/// Runs [`extract_rings_file`] over `paths` on `jobs` threads (0: one per core) and hands each
/// image's records to `sink(index, records)` in input order: the same records for every thread
/// count, at most `jobs x 8` images in flight.
///
/// # Errors
/// [`PeakError::InvalidOption`] for options out of range, [`PeakError::ThreadPool`] when the
/// threads cannot start (converted into `E`), or the first error `sink` returns.
pub fn extract_rings_batch<P, E, F>(
    paths: &[P],
    options: &RingOptions,
    jobs: usize,
    sink: F,
) -> Result<(), E>
where
    P: AsRef<Path> + Sync,
    E: From<PeakError>,
    F: FnMut(usize, Vec<RayRecord>) -> Result<(), E>,
{
    options.check()?;
    let backgrounds = BackgroundFrames::prepare(&options.row_options());
    ordered_batch(
        paths,
        jobs,
        |path| extract_with(path, options, &backgrounds),
        sink,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A ring of Gaussian cross-section sigma 1.5 px, radius `radius(angle)` about `centre`,
    /// on a background of 20, sampled at pixel centres (point-sampled: a test of the
    /// plumbing, not of accuracy).
    fn ring_plane(
        centre: (f64, f64),
        radii: &[f64],
        keep: impl Fn(usize, f64) -> bool,
    ) -> ChannelPlane {
        let (w, h) = (160, 120);
        let values = (0..w * h)
            .map(|i| {
                let (u, v) = ((i % w) as f64 - centre.0, (i / w) as f64 - centre.1);
                let angle = (-v).atan2(u);
                let mut value = 20.0;
                for (n, radius) in radii.iter().enumerate() {
                    let d = (u * u + v * v).sqrt() - radius;
                    if keep(n, angle) {
                        value += 150.0 * (-d * d / (2.0 * 1.5 * 1.5)).exp();
                    }
                }
                value
            })
            .collect();
        ChannelPlane::from_values(w, h, values)
    }

    #[test]
    fn a_circle_is_found_on_every_ray_and_a_second_ring_is_left_out() {
        let options = RingOptions {
            rays: 360,
            ..RingOptions::default()
        };
        let plane = ring_plane((80.0, 60.0), &[40.0], |_, _| true);
        let mut scratch = Scratch::default();
        let pass = scan_rays(&plane, (80.0, 60.0), 360, &options, &mut scratch);
        let ring = find_ring(&pass, &options, &|_, _| true).unwrap();
        assert_eq!(ring.support, 360);
        for (_, p) in ring_points(&pass, &ring) {
            assert!((p.radius - 40.0).abs() < 0.1, "{p:?}");
        }
        assert!((ring.curve.radius(1.0) - 40.0).abs() < 0.05);
        // Two rings: the inner one complete, the outer one on the upper half only (brighter
        // there): the inner one is kept, the outer one's rays give no point.
        let two = ring_plane((80.0, 60.0), &[30.0, 45.0], |n, angle| {
            n == 0 || angle > 0.0
        });
        let pass = scan_rays(&two, (80.0, 60.0), 360, &options, &mut scratch);
        let ring = find_ring(&pass, &options, &|_, _| true).unwrap();
        assert_eq!(ring.support, 360);
        for (_, p) in ring_points(&pass, &ring) {
            assert!((p.radius - 30.0).abs() < 0.2, "{p:?}");
        }
    }

    #[test]
    fn isolated_points_in_a_gap_are_dropped_and_the_ring_beside_it_kept() {
        // 1080 rays: the ring on every ray but a gap of 60-139 (and one across ray 0,
        // 1065-1079 and 0-14, with a point on ray 0 alone). In the gap: runs of 1 and 3 rays
        // with a point amid 9 or more without (dropped), a run of 4 (kept), and a run of 2
        // only 5 rays from the gap's end (kept: a short flank, the ring's own edge).
        let point = RayPoint {
            u: 0.0,
            v: 0.0,
            radius: 100.0,
            amplitude: 50.0,
        };
        let ok = |k: usize| (15..1065).contains(&k) && !(60..140).contains(&k);
        let in_gap_with_point = [80, 100, 101, 102, 120, 121, 122, 123, 133, 134];
        let mut records: Vec<RayRecord> = (0..1080)
            .map(|k| {
                let has = ok(k) || in_gap_with_point.contains(&k) || k == 0;
                RayRecord {
                    path: PathBuf::from("frame.png"),
                    ray: k,
                    angle_deg: k as f64 / 3.0,
                    status: if has {
                        RayStatus::Ok
                    } else {
                        RayStatus::OffRing
                    },
                    point: has.then_some(point),
                    width_used: None,
                    message: String::new(),
                }
            })
            .collect();
        drop_isolated_points(&mut records);
        let with_point: Vec<usize> = (0..1080).filter(|&k| records[k].point.is_some()).collect();
        let expected: Vec<usize> = (0..1080)
            .filter(|&k| ok(k) || [120, 121, 122, 123, 133, 134].contains(&k))
            .collect();
        assert_eq!(with_point, expected);
        for k in [0, 80, 100, 101, 102] {
            assert_eq!(records[k].status, RayStatus::OffRing);
            assert!(
                records[k].message.contains("isolated"),
                "{}",
                records[k].message
            );
        }
        // A ring seen everywhere loses nothing.
        let mut whole = records.clone();
        whole.iter_mut().for_each(|r| {
            r.status = RayStatus::Ok;
            r.point = Some(point);
        });
        drop_isolated_points(&mut whole);
        assert!(whole.iter().all(|r| r.point.is_some()));
        // Rays 3 degrees apart: a ray alone in a gap is kept.
        let mut coarse: Vec<RayRecord> = records.iter().step_by(9).cloned().collect();
        coarse[10].status = RayStatus::Ok;
        coarse[10].point = Some(point);
        let before: Vec<bool> = coarse.iter().map(|r| r.point.is_some()).collect();
        drop_isolated_points(&mut coarse);
        let after: Vec<bool> = coarse.iter().map(|r| r.point.is_some()).collect();
        assert_eq!(before, after);
        assert!(coarse[9].point.is_none() && coarse[11].point.is_none());
    }

    #[test]
    fn weighted_draws_follow_the_weights() {
        let mut random = SplitMix(11);
        let items = [0usize, 1, 2];
        let mut counts = [0usize; 3];
        let draws = 30_000;
        for _ in 0..draws {
            let pick = random.weighted(items.iter().copied(), |i| [1.0, 0.0, 3.0][i]);
            counts[pick.unwrap()] += 1;
        }
        // Binomial SDs of the shares: 0.0025; 0.02 is 8 of them.
        assert_eq!(counts[1], 0);
        assert!(
            (counts[0] as f64 / draws as f64 - 0.25).abs() < 0.02,
            "{counts:?}"
        );
        // No weight: uniform.
        let mut counts = [0usize; 3];
        for _ in 0..draws {
            counts[random.weighted(items.iter().copied(), |_| 0.0).unwrap()] += 1;
        }
        assert!(
            counts
                .iter()
                .all(|&c| (c as f64 / draws as f64 - 1.0 / 3.0).abs() < 0.02)
        );
        assert_eq!(random.weighted(std::iter::empty::<usize>(), |_| 1.0), None);
    }

    #[test]
    fn harmonics_follow_the_widest_gap() {
        let around = |from: f64, to: f64| -> Vec<(f64, f64)> {
            (0..200)
                .map(|k| (from + (to - from) * f64::from(k) / 200.0, 1.0))
                .collect()
        };
        assert_eq!(harmonics_for(&around(0.0, std::f64::consts::TAU), 6), 6);
        // A quarter of the circle hidden: 2 harmonics.
        assert_eq!(
            harmonics_for(&around(0.0, 1.5 * std::f64::consts::PI), 6),
            2
        );
        // Few points: few harmonics, never below 2.
        assert_eq!(harmonics_for(&around(0.0, 6.0)[..12], 6), 2);
    }

    #[test]
    fn options_out_of_range_are_named() {
        let err = |o: RingOptions| o.check().unwrap_err().to_string();
        assert!(
            err(RingOptions {
                rays: 0,
                ..RingOptions::default()
            })
            .contains("1..=1000000")
        );
        assert!(
            err(RingOptions {
                step: 0.0,
                ..RingOptions::default()
            })
            .contains("0.1..=4")
        );
        assert!(
            err(RingOptions {
                gate: f64::NAN,
                ..RingOptions::default()
            })
            .contains("gate")
        );
        assert!(
            err(RingOptions {
                centre: Some((f64::INFINITY, 1.0)),
                ..RingOptions::default()
            })
            .contains("not a finite point")
        );
    }
}
