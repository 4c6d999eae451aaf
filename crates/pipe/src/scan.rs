//! A whole scan, from readings to corrected rings: the dissertation's 7.1.1 (format the raw data:
//! cumulative distance, radii, outlier repair, stepper angles, centroids) and 7.1.2 (the
//! chapter-4 transforms), one stop at a time.
//!
//! Inputs are per-stop [`StopInfo`] (distance, accelerometer roll and pitch) and, for each head,
//! one [`crate::repair::Reading`] per angular stop: tactile readings come from the raw file through
//! [`crate::readings::tactile_readings`]; laser readings from images through a head model
//! (laserprof-scan does that and hands the radii over). Each series is repaired
//! ([`crate::repair`]), then every stop's front and rear rings give the pose ([`PoseEstimate`]),
//! the frame chain ([`FrameChain`]) and each ring's geometry before (as measured, about the head)
//! and after correction (projected onto the pipe's cross-section).
//!
//! Point coordinates: *uncorrected* points are in the robot frame shifted along x by the stop's
//! distance (what a profiler without pose correction draws); *corrected* points are in the pipe
//! frame (origin on the rear centroid, x'' along the pipe axis) shifted by the stop's distance.
//! Lengths are inches.

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use crate::centroid::CentroidMethod;
use crate::correct::{CorrectionOptions, correct_stop};
use crate::error::Error;
use crate::frames::{ChainKind, FrameChain, head_point};
use crate::ovality::{DEFAULT_DIAMETER_DIRECTIONS, SectionGeometry};
use crate::pose::{Attitude, PoseEstimate};
use crate::readings::HeadReadings;
use crate::repair::{PointStatus, RepairOptions, RepairSummary, RepairedSeries, repair_series};
use crate::ring::{Head, RadialSample, Source, ValidRing};
use crate::scan_layout::StopInfo;
use crate::scan_points::ScanPoint;
use crate::stepper::StepperConfig;

/// The dissertation's camera-laser radius uncertainty, `sqrt(SS_res)/n` of its cubic calibration,
/// inches (Eq. 7.4-7.5).
pub const SEED_LASER_UNCERTAINTY_IN: f64 = 0.001446;
/// The dissertation's tactile-probe radius uncertainty, `1.96 s / sqrt(n)` of 50 repeats, inches
/// (Eq. 7.7-7.8).
pub const SEED_TACTILE_UNCERTAINTY_IN: f64 = 9.6849e-4;

/// How a scan is processed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScanConfig {
    /// Distance |PQ| between the rear and front points of measurement, inches.
    pub pq_in: f64,
    /// The head steppers (angle of each angular stop).
    pub stepper: StepperConfig,
    /// Angle of angular stop 0, radians CCW from the robot's right (+z') toward its top.
    pub angle_offset_rad: f64,
    /// Outlier detection and repair.
    pub repair: RepairOptions,
    /// Ring centroid integration.
    pub centroid: CentroidMethod,
    /// The dissertation's printed transform chain or the exact one.
    pub chain: ChainKind,
    /// Directions over half a turn for diameters.
    pub diameter_directions: usize,
    /// Radius uncertainty of the source, inches, for the Kline-McClintock ovality uncertainty.
    pub radius_uncertainty_in: f64,
}

impl ScanConfig {
    /// The dissertation's settings for the camera-laser heads with a given |PQ|: 200 stops per
    /// revolution in half-step mode, angular stop 0 at +z', the dissertation's repair rule, the
    /// polar centroid, the exact transform chain, one diameter per degree, U = 0.001446 in.
    pub fn seed_laser(pq_in: f64) -> Self {
        Self {
            pq_in,
            stepper: StepperConfig::seed(),
            angle_offset_rad: 0.0,
            repair: RepairOptions::default(),
            centroid: CentroidMethod::Polar,
            chain: ChainKind::Exact,
            diameter_directions: DEFAULT_DIAMETER_DIRECTIONS,
            radius_uncertainty_in: SEED_LASER_UNCERTAINTY_IN,
        }
    }

    /// The angle of angular stop `k`, radians.
    ///
    /// # Errors
    /// The stepper's configuration errors.
    pub fn angle_of(&self, k: u32) -> Result<f64, Error> {
        Ok(self.angle_offset_rad + self.stepper.angle_of_stop(k)?)
    }
}

