//! Outlier detection and repair of rings (dissertation 7.1.1.1), with every changed value flagged.
//!
//! A *series* is the rings of one head and one source along a scan: `readings[ring][angular
//! stop]`, angular stops cyclic. The dissertation's rule: a missing or zero reading becomes the
//! mean of its two neighbours on the same ring; where two (or, generalised here, more) bad readings
//! come in a row, each becomes the mean of the readings at the same angular stop on the
//! adjacent rings (the ring before and the ring after; one of them at the ends of the scan).
//! Only measured values are used as sources, never repaired ones, so the result does not
//! depend on the order of repair. A value with no usable source stays unrepaired (`None`).
//!
//! As an option a robust detector marks outliers first: each reading's residual from a robust
//! local prediction made from its `half_window` neighbours on each side (itself excluded: a
//! repeated-median fit through the neighbour pair means, which follows the slope and the
//! curvature of the ring), scaled by the ring's median absolute residual x 1.4826 (a
//! Gaussian-consistent MAD); a residual above `threshold` scales is an outlier and is repaired
//! like a missing reading. A local prediction is used, not the ring's median, because an
//! off-centre head sees an offset ellipse whose radius varies by inches around the ring.
//!
//! A ring with fewer valid readings than `min_valid_fraction` of its stops (or fewer than 3)
//! is rejected: nothing in it is repaired and downstream geometry must skip it.

use serde::{Deserialize, Serialize};

use crate::error::Error;

/// What was wrong with a reading.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Defect {
    /// No reading: no record, no image, no laser peak, or a non-finite value.
    Missing,
    /// A logged zero (the dissertation's tactile encoder did this when it missed a reading).
    Zero,
    /// Marked by the robust detector.
    Outlier,
}

/// A reading before repair: a value, or why there is none.
pub type Reading = Result<f64, Defect>;

/// Classifies a logged value: `None` or non-finite is missing, an exact zero is a zero.
pub fn reading_of_logged(value: Option<f64>) -> Reading {
    match value {
        None => Err(Defect::Missing),
        Some(v) if !v.is_finite() => Err(Defect::Missing),
        Some(0.0) => Err(Defect::Zero),
        Some(v) => Ok(v),
    }
}

/// What became of a point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PointStatus {
    /// The reading as measured.
    Measured,
    /// Replaced by the mean of its two neighbours on the ring.
    RepairedRing,
    /// Replaced by the mean of the same angular stop on the adjacent rings.
    RepairedAdjacent,
    /// Bad and left without a value (no usable source, or its ring was rejected).
    Unrepaired,
}

/// Options of the robust (median/MAD) outlier detector.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobustOptions {
    /// Ring neighbours on each side used for the local prediction (6: a 13-wide window).
    pub half_window: usize,
    /// Residuals above this many robust scales are outliers.
    pub threshold: f64,
    /// Floor of the robust scale, in the readings' unit, so that exact (noise-free) rings
    /// do not flag rounding differences.
    pub min_scale: f64,
}

impl Default for RobustOptions {
    fn default() -> Self {
        Self {
            half_window: 6,
            threshold: 5.0,
            min_scale: 1e-4,
        }
    }
}

/// Repair options.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RepairOptions {
    /// Run the robust detector before repairing (off: the dissertation's rule alone).
    pub robust: Option<RobustOptions>,
    /// Rings with fewer valid readings than this fraction of their stops are rejected.
    pub min_valid_fraction: f64,
}

impl Default for RepairOptions {
    fn default() -> Self {
        Self {
            robust: None,
            min_valid_fraction: 0.5,
        }
    }
}

