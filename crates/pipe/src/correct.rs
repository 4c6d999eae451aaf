//! One stop, end to end: two rings and an attitude to the pose, the frame chain, every point in
//! the pipe and gravity frames, and the ovality of each ring before and after correction.

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use crate::centroid::CentroidMethod;
use crate::error::Error;
use crate::frames::{ChainKind, FrameChain, head_point, section_of};
use crate::ovality::{DEFAULT_DIAMETER_DIRECTIONS, SectionGeometry};
use crate::pose::{Attitude, PoseEstimate};
use crate::ring::{Head, RadialSample, ValidRing};

/// How a stop is corrected.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CorrectionOptions {
    /// How ring centroids (and so the pose) are integrated.
    pub centroid_method: CentroidMethod,
    /// The dissertation's printed chain or the exact one.
    pub chain: ChainKind,
    /// Directions for the diameters of each ring.
    pub diameter_directions: usize,
}

impl Default for CorrectionOptions {
    fn default() -> Self {
        Self {
            centroid_method: CentroidMethod::Polar,
            chain: ChainKind::Exact,
            diameter_directions: DEFAULT_DIAMETER_DIRECTIONS,
        }
    }
}

/// One ring after correction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CorrectedRing {
    /// Which head measured it.
    pub head: Head,
    /// Indices (into the ring as given) of the valid samples, in the order of the points below.
    pub sample_indices: Vec<usize>,
    /// Indices of the samples that had no measurement and were left out.
    pub skipped: Vec<usize>,
    /// The valid samples in the pipe frame (origin C1, x'' along the pipe axis).
    pub pipe_points: Vec<Point3<f64>>,
    /// The valid samples in the gravity frame (origin C1, y''' up).
    pub gravity_points: Vec<Point3<f64>>,
    /// Geometry of the ring as measured, in its own plane about its centroid: what a profiler
    /// without pose correction reports.
    pub uncorrected: SectionGeometry,
    /// Geometry of the ring projected onto the pipe's cross-section.
    pub corrected: SectionGeometry,
}

/// One stop after correction.
#[derive(Debug, Clone, PartialEq)]
pub struct CorrectedStop {
    /// The pose from the two rings.
    pub pose: PoseEstimate,
    /// The transforms used.
    pub chain: FrameChain,
    /// The rear head's point of measurement P in the pipe frame.
    pub rear_head_in_pipe: Point3<f64>,
    /// The rear ring.
    pub rear: CorrectedRing,
    /// The front ring.
    pub front: CorrectedRing,
}

impl CorrectedStop {
    /// The distance along the pipe of a pipe-frame point, given the odometer's distance to the
    /// rear head P at this stop (the dissertation's 4.1 assumes P's distance is known): the point
    /// lies `p.x - P.x` further along the pipe axis than P.
    pub fn axial_distance(&self, p: &Point3<f64>, rear_head_distance: f64) -> f64 {
        rear_head_distance + (p.x - self.rear_head_in_pipe.x)
    }
}

/// Corrects one stop.
///
/// # Errors
/// [`Error::TooFewPoints`] or [`Error::Degenerate`] naming the ring ("rear ring" or
/// "front ring") when a ring has too few valid points or no area; [`Error::InvalidValue`] for a
/// bad `pq`.
pub fn correct_stop(
    rear: &[RadialSample],
    front: &[RadialSample],
    pq: f64,
    attitude: &Attitude,
    options: &CorrectionOptions,
) -> Result<CorrectedStop, Error> {
    let pose = PoseEstimate::from_rings(rear, front, pq, options.centroid_method)?;
    let chain = match options.chain {
        ChainKind::Exact => FrameChain::exact(&pose, attitude),
        ChainKind::Seed => FrameChain::seed(&pose, attitude),
    };
    let rear_ring = correct_ring("rear ring", Head::Rear, rear, pq, &chain, options)?;
    let front_ring = correct_ring("front ring", Head::Front, front, pq, &chain, options)?;
    Ok(CorrectedStop {
        pose,
        chain,
        rear_head_in_pipe: chain.robot_to_pipe().transform_point(&Point3::origin()),
        rear: rear_ring,
        front: front_ring,
    })
}

fn correct_ring(
    what: &str,
    head: Head,
    samples: &[RadialSample],
    pq: f64,
    chain: &FrameChain,
    options: &CorrectionOptions,
) -> Result<CorrectedRing, Error> {
    let ring = ValidRing::new(what, samples)?;
    let sample_indices = valid_indices(samples, &ring);
    let to_pipe = chain.robot_to_pipe();
    let to_gravity = chain.robot_to_gravity();
    let robot: Vec<_> = ring
        .samples
        .iter()
        .map(|s| head_point(head, s, pq))
        .collect();
    let pipe_points: Vec<_> = robot.iter().map(|p| to_pipe.transform_point(p)).collect();
    let gravity_points = robot
        .iter()
        .map(|p| to_gravity.transform_point(p))
        .collect();
    let uncorrected = SectionGeometry::of_ring(
        what,
        &ring,
        options.centroid_method,
        options.diameter_directions,
    )?;
    let section: Vec<_> = pipe_points.iter().map(section_of).collect();
    let corrected = SectionGeometry::of_polygon(what, &section, options.diameter_directions)?;
    Ok(CorrectedRing {
        head,
        sample_indices,
        skipped: ring.skipped,
        pipe_points,
        gravity_points,
        uncorrected,
        corrected,
    })
}

/// The rings and attitude of one stop, for the batch functions.
#[derive(Debug, Clone, PartialEq)]
pub struct StopRings {
    /// The rear head's ring.
    pub rear: Vec<RadialSample>,
    /// The front head's ring.
    pub front: Vec<RadialSample>,
    /// The accelerometer's attitude at the stop.
    pub attitude: Attitude,
}

/// Corrects every stop in order: one result per stop, an error where a stop cannot be
/// corrected (the others are unaffected).
pub fn correct_stops(
    stops: &[StopRings],
    pq: f64,
    options: &CorrectionOptions,
) -> Vec<Result<CorrectedStop, Error>> {
    stops
        .iter()
        .map(|s| correct_stop(&s.rear, &s.front, pq, &s.attitude, options))
        .collect()
}

/// [`correct_stops`] on the rayon thread pool: the same results in the same order for any
/// number of threads.
pub fn correct_stops_par(
    stops: &[StopRings],
    pq: f64,
    options: &CorrectionOptions,
) -> Vec<Result<CorrectedStop, Error>> {
    use rayon::prelude::*;
    stops
        .par_iter()
        .map(|s| correct_stop(&s.rear, &s.front, pq, &s.attitude, options))
        .collect()
}

/// The input indices of the valid samples, in the ring's (angle-sorted) order.
fn valid_indices(samples: &[RadialSample], ring: &ValidRing) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..samples.len())
        .filter(|i| !ring.skipped.contains(i))
        .collect();
    idx.sort_by(|&a, &b| {
        samples[a]
            .angle_rad
            .rem_euclid(std::f64::consts::TAU)
            .total_cmp(&samples[b].angle_rad.rem_euclid(std::f64::consts::TAU))
    });
    idx
}