/// Kline-McClintock uncertainty of the max-based ASTM ovality `q = 100 (Dmax - Dmean)/Dmean`
/// when both diameters carry the uncertainty `u` (dissertation Eq. 7.9-7.11), percent:
/// `sqrt((100 u / Dmean)^2 + (100 Dmax u / Dmean^2)^2)`.
pub fn ovality_uncertainty_pct(d_max: f64, d_mean: f64, u: f64) -> f64 {
    let by_max = 100.0 / d_mean * u;
    let by_mean = 100.0 * d_max / (d_mean * d_mean) * u;
    by_max.hypot(by_mean)
}

/// One point of a processed ring.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RingPoint {
    /// Stepper angular stop.
    pub angular_stop: u32,
    /// Head angle, radians.
    pub angle_rad: f64,
    /// The point after repair: radius from the head's point of measurement.
    pub radius: Option<f64>,
    /// Measured or how it was repaired.
    pub status: PointStatus,
    /// What was wrong with the reading.
    pub defect: Option<crate::repair::Defect>,
    /// Uncorrected position (robot frame, x shifted by the stop's distance).
    pub uncorrected: Option<Point3<f64>>,
    /// Corrected position (pipe frame, x shifted by the stop's distance), when the stop's
    /// pose is known.
    pub corrected: Option<Point3<f64>>,
}

impl RingPoint {
    /// The corrected radius: the point's distance from the pipe axis.
    pub fn corrected_radius(&self) -> Option<f64> {
        self.corrected.map(|p| p.y.hypot(p.z))
    }
}

/// One ring of one stop after processing.
#[derive(Debug, Clone, PartialEq)]
pub struct RingResult {
    /// Front or rear.
    pub head: Head,
    /// The ring was rejected by repair (too few valid readings).
    pub rejected: bool,
    /// Points repaired on this ring.
    pub repaired: usize,
    /// Points left without a value.
    pub unrepaired: usize,
    /// Geometry as measured, about the head (the uncorrected ovality), or why it failed.
    pub uncorrected: Result<SectionGeometry, String>,
    /// Geometry of the ring projected onto the pipe's cross-section, or why it failed.
    pub corrected: Result<SectionGeometry, String>,
    /// Kline-McClintock uncertainty of the corrected max-based ovality, percent.
    pub ovality_uncertainty_pct: Option<f64>,
    /// The ring's points.
    pub points: Vec<RingPoint>,
    /// The fewest image rows behind one laser reading of the ring (1 with a 1-D head model;
    /// with a pinhole model, the rows whose peaks were combined). Set by whoever read the
    /// images (laserprof-scan); `None` for tactile rings and rings without a laser reading.
    pub rows_used: Option<usize>,
}

/// One stop after processing.
#[derive(Debug, Clone, PartialEq)]
pub struct StopResult {
    /// The stop's distance, roll and pitch.
    pub info: StopInfo,
    /// The pose from the two rings, or why there is none.
    pub pose: Result<PoseEstimate, String>,
    /// The frame chain, when the pose is known.
    pub chain: Option<FrameChain>,
    /// Front ring, then rear ring.
    pub rings: [RingResult; 2],
}

impl StopResult {
    /// The ring of `head`.
    pub fn ring(&self, head: Head) -> &RingResult {
        match head {
            Head::Front => &self.rings[0],
            Head::Rear => &self.rings[1],
        }
    }
}

/// A processed series (one source, both heads).
#[derive(Debug, Clone, PartialEq)]
pub struct SeriesResult {
    /// Laser or tactile.
    pub source: Source,
    /// One entry per stop, in scan order.
    pub stops: Vec<StopResult>,
    /// Repair counts of both heads together.
    pub repair: RepairSummary,
}

/// Mean of per-ring ovalities with its 95 % confidence interval (Student t, n - 1 degrees of
/// freedom), as the dissertation reports its pipe's ovality (7.1.3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanOvality {
    /// Rings averaged.
    pub rings: usize,
    /// Mean max-based ovality, percent.
    pub mean_pct: f64,
    /// Half-width of the 95 % interval, percent (NaN for one ring).
    pub half_width_95_pct: f64,
}