/// Counts of what repair found and did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct RepairSummary {
    /// Points in the series.
    pub points: usize,
    /// Readings missing.
    pub missing: usize,
    /// Readings logged as zero.
    pub zero: usize,
    /// Readings marked by the robust detector.
    pub outliers: usize,
    /// Points repaired from their ring neighbours.
    pub repaired_ring: usize,
    /// Points repaired from the adjacent rings.
    pub repaired_adjacent: usize,
    /// Bad points left without a value.
    pub unrepaired: usize,
    /// Rings rejected for too few valid readings.
    pub rejected_rings: usize,
}

impl RepairSummary {
    /// Adds another summary's counts to this one.
    pub fn add(&mut self, other: &Self) {
        self.points += other.points;
        self.missing += other.missing;
        self.zero += other.zero;
        self.outliers += other.outliers;
        self.repaired_ring += other.repaired_ring;
        self.repaired_adjacent += other.repaired_adjacent;
        self.unrepaired += other.unrepaired;
        self.rejected_rings += other.rejected_rings;
    }

    /// Points repaired by either rule.
    pub fn repaired(&self) -> usize {
        self.repaired_ring + self.repaired_adjacent
    }

    /// Points that were bad (missing, zero or outlier).
    pub fn flagged(&self) -> usize {
        self.missing + self.zero + self.outliers
    }
}

/// One point after repair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RepairedPoint {
    /// The value, measured or repaired; `None` when unrepaired.
    pub value: Option<f64>,
    /// What became of it.
    pub status: PointStatus,
    /// What was wrong with the reading, if anything.
    pub defect: Option<Defect>,
}

/// A repaired series: `points[ring][angular stop]`.
#[derive(Debug, Clone, PartialEq)]
pub struct RepairedSeries {
    /// The points.
    pub points: Vec<Vec<RepairedPoint>>,
    /// Per ring: rejected for too few valid readings.
    pub rejected: Vec<bool>,
    /// The counts.
    pub summary: RepairSummary,
}

impl RepairedSeries {
    /// Points of ring `ring` that were repaired.
    pub fn repaired_in_ring(&self, ring: usize) -> usize {
        self.points.get(ring).map_or(0, |r| {
            r.iter()
                .filter(|p| {
                    matches!(
                        p.status,
                        PointStatus::RepairedRing | PointStatus::RepairedAdjacent
                    )
                })
                .count()
        })
    }

    /// The values of ring `ring` (None where unrepaired).
    pub fn values(&self, ring: usize) -> Vec<Option<f64>> {
        self.points
            .get(ring)
            .map_or_else(Vec::new, |r| r.iter().map(|p| p.value).collect())
    }
}

fn median(values: &mut [f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let n = values.len();
    Some(if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    })
}

/// The robust prediction of reading `i` of a cyclic ring from its neighbours: the pair means
/// `p_d = (x[i-d] + x[i+d]) / 2` for d = 1..=h cancel any linear (and cubic) trend, and a
/// Siegel repeated-median line through `(d^2, p_d)` removes the curvature; its intercept is the
/// prediction. One bad reading spoils only one pair, and the repeated median tolerates up to
/// half the pairs being spoilt. `None` with fewer than 3 usable pairs.
fn robust_prediction(ring: &[Reading], i: usize, h: usize) -> Option<f64> {
    let n = ring.len();
    let mut pairs: Vec<(f64, f64)> = Vec::with_capacity(h);
    for d in 1..=h {
        if let (Ok(a), Ok(b)) = (ring[(i + d) % n], ring[(i + n - d) % n]) {
            pairs.push(((d * d) as f64, 0.5 * (a + b)));
        }
    }
    if pairs.len() < 3 {
        return None;
    }
    let mut slopes = Vec::with_capacity(pairs.len());
    let mut inner = Vec::with_capacity(pairs.len());
    for (j, &(xj, yj)) in pairs.iter().enumerate() {
        inner.clear();
        inner.extend(
            pairs
                .iter()
                .enumerate()
                .filter(|&(k, _)| k != j)
                .map(|(_, &(xk, yk))| (yk - yj) / (xk - xj)),
        );
        slopes.extend(median(&mut inner));
    }
    let slope = median(&mut slopes)?;
    let mut intercepts: Vec<f64> = pairs.iter().map(|&(x, y)| y - slope * x).collect();
    median(&mut intercepts)
}

