//! ASCII PLY point clouds of a processed scan.
//!
//! One vertex per point that has a value (measured or repaired), with properties
//! `x y z` (inches; x along the scan), `radius` (from the head uncorrected, from the pipe axis
//! corrected), `ring` (stop number), `angle` (head angle, degrees), `head` (0 front, 1 rear),
//! `status` (0 measured, 1 repaired from the ring, 2 repaired from adjacent rings) and
//! `red green blue` (deviation of `radius` from nominal). Points left unrepaired, and every
//! point of a stop without a pose in the corrected cloud, are not vertices; the header says how
//! many in a `comment omitted` line.

use std::fmt::Write;

use super::{Frame, deviation_colour};
use crate::repair::PointStatus;
use crate::ring::Head;
use crate::scan::SeriesResult;

/// The PLY text of a series' points in `frame`, coloured by deviation from `nominal` on a
/// scale saturating at `range`.
pub fn point_cloud_ply(series: &SeriesResult, frame: Frame, nominal: f64, range: f64) -> String {
    let mut body = String::new();
    let (mut vertices, mut omitted) = (0usize, 0usize);
    for stop in &series.stops {
        for ring in &stop.rings {
            for p in &ring.points {
                let (pos, radius) = match frame {
                    Frame::Uncorrected => (p.uncorrected, p.radius),
                    Frame::Corrected => (p.corrected, p.corrected_radius()),
                };
                let (Some(pos), Some(radius)) = (pos, radius) else {
                    omitted += 1;
                    continue;
                };
                let [r, g, b] = deviation_colour(radius - nominal, range);
                let head = match ring.head {
                    Head::Front => 0,
                    Head::Rear => 1,
                };
                let status = match p.status {
                    PointStatus::Measured => 0,
                    PointStatus::RepairedRing => 1,
                    PointStatus::RepairedAdjacent => 2,
                    PointStatus::Unrepaired => 3,
                };
                // Writing to a String cannot fail.
                let _ = writeln!(
                    body,
                    "{:.6} {:.6} {:.6} {:.6} {} {:.4} {head} {status} {r} {g} {b}",
                    pos.x,
                    pos.y,
                    pos.z,
                    radius,
                    stop.info.stop,
                    p.angle_rad.to_degrees()
                );
                vertices += 1;
            }
        }
    }
    let mut out = String::with_capacity(body.len() + 600);
    let _ = write!(
        out,
        "ply\nformat ascii 1.0\n\
         comment laserprof-pipe {source} {frame} points, inches\n\
         comment nominal radius {nominal:.6} in, colour range +/-{range:.6} in\n\
         comment omitted {omitted} points without a value{pose}\n\
         element vertex {vertices}\n\
         property float x\nproperty float y\nproperty float z\nproperty float radius\n\
         property int ring\nproperty float angle\nproperty uchar head\nproperty uchar status\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n",
        source = series.source.word(),
        frame = frame.word(),
        pose = if frame == Frame::Corrected {
            " or without a pose"
        } else {
            ""
        },
    );
    out.push_str(&body);
    out
}
