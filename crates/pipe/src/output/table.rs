//! The ring table CSV: one row per ring (source, stop, head).
//!
//! Columns: `source, stop, head, distance_in, theta_h_deg, theta_v_deg, roll_deg,
//! pipe_pitch_deg, u_roll_deg, u_pitch_deg, ovality_uncorrected_pct, ovality_pct,
//! ovality_min_based_pct, ovality_uncertainty_pct, d_max_in, d_min_in, d_mean_in, flow_area_in2,
//! repaired, unrepaired, status, rows_used`. `ovality_pct` is the corrected max-based ASTM F1216 ovality and
//! `ovality_uncertainty_pct` its Kline-McClintock uncertainty; `flow_area_in2` the area of the
//! corrected section. `u_roll_deg` and `u_pitch_deg` are the standard uncertainties of the
//! stop's accelerometer roll and pitch when they come from a calibrated accelerometer
//! ([`crate::accel`]); empty when the raw file's logged angles were used. Cells are empty where a
//! value could not be computed, and `status` then says why (`ok` otherwise). `rows_used` is the
//! fewest image rows behind one laser reading of the ring (1 with a 1-D head model, the rows
//! combined with a pinhole model); empty for tactile rings.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::output::plot::BumpPoint;
use crate::ring::{Head, Source};
use crate::scan::SeriesResult;

/// One row of the ring table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RingRow {
    /// Laser or tactile.
    pub source: Source,
    /// Stop number.
    pub stop: u32,
    /// `F` or `R`.
    pub head: char,
    /// Cumulative distance, inches.
    pub distance_in: f64,
    /// Robot yaw relative to the pipe, degrees.
    pub theta_h_deg: Option<f64>,
    /// Robot pitch relative to the pipe, degrees.
    pub theta_v_deg: Option<f64>,
    /// Roll the transform chain undid, degrees.
    pub roll_deg: Option<f64>,
    /// Pipe pitch relative to gravity, degrees.
    pub pipe_pitch_deg: Option<f64>,
    /// Standard uncertainty of the accelerometer roll, degrees.
    pub u_roll_deg: Option<f64>,
    /// Standard uncertainty of the accelerometer pitch, degrees.
    pub u_pitch_deg: Option<f64>,
    /// Max-based ovality as measured (no pose correction), percent.
    pub ovality_uncorrected_pct: Option<f64>,
    /// Max-based ovality after correction, percent.
    pub ovality_pct: Option<f64>,
    /// Min-based ovality after correction, percent.
    pub ovality_min_based_pct: Option<f64>,
    /// Kline-McClintock uncertainty of `ovality_pct`, percent.
    pub ovality_uncertainty_pct: Option<f64>,
    /// Largest corrected diameter, inches.
    pub d_max_in: Option<f64>,
    /// Smallest corrected diameter, inches.
    pub d_min_in: Option<f64>,
    /// Mean corrected diameter, inches.
    pub d_mean_in: Option<f64>,
    /// Corrected flow area, square inches.
    pub flow_area_in2: Option<f64>,
    /// Points repaired on the ring.
    pub repaired: usize,
    /// Points left without a value.
    pub unrepaired: usize,
    /// `ok`, or why a value is missing.
    pub status: String,
    /// The fewest image rows behind one laser reading of the ring; `None` for tactile rings.
    /// Read as `None` from tables written before the column existed.
    #[serde(default)]
    pub rows_used: Option<usize>,
}

/// The rows of a series, in stop order, front before rear.
pub fn ring_rows(series: &SeriesResult) -> Vec<RingRow> {
    let mut rows = Vec::new();
    for stop in &series.stops {
        let pose = stop.pose.as_ref().ok();
        for ring in &stop.rings {
            let corrected = ring.corrected.as_ref().ok();
            let status = match (&ring.uncorrected, &ring.corrected) {
                (Ok(_), Ok(_)) => "ok".to_string(),
                (Err(e), _) | (Ok(_), Err(e)) => e.clone(),
            };
            rows.push(RingRow {
                source: series.source,
                stop: stop.info.stop,
                head: match ring.head {
                    Head::Front => 'F',
                    Head::Rear => 'R',
                },
                distance_in: stop.info.distance_in,
                theta_h_deg: pose.map(|p| p.theta_h.to_degrees()),
                theta_v_deg: pose.map(|p| p.theta_v.to_degrees()),
                roll_deg: stop.chain.map(|c| c.roll.to_degrees()),
                pipe_pitch_deg: stop.chain.map(|c| c.pipe_pitch.to_degrees()),
                u_roll_deg: stop.info.u_roll_deg,
                u_pitch_deg: stop.info.u_pitch_deg,
                ovality_uncorrected_pct: ring
                    .uncorrected
                    .as_ref()
                    .ok()
                    .map(|g| g.ovality.max_based_pct),
                ovality_pct: corrected.map(|g| g.ovality.max_based_pct),
                ovality_min_based_pct: corrected.map(|g| g.ovality.min_based_pct),
                ovality_uncertainty_pct: ring.ovality_uncertainty_pct,
                d_max_in: corrected.map(|g| g.diameters.max),
                d_min_in: corrected.map(|g| g.diameters.min),
                d_mean_in: corrected.map(|g| g.diameters.mean),
                flow_area_in2: corrected.map(|g| g.centroid.area),
                repaired: ring.repaired,
                unrepaired: ring.unrepaired,
                status,
                rows_used: ring.rows_used,
            });
        }
    }
    rows
}