impl SeriesResult {
    /// Corrected (or, with `corrected = false`, uncorrected) max-based ovalities of every ring
    /// that has one, in stop order, front before rear.
    pub fn ovalities(&self, corrected: bool) -> Vec<f64> {
        self.stops
            .iter()
            .flat_map(|s| s.rings.iter())
            .filter_map(|r| {
                let g = if corrected {
                    &r.corrected
                } else {
                    &r.uncorrected
                };
                g.as_ref().ok().map(|g| g.ovality.max_based_pct)
            })
            .collect()
    }

    /// The scan's mean ovality with its 95 % interval; `None` when no ring has one.
    pub fn mean_ovality(&self, corrected: bool) -> Option<MeanOvality> {
        let q = self.ovalities(corrected);
        let n = q.len();
        if n == 0 {
            return None;
        }
        // One ring has no spread; Summary needs two values and gives the t interval.
        let (mean, half_width) = match laserprof_stats::Summary::of(&q) {
            Ok(summary) => (
                summary.mean,
                summary.mean_ci_t(0.95).map_or(f64::NAN, |ci| ci.half_width),
            ),
            Err(_) => (q.iter().sum::<f64>() / n as f64, f64::NAN),
        };
        Some(MeanOvality {
            rings: n,
            mean_pct: mean,
            half_width_95_pct: half_width,
        })
    }

    /// Stops whose pose could not be estimated.
    pub fn stops_without_pose(&self) -> usize {
        self.stops.iter().filter(|s| s.pose.is_err()).count()
    }

    /// The scan-point CSV rows of this series, every point of every ring.
    pub fn scan_points(&self) -> Vec<ScanPoint> {
        self.stops
            .iter()
            .flat_map(|s| {
                s.rings.iter().flat_map(move |r| {
                    r.points.iter().map(move |p| ScanPoint {
                        stop: s.info.stop,
                        head: r.head,
                        angular_stop: p.angular_stop,
                        angle_deg: p.angle_rad.to_degrees(),
                        distance_in: s.info.distance_in,
                        roll_deg: s.info.roll_deg,
                        pitch_deg: s.info.pitch_deg,
                        source: self.source,
                        radius_in: p.radius,
                        status: p.status,
                        defect: p.defect,
                    })
                })
            })
            .collect()
    }
}

/// The attitude the accelerometer reported at a stop (degrees in the file, radians here).
pub fn attitude_of(info: &StopInfo) -> Attitude {
    Attitude {
        pitch: info.pitch_deg.to_radians(),
        roll: info.roll_deg.to_radians(),
    }
}

fn samples_of(series: &RepairedSeries, ring: usize, angles: &[f64]) -> Vec<RadialSample> {
    series
        .values(ring)
        .iter()
        .zip(angles)
        .map(|(v, &a)| RadialSample {
            angle_rad: a,
            radius: v.unwrap_or(f64::NAN),
        })
        .collect()
}