/// Marks outliers of one cyclic ring with the robust detector (see the module docs). Returns
/// the ring with outliers replaced by `Err(Defect::Outlier)`.
pub fn mark_outliers(ring: &[Reading], options: &RobustOptions) -> Vec<Reading> {
    let n = ring.len();
    let h = options.half_window.min(n.saturating_sub(1) / 2);
    let residuals: Vec<Option<f64>> = ring
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let x = r.ok()?;
            robust_prediction(ring, i, h).map(|m| x - m)
        })
        .collect();
    let mut abs: Vec<f64> = residuals.iter().flatten().map(|r| r.abs()).collect();
    let scale = median(&mut abs)
        .map_or(0.0, |m| 1.4826 * m)
        .max(options.min_scale);
    ring.iter()
        .zip(&residuals)
        .map(|(&r, res)| match res {
            Some(res) if res.abs() > options.threshold * scale => Err(Defect::Outlier),
            _ => r,
        })
        .collect()
}

/// Repairs a series (see the module docs).
///
/// # Errors
/// [`Error::Config`] when the rings have different lengths or `min_valid_fraction` is not in
/// [0, 1].
pub fn repair_series(
    readings: &[Vec<Reading>],
    options: &RepairOptions,
) -> Result<RepairedSeries, Error> {
    if !(0.0..=1.0).contains(&options.min_valid_fraction) {
        return Err(Error::Config {
            what: "repair".into(),
            message: format!(
                "min_valid_fraction {} is not in [0, 1]",
                options.min_valid_fraction
            ),
        });
    }
    let n = readings.first().map_or(0, Vec::len);
    if let Some((i, r)) = readings.iter().enumerate().find(|(_, r)| r.len() != n) {
        return Err(Error::Config {
            what: "repair".into(),
            message: format!("ring {i} has {} angular stops; ring 0 has {n}", r.len()),
        });
    }
    let marked: Vec<Vec<Reading>> = match &options.robust {
        Some(robust) => readings.iter().map(|r| mark_outliers(r, robust)).collect(),
        None => readings.to_vec(),
    };
    let min_valid = ((options.min_valid_fraction * n as f64).ceil() as usize).max(3);
    let rejected: Vec<bool> = marked
        .iter()
        .map(|r| r.iter().filter(|x| x.is_ok()).count() < min_valid)
        .collect();
    let mut summary = RepairSummary {
        rejected_rings: rejected.iter().filter(|&&r| r).count(),
        ..RepairSummary::default()
    };
    let good = |ring: usize, k: usize| -> Option<f64> {
        if rejected.get(ring).copied().unwrap_or(true) {
            return None;
        }
        marked.get(ring).and_then(|r| r.get(k)).and_then(|x| x.ok())
    };
    let mut points = Vec::with_capacity(marked.len());
    for (ring, row) in marked.iter().enumerate() {
        let mut out = Vec::with_capacity(n);
        for (k, reading) in row.iter().enumerate() {
            summary.points += 1;
            let defect = match reading {
                Ok(v) => {
                    out.push(RepairedPoint {
                        value: Some(*v),
                        status: PointStatus::Measured,
                        defect: None,
                    });
                    continue;
                }
                Err(d) => *d,
            };
            match defect {
                Defect::Missing => summary.missing += 1,
                Defect::Zero => summary.zero += 1,
                Defect::Outlier => summary.outliers += 1,
            }
            let (value, status) = if rejected[ring] {
                (None, PointStatus::Unrepaired)
            } else {
                let prev = row[(k + n - 1) % n].ok();
                let next = row[(k + 1) % n].ok();
                match (prev, next) {
                    (Some(a), Some(b)) => (Some(0.5 * (a + b)), PointStatus::RepairedRing),
                    _ => {
                        let before = ring.checked_sub(1).and_then(|r| good(r, k));
                        let after = good(ring + 1, k);
                        match (before, after) {
                            (Some(a), Some(b)) => {
                                (Some(0.5 * (a + b)), PointStatus::RepairedAdjacent)
                            }
                            (Some(a), None) | (None, Some(a)) => {
                                (Some(a), PointStatus::RepairedAdjacent)
                            }
                            (None, None) => (None, PointStatus::Unrepaired),
                        }
                    }
                }
            };
            match status {
                PointStatus::RepairedRing => summary.repaired_ring += 1,
                PointStatus::RepairedAdjacent => summary.repaired_adjacent += 1,
                _ => summary.unrepaired += 1,
            }
            out.push(RepairedPoint {
                value,
                status,
                defect: Some(defect),
            });
        }
        points.push(out);
    }
    Ok(RepairedSeries {
        points,
        rejected,
        summary,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    fn ring(base: f64, n: usize) -> Vec<Reading> {
        (0..n)
            .map(|k| Ok(base + 0.1 * (k as f64 * std::f64::consts::TAU / n as f64).cos()))
            .collect()
    }

    #[test]
    fn seed_rule_single_and_double_gaps() {
        let mut rings = vec![ring(6.0, 20), ring(6.1, 20), ring(6.2, 20)];
        rings[1][5] = Err(Defect::Zero);
        rings[1][10] = Err(Defect::Missing);
        rings[1][11] = Err(Defect::Missing);
        // A gap that wraps around the ring's start.
        rings[1][19] = Err(Defect::Zero);
        rings[1][0] = Err(Defect::Zero);
        let out = repair_series(&rings, &RepairOptions::default()).unwrap();
        let p = &out.points[1];
        let val = |r: usize, k: usize| rings[r][k].unwrap();
        assert_eq!(p[5].status, PointStatus::RepairedRing);
        assert_eq!(p[5].defect, Some(Defect::Zero));
        assert!((p[5].value.unwrap() - 0.5 * (val(1, 4) + val(1, 6))).abs() < 1e-15);
        for k in [10, 11, 19, 0] {
            assert_eq!(p[k].status, PointStatus::RepairedAdjacent, "k = {k}");
            assert!((p[k].value.unwrap() - 0.5 * (val(0, k) + val(2, k))).abs() < 1e-15);
        }
        let s = out.summary;
        assert_eq!(
            (
                s.zero,
                s.missing,
                s.repaired_ring,
                s.repaired_adjacent,
                s.unrepaired
            ),
            (3, 2, 1, 4, 0)
        );
        assert_eq!(s.points, 60);
        assert_eq!(out.repaired_in_ring(1), 5);
        assert_eq!(out.repaired_in_ring(0), 0);
    }

    #[test]
    fn ends_of_the_scan_use_the_one_adjacent_ring_and_unrepairable_points_are_flagged() {
        let mut rings = vec![ring(6.0, 12), ring(6.1, 12)];
        rings[0][3] = Err(Defect::Missing);
        rings[0][4] = Err(Defect::Missing);
        rings[1][4] = Err(Defect::Missing);
        rings[1][5] = Err(Defect::Missing);
        let out = repair_series(&rings, &RepairOptions::default()).unwrap();
        assert_eq!(out.points[0][3].value, rings[1][3].ok());
        // Same angle missing on the only adjacent ring: no source.
        assert_eq!(out.points[0][4].status, PointStatus::Unrepaired);
        assert_eq!(out.points[0][4].value, None);
        assert_eq!(out.points[1][4].status, PointStatus::Unrepaired);
        assert_eq!(out.points[1][5].value, rings[0][5].ok());
        assert_eq!(out.summary.unrepaired, 2);
        assert_eq!(out.summary.flagged(), 4);
    }

    #[test]
    fn all_zero_and_sparse_rings_are_rejected_not_invented() {
        let mut rings = vec![ring(6.0, 10), vec![Err(Defect::Zero); 10], ring(6.2, 10)];
        rings[2][0] = Err(Defect::Missing);
        rings[2][1] = Err(Defect::Missing);
        let out = repair_series(&rings, &RepairOptions::default()).unwrap();
        assert_eq!(out.rejected, vec![false, true, false]);
        assert!(
            out.points[1]
                .iter()
                .all(|p| p.status == PointStatus::Unrepaired && p.value.is_none())
        );
        // The rejected ring is not a source for its neighbours, and ring 2 is the last ring.
        assert_eq!(out.points[2][0].status, PointStatus::Unrepaired);
        assert_eq!(out.points[2][0].value, None);
        assert_eq!(out.summary.rejected_rings, 1);
        assert_eq!(out.summary.unrepaired, 12);
        // Fewer than 3 valid points is always rejected.
        let tiny = vec![vec![Ok(1.0), Ok(1.0), Err(Defect::Zero), Err(Defect::Zero)]];
        let out = repair_series(
            &tiny,
            &RepairOptions {
                min_valid_fraction: 0.0,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(out.rejected, vec![true]);
    }

    #[test]
    fn robust_detector_finds_injected_outliers_and_nothing_else() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let noise = Normal::new(0.0, 0.002).unwrap();
        let n = 200;
        // A head 3.5 in above the axis of a 6 in ring with a 1 % ellipse on it: the radius
        // goes from 2.5 in to 9.5 in around the ring.
        let truth = |t: f64| {
            let (e, r) = (3.5, 6.0 * (1.0 + 0.01 * (2.0 * t).cos()));
            -e * t.sin() + (r * r - e * e * t.cos().powi(2)).sqrt()
        };
        let mut rings: Vec<Vec<Reading>> = (0..5)
            .map(|_| {
                (0..n)
                    .map(|k| {
                        let t = k as f64 * std::f64::consts::TAU / n as f64;
                        Ok(truth(t) + noise.sample(&mut rng))
                    })
                    .collect()
            })
            .collect();
        let spikes = [(1, 17, 0.2), (2, 100, -0.3), (3, 150, 0.05), (3, 151, 0.06)];
        for &(r, k, d) in &spikes {
            rings[r][k] = rings[r][k].map(|v| v + d);
        }
        let robust = RepairOptions {
            robust: Some(RobustOptions::default()),
            ..Default::default()
        };
        let out = repair_series(&rings, &robust).unwrap();
        let found: Vec<(usize, usize)> = (0..5)
            .flat_map(|r| (0..n).map(move |k| (r, k)))
            .filter(|&(r, k)| out.points[r][k].defect == Some(Defect::Outlier))
            .collect();
        assert_eq!(out.summary.outliers, spikes.len(), "{found:?}");
        for &(r, k, _) in &spikes {
            assert_eq!(out.points[r][k].defect, Some(Defect::Outlier));
            let t = k as f64 * std::f64::consts::TAU / n as f64;
            assert!((out.points[r][k].value.unwrap() - truth(t)).abs() < 0.01);
        }
        // The dissertation's rule alone leaves them in.
        let plain = repair_series(&rings, &RepairOptions::default()).unwrap();
        assert_eq!(plain.summary.flagged(), 0);
    }

    #[test]
    fn ragged_series_is_an_error() {
        let rings = vec![ring(6.0, 10), ring(6.0, 9)];
        assert!(
            repair_series(&rings, &RepairOptions::default())
                .unwrap_err()
                .to_string()
                .contains("ring 1")
        );
        assert_eq!(reading_of_logged(Some(0.0)), Err(Defect::Zero));
        assert_eq!(reading_of_logged(Some(f64::NAN)), Err(Defect::Missing));
        assert_eq!(reading_of_logged(Some(0.9)), Ok(0.9));
    }
}