/// The ring table CSV of one or more series.
///
/// # Errors
/// [`Error::Output`] if serialisation fails.
pub fn ring_table_csv(series: &[&SeriesResult]) -> Result<String, Error> {
    let fail = |e: &dyn std::fmt::Display| Error::Output {
        what: "ring table".into(),
        message: e.to_string(),
    };
    let mut w = csv::Writer::from_writer(Vec::new());
    for s in series {
        for row in ring_rows(s) {
            w.serialize(row).map_err(|e| fail(&e))?;
        }
    }
    let bytes = w.into_inner().map_err(|e| fail(&e))?;
    String::from_utf8(bytes).map_err(|e| fail(&e))
}

/// Reads a ring table CSV back.
///
/// # Errors
/// [`Error::ScanFile`] naming the line of a row that does not parse.
pub fn read_ring_table(text: &str, file: &Path) -> Result<Vec<RingRow>, Error> {
    csv::Reader::from_reader(text.as_bytes())
        .deserialize()
        .map(|r| {
            r.map_err(|e: csv::Error| Error::ScanFile {
                file: file.to_path_buf(),
                line: e.position().map_or(0, |p| p.line() as usize),
                message: e.to_string(),
            })
        })
        .collect()
}

/// A bump scan's point of the measured-versus-predicted plot (dissertation 7.1.4, Fig. 7.4-7.5)
/// from its ring table: the mean *uncorrected* max-based ovality of the `source` rings (the ovality
/// a profiler without pose correction perceives on the bump), and as its uncertainty the
/// root-mean-square of those rings' Kline-McClintock uncertainties (a single ring's, not
/// divided by the ring count: the heads' calibration error is shared by every ring).
/// `file` names the table in errors.
///
/// # Errors
/// [`Error::InvalidValue`] for a negative or non-finite bump height, or a table with no
/// `source` ring that has an uncorrected ovality and an uncertainty.
pub fn bump_point(
    rows: &[RingRow],
    source: Source,
    bump_in: f64,
    file: &Path,
) -> Result<BumpPoint, Error> {
    if !(bump_in.is_finite() && bump_in >= 0.0) {
        return Err(Error::invalid(
            format!("bump height of {}", file.display()),
            format!("{bump_in}: expected a finite height, zero or more"),
        ));
    }
    let rings: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.source == source)
        .filter_map(|r| Some((r.ovality_uncorrected_pct?, r.ovality_uncertainty_pct?)))
        .filter(|(q, u)| q.is_finite() && u.is_finite())
        .collect();
    if rings.is_empty() {
        return Err(Error::invalid(
            file.display().to_string(),
            format!(
                "no {} ring with an ovality and its uncertainty",
                source.word()
            ),
        ));
    }
    let n = rings.len() as f64;
    Ok(BumpPoint {
        bump_in,
        measured_pct: rings.iter().map(|r| r.0).sum::<f64>() / n,
        uncertainty_pct: (rings.iter().map(|r| r.1 * r.1).sum::<f64>() / n).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str = "source,stop,head,distance_in,theta_h_deg,theta_v_deg,roll_deg,\
        pipe_pitch_deg,u_roll_deg,u_pitch_deg,ovality_uncorrected_pct,ovality_pct,\
        ovality_min_based_pct,ovality_uncertainty_pct,d_max_in,d_min_in,d_mean_in,\
        flow_area_in2,repaired,unrepaired,status\n";

    #[test]
    fn a_bump_point_is_the_mean_uncorrected_ovality_of_the_source_rings() {
        let text = format!(
            "{HEADER}laser,1,F,0.5,0,2,0,0,,,0.30,0.1,0.1,0.017,12,11.9,12,113,0,0,ok\n\
             laser,1,R,0.5,0,2,0,0,,,0.50,0.1,0.1,0.018,12,11.9,12,113,0,0,ok\n\
             laser,2,F,1.0,,,,,,,,,,,,,,,0,0,rejected\n\
             tactile,1,F,0.5,0,2,0,0,,,9.0,0.1,0.1,0.5,12,11.9,12,113,0,0,ok\n"
        );
        let rows = read_ring_table(&text, Path::new("rings.csv")).unwrap();
        let p = bump_point(&rows, Source::Laser, 0.25, Path::new("rings.csv")).unwrap();
        assert_eq!(p.bump_in, 0.25);
        assert!((p.measured_pct - 0.40).abs() < 1e-12);
        let rms = ((0.017f64.powi(2) + 0.018f64.powi(2)) / 2.0).sqrt();
        assert!((p.uncertainty_pct - rms).abs() < 1e-15);
        let e = bump_point(&rows[2..3], Source::Laser, 0.25, Path::new("rings.csv")).unwrap_err();
        assert!(e.to_string().contains("rings.csv: no laser ring"), "{e}");
        assert!(bump_point(&rows, Source::Laser, -1.0, Path::new("rings.csv")).is_err());
    }
}