/// Processes one source's readings over a whole scan: repair, then every stop's pose, chain
/// and ring geometry. `attitudes[s]` is the robot's attitude at stop `s` (from the raw file via
/// [`attitude_of`], or from the calibrated accelerometer through [`crate::accel`]).
///
/// Failures of one stop (a rejected ring, a ring that does not go round its head) are kept in
/// that stop's result as messages; the scan goes on.
///
/// # Errors
/// [`Error::Config`] when the readings, stops and attitudes do not have one entry per stop, a
/// ring's length is not the stepper's stops per revolution, or the configuration is bad
/// (|PQ| not positive, a stepper that does not close the ring).
pub fn process_series(
    stops: &[StopInfo],
    attitudes: &[Attitude],
    readings: &HeadReadings,
    config: &ScanConfig,
) -> Result<SeriesResult, Error> {
    let n_stops = stops.len();
    let per_rev = config.stepper.stops_per_rev as usize;
    if !(config.pq_in.is_finite() && config.pq_in > 0.0) {
        return Err(Error::Config {
            what: "|PQ|".into(),
            message: format!(
                "{}: expected a finite length greater than zero",
                config.pq_in
            ),
        });
    }
    if attitudes.len() != n_stops
        || readings.front.len() != n_stops
        || readings.rear.len() != n_stops
    {
        return Err(Error::Config {
            what: "scan".into(),
            message: format!(
                "{n_stops} stops, {} attitudes, {} front rings and {} rear rings: one of each per \
                 stop expected",
                attitudes.len(),
                readings.front.len(),
                readings.rear.len()
            ),
        });
    }
    for (head, rings) in [(Head::Front, &readings.front), (Head::Rear, &readings.rear)] {
        if let Some((s, r)) = rings.iter().enumerate().find(|(_, r)| r.len() != per_rev) {
            return Err(Error::Config {
                what: "scan".into(),
                message: format!(
                    "{} ring of stop {} has {} readings; the stepper makes {per_rev} per revolution",
                    head.word(),
                    stops[s].stop,
                    r.len()
                ),
            });
        }
    }
    let angles: Vec<f64> = (0..config.stepper.stops_per_rev)
        .map(|k| config.angle_of(k))
        .collect::<Result<_, _>>()?;
    let front = repair_series(&readings.front, &config.repair)?;
    let rear = repair_series(&readings.rear, &config.repair)?;
    let mut repair = front.summary;
    repair.add(&rear.summary);
    let results = (0..n_stops)
        .map(|s| {
            process_stop(
                s,
                &stops[s],
                &attitudes[s],
                [&front, &rear],
                &angles,
                config,
                readings.source,
            )
        })
        .collect();
    Ok(SeriesResult {
        source: readings.source,
        stops: results,
        repair,
    })
}

fn process_stop(
    s: usize,
    info: &StopInfo,
    attitude: &Attitude,
    series: [&RepairedSeries; 2],
    angles: &[f64],
    config: &ScanConfig,
    source: Source,
) -> StopResult {
    let heads = [Head::Front, Head::Rear];
    let what = |head: Head| {
        format!(
            "{} {} ring of stop {}",
            source.word(),
            head.word(),
            info.stop
        )
    };
    let samples = [
        samples_of(series[0], s, angles),
        samples_of(series[1], s, angles),
    ];
    let rejected = [0, 1].map(|i| series[i].rejected.get(s).copied().unwrap_or(true));
    let options = CorrectionOptions {
        centroid_method: config.centroid,
        chain: config.chain,
        diameter_directions: config.diameter_directions,
    };
    let corrected_stop = if let Some(i) = (0..2).find(|&i| rejected[i]) {
        Err(format!(
            "{}: rejected: too few valid readings to repair",
            what(heads[i])
        ))
    } else {
        correct_stop(&samples[1], &samples[0], config.pq_in, attitude, &options)
            .map_err(|e| format!("stop {}: {e}", info.stop))
    };
    let rings = std::array::from_fn(|i| {
        let head = heads[i];
        let corrected_ring = corrected_stop.as_ref().ok().map(|c| match head {
            Head::Front => &c.front,
            Head::Rear => &c.rear,
        });
        // Pipe-frame points by input index; x becomes the distance along the pipe.
        let mut pipe_points: Vec<Option<Point3<f64>>> = vec![None; angles.len()];
        if let (Ok(c), Some(ring)) = (&corrected_stop, corrected_ring) {
            for (&k, p) in ring.sample_indices.iter().zip(&ring.pipe_points) {
                if let Some(slot) = pipe_points.get_mut(k) {
                    *slot = Some(Point3::new(c.axial_distance(p, info.distance_in), p.y, p.z));
                }
            }
        }
        let points: Vec<RingPoint> = series[i].points[s]
            .iter()
            .zip(angles)
            .zip(pipe_points)
            .enumerate()
            .map(|(k, ((p, &a), corrected))| RingPoint {
                angular_stop: k as u32,
                angle_rad: a,
                radius: p.value,
                status: p.status,
                defect: p.defect,
                uncorrected: p.value.map(|r| {
                    let q = head_point(
                        head,
                        &RadialSample {
                            angle_rad: a,
                            radius: r,
                        },
                        config.pq_in,
                    );
                    Point3::new(q.x + info.distance_in, q.y, q.z)
                }),
                corrected,
            })
            .collect();
        let uncorrected = match corrected_ring {
            Some(ring) => Ok(ring.uncorrected),
            None if rejected[i] => Err(format!(
                "{}: rejected: too few valid readings to repair",
                what(head)
            )),
            None => ValidRing::new(&what(head), &samples[i])
                .and_then(|ring| {
                    SectionGeometry::of_ring(
                        &what(head),
                        &ring,
                        config.centroid,
                        config.diameter_directions,
                    )
                })
                .map_err(|e| e.to_string()),
        };
        let corrected = match (corrected_ring, &corrected_stop) {
            (Some(ring), _) => Ok(ring.corrected),
            (None, Err(e)) => Err(e.clone()),
            (None, Ok(_)) => Err(format!("{}: no corrected ring", what(head))),
        };
        let ovality_uncertainty_pct = corrected.as_ref().ok().map(|g| {
            ovality_uncertainty_pct(
                g.diameters.max,
                g.diameters.mean,
                config.radius_uncertainty_in,
            )
        });
        RingResult {
            head,
            rejected: rejected[i],
            repaired: series[i].repaired_in_ring(s),
            unrepaired: series[i].points[s]
                .iter()
                .filter(|p| p.status == PointStatus::Unrepaired)
                .count(),
            uncorrected,
            corrected,
            ovality_uncertainty_pct,
            points,
            rows_used: None,
        }
    });
    let (pose, chain) = match &corrected_stop {
        Ok(c) => (Ok(c.pose), Some(c.chain)),
        Err(e) => (Err(e.clone()), None),
    };
    StopResult {
        info: info.clone(),
        pose,
        chain,
        rings,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::repair::{Defect, Reading};

    /// Distance along angle t from a head at (dz, dy) off the centre of an ellipse with
    /// semi-axes `az` (horizontal) and `ay` (vertical): the section of a round pipe by the
    /// measurement plane of a robot pitched by acos(az / ay).
    fn ellipse_radius(az: f64, ay: f64, dz: f64, dy: f64, t: f64) -> f64 {
        let (s, c) = t.sin_cos();
        let a = (c / az).powi(2) + (s / ay).powi(2);
        let b = 2.0 * (dz * c / (az * az) + dy * s / (ay * ay));
        let cc = (dz / az).powi(2) + (dy / ay).powi(2) - 1.0;
        (-b + (b * b - 4.0 * a * cc).sqrt()) / (2.0 * a)
    }

    fn circle_radius(r: f64, dz: f64, dy: f64, t: f64) -> f64 {
        ellipse_radius(r, r, dz, dy, t)
    }

    fn stops(n: usize) -> Vec<StopInfo> {
        (0..n)
            .map(|i| StopInfo {
                stop: i as u32 + 1,
                increment_in: 0.5,
                distance_in: 0.5 * (i + 1) as f64,
                roll_deg: 0.0,
                pitch_deg: 0.0,
                u_roll_deg: None,
                u_pitch_deg: None,
            })
            .collect()
    }

    fn config(per_rev: u32) -> ScanConfig {
        ScanConfig {
            stepper: StepperConfig {
                full_steps_per_rev: per_rev,
                mode: crate::stepper::StepMode::Full,
                stops_per_rev: per_rev,
            },
            ..ScanConfig::seed_laser(32.358)
        }
    }

    #[test]
    fn kline_mcclintock_matches_the_seed_vector() {
        assert!((ovality_uncertainty_pct(12.04, 12.0, 0.001446) - 0.017070).abs() < 5e-7);
    }

    #[test]
    fn a_pitched_robot_in_a_round_pipe_is_corrected() {
        // Rear head 2 in above the axis, front head 3.5 in above: theta_v = atan(1.5/32.358).
        let n = 360;
        let cfg = config(n);
        let theta_v = (1.5f64 / 32.358).atan();
        let ring = |dy: f64| -> Vec<Reading> {
            (0..n)
                .map(|k| {
                    let t = cfg.angle_of(k).unwrap();
                    Ok(ellipse_radius(6.0, 6.0 / theta_v.cos(), 0.0, dy, t))
                })
                .collect()
        };
        let mut readings = HeadReadings {
            source: Source::Laser,
            front: vec![ring(3.5); 3],
            rear: vec![ring(2.0); 3],
        };
        // A hole on the middle front ring: three readings in a row missing.
        for k in 10..13 {
            readings.front[1][k as usize] = Err(Defect::Missing);
        }
        let st = stops(3);
        let att = vec![Attitude::default(); 3];
        let out = process_series(&st, &att, &readings, &cfg).unwrap();
        assert_eq!(out.repair.missing, 3);
        assert_eq!(out.repair.repaired_adjacent, 3);
        for s in &out.stops {
            let pose = s.pose.as_ref().unwrap();
            assert!((pose.theta_v - theta_v).abs() < 1e-9);
            for r in &s.rings {
                // Seen from a head off the axis, a circle is still a circle about its centroid.
                let c = r.corrected.as_ref().unwrap();
                // Uncorrected: the oblique section's (a - b)/(a + b); corrected: round.
                let u = r.uncorrected.as_ref().unwrap().ovality.max_based_pct;
                let expected = 100.0 * (1.0 / theta_v.cos() - 1.0) / (1.0 / theta_v.cos() + 1.0);
                assert!((u - expected).abs() < 1e-4, "{u} vs {expected}");
                assert!(
                    c.ovality.max_based_pct.abs() < 1e-3,
                    "{}",
                    c.ovality.max_based_pct
                );
                assert!((c.diameters.mean - 12.0).abs() < 1e-3);
                assert!((c.centroid.area - std::f64::consts::PI * 36.0).abs() < 0.05);
                for p in &r.points {
                    let cr = p.corrected_radius().unwrap();
                    assert!((cr - 6.0).abs() < 1e-6, "{cr}");
                }
                assert!(r.ovality_uncertainty_pct.unwrap() > 0.0);
            }
        }
        assert_eq!(out.stops[1].ring(Head::Front).repaired, 3);
        let mean = out.mean_ovality(true).unwrap();
        assert_eq!(mean.rings, 6);
        assert!(mean.mean_pct.abs() < 1e-3);
        assert_eq!(out.scan_points().len(), 3 * 2 * n as usize);
    }

    #[test]
    fn a_rejected_ring_costs_its_stop_a_pose_and_nothing_else() {
        let n = 40;
        let cfg = config(n);
        let good: Vec<Reading> = (0..n)
            .map(|k| Ok(circle_radius(6.0, 0.0, 1.0, cfg.angle_of(k).unwrap())))
            .collect();
        let mut readings = HeadReadings {
            source: Source::Tactile,
            front: vec![good.clone(); 2],
            rear: vec![good; 2],
        };
        readings.rear[0] = vec![Err(Defect::Zero); n as usize];
        let out = process_series(&stops(2), &[Attitude::default(); 2], &readings, &cfg).unwrap();
        assert!(out.stops[0].pose.as_ref().unwrap_err().contains("rejected"));
        assert!(out.stops[0].ring(Head::Rear).rejected);
        assert!(out.stops[0].ring(Head::Front).uncorrected.is_ok());
        assert!(out.stops[1].pose.is_ok());
        assert_eq!(out.stops_without_pose(), 1);
        assert_eq!(out.repair.unrepaired, n as usize);
    }

    #[test]
    fn inconsistent_inputs_and_zero_pq_are_errors() {
        let cfg = config(10);
        let ring: Vec<Reading> = vec![Ok(6.0); 10];
        let readings = HeadReadings {
            source: Source::Laser,
            front: vec![ring.clone()],
            rear: vec![ring],
        };
        let e = process_series(&stops(2), &[Attitude::default(); 2], &readings, &cfg).unwrap_err();
        assert!(e.to_string().contains("2 stops"), "{e}");
        let zero_pq = ScanConfig {
            pq_in: 0.0,
            ..cfg.clone()
        };
        let e = process_series(&stops(1), &[Attitude::default()], &readings, &zero_pq).unwrap_err();
        assert!(e.to_string().contains("|PQ|"), "{e}");
        let short = HeadReadings {
            source: Source::Laser,
            front: vec![vec![Ok(6.0); 9]],
            rear: vec![vec![Ok(6.0); 10]],
        };
        let e = process_series(&stops(1), &[Attitude::default()], &short, &cfg).unwrap_err();
        assert!(e.to_string().contains("9 readings"), "{e}");
    }
}
