//! ASCII PLY point clouds of a processed scan.
//!
//! One vertex per point that has a value (measured or repaired), with properties
//! `x y z` (the scan's unit, inches for the rotating heads; x along the scan), `radius` (from
//! the head uncorrected, from the pipe axis corrected), `ring` (stop or frame number), `angle`
//! (head angle, degrees), `head` (0 front, 1 rear; 0 for a ring head), `status` (0 measured, 1
//! repaired from the ring, 2 repaired from adjacent rings) and `red green blue` (deviation of
//! `radius` from nominal). Points left unrepaired, and every point of a stop without a pose in
//! the corrected cloud, are not vertices; the header says how many in a `comment omitted` line.

use std::fmt::Write;
use std::path::Path;

use nalgebra::Point3;

use super::{Frame, deviation_colour};
use crate::error::Error;
use crate::repair::PointStatus;
use crate::ring::Head;
use crate::scan::SeriesResult;

/// One vertex of a point cloud.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CloudPoint {
    /// Position, the cloud's unit.
    pub position: Point3<f64>,
    /// Radius (from the head, or from the pipe axis).
    pub radius: f64,
    /// Stop or frame number.
    pub ring: u32,
    /// Head angle, degrees.
    pub angle_deg: f64,
    /// 0 front (or the only head), 1 rear.
    pub head: u8,
    /// 0 measured, 1 repaired from the ring, 2 repaired from adjacent rings.
    pub status: u8,
}

/// What a cloud's header says about it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CloudHeader<'a> {
    /// What the points are (`laser corrected`).
    pub what: &'a str,
    /// The length unit's name (`inches`) and symbol (`in`).
    pub unit: (&'a str, &'a str),
    /// Points left out.
    pub omitted: usize,
    /// Why points were left out (`without a value or without a pose`).
    pub omitted_why: &'a str,
    /// Nominal radius of the colour scale.
    pub nominal: f64,
    /// Deviation at which the colour scale saturates.
    pub range: f64,
}

impl<'a> CloudHeader<'a> {
    /// The header of a cloud of `what` points in `frame`, `omitted` of them left out for want
    /// of a value (or of a pose, corrected), coloured about `nominal` up to `range`.
    pub fn new(
        what: &'a str,
        unit: (&'a str, &'a str),
        frame: Frame,
        omitted: usize,
        nominal: f64,
        range: f64,
    ) -> Self {
        Self {
            what,
            unit,
            omitted,
            omitted_why: match frame {
                Frame::Uncorrected => "without a value",
                Frame::Corrected => "without a value or without a pose",
            },
            nominal,
            range,
        }
    }
}

/// The PLY text of a series' points in `frame`, coloured by deviation from `nominal` on a
/// scale saturating at `range`.
pub fn point_cloud_ply(series: &SeriesResult, frame: Frame, nominal: f64, range: f64) -> String {
    let mut points = Vec::new();
    let mut omitted = 0usize;
    for stop in &series.stops {
        for ring in &stop.rings {
            for p in &ring.points {
                let (pos, radius) = match frame {
                    Frame::Uncorrected => (p.uncorrected, p.radius),
                    Frame::Corrected => (p.corrected, p.corrected_radius()),
                };
                let (Some(position), Some(radius)) = (pos, radius) else {
                    omitted += 1;
                    continue;
                };
                points.push(CloudPoint {
                    position,
                    radius,
                    ring: stop.info.stop,
                    angle_deg: p.angle_rad.to_degrees(),
                    head: match ring.head {
                        Head::Front => 0,
                        Head::Rear => 1,
                    },
                    status: match p.status {
                        PointStatus::Measured => 0,
                        PointStatus::RepairedRing => 1,
                        PointStatus::RepairedAdjacent => 2,
                        PointStatus::Unrepaired => 3,
                    },
                });
            }
        }
    }
    let what = format!("{} {}", series.source.word(), frame.word());
    cloud_ply(
        &CloudHeader::new(&what, ("inches", "in"), frame, omitted, nominal, range),
        &points,
    )
}

/// The PLY text of any scan's points (module documentation), coloured by their radius'
/// deviation from `header.nominal`.
pub fn cloud_ply(header: &CloudHeader<'_>, points: &[CloudPoint]) -> String {
    let mut body = String::new();
    for p in points {
        let [r, g, b] = deviation_colour(p.radius - header.nominal, header.range);
        // Writing to a String cannot fail.
        let _ = writeln!(
            body,
            "{:.6} {:.6} {:.6} {:.6} {} {:.4} {} {} {r} {g} {b}",
            p.position.x,
            p.position.y,
            p.position.z,
            p.radius,
            p.ring,
            p.angle_deg,
            p.head,
            p.status
        );
    }
    let mut out = String::with_capacity(body.len() + 600);
    let _ = write!(
        out,
        "ply\nformat ascii 1.0\n\
         comment laserprof-pipe {what} points, {unit_name}\n\
         comment nominal radius {nominal:.6} {unit}, colour range +/-{range:.6} {unit}\n\
         comment omitted {omitted} points {why}\n\
         element vertex {vertices}\n\
         property float x\nproperty float y\nproperty float z\nproperty float radius\n\
         property int ring\nproperty float angle\nproperty uchar head\nproperty uchar status\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n",
        what = header.what,
        unit_name = header.unit.0,
        unit = header.unit.1,
        nominal = header.nominal,
        range = header.range,
        omitted = header.omitted,
        why = header.omitted_why,
        vertices = points.len(),
    );
    out.push_str(&body);
    out
}

/// An ASCII PLY cloud read back: its vertex properties in order and one row of numbers per
/// vertex.
#[derive(Debug, Clone, PartialEq)]
pub struct AsciiCloud {
    /// The vertex element's property names (`x`, `y`, `z`, `radius`, ...).
    pub properties: Vec<String>,
    /// One row per vertex, a number per property.
    pub vertices: Vec<Vec<f64>>,
}

/// Reads an ASCII PLY cloud of one vertex element, as [`cloud_ply`] writes it, from `text`
/// (the contents of `path`, which names it in errors), checking that the header declares as
/// many vertices, and each vertex as many numbers, as there are.
///
/// ```
/// use laserprof_pipe::output::ply::read_ascii_cloud;
/// let text = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n\
///             end_header\n1 2\n3.5 -4\n";
/// let cloud = read_ascii_cloud(text, "a.ply".as_ref()).unwrap();
/// assert_eq!(cloud.properties, ["x", "y"]);
/// assert_eq!(cloud.vertices, [vec![1.0, 2.0], vec![3.5, -4.0]]);
/// ```
///
/// # Errors
/// [`Error::ScanFile`] naming the line: not an ASCII PLY, no `element vertex` count or
/// `end_header`, a vertex with too few or too many values or one that is not a number, fewer or
/// more vertices than declared.
pub fn read_ascii_cloud(text: &str, path: &Path) -> Result<AsciiCloud, Error> {
    let error = |line: usize, message: String| Error::ScanFile {
        file: path.to_path_buf(),
        line,
        message,
    };
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
    if lines.next().map(|(_, l)| l) != Some("ply") {
        return Err(error(1, "not a PLY file (no 'ply' line first)".into()));
    }
    let (mut declared, mut properties, mut ascii) = (None, Vec::new(), false);
    let body_start = loop {
        let Some((n, line)) = lines.next() else {
            return Err(error(0, "the header has no 'end_header' line".into()));
        };
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["end_header"] => break n + 1,
            ["format", "ascii", _] => ascii = true,
            ["format", other, _] => {
                return Err(error(n, format!("format {other}: only ascii is read")));
            }
            ["element", "vertex", count] => {
                declared = Some(
                    count
                        .parse::<usize>()
                        .map_err(|_| error(n, format!("'{count}' is not a vertex count")))?,
                );
            }
            ["element", other, ..] => {
                return Err(error(
                    n,
                    format!("element {other}: only a vertex element is read"),
                ));
            }
            ["property", .., name] if declared.is_some() => properties.push((*name).to_string()),
            _ => {}
        }
    };
    if !ascii {
        return Err(error(0, "the header has no 'format ascii 1.0' line".into()));
    }
    let Some(declared) = declared else {
        return Err(error(0, "the header has no 'element vertex N' line".into()));
    };
    let mut vertices = Vec::with_capacity(declared);
    for (n, line) in lines {
        let row = line
            .split_whitespace()
            .map(|v| {
                v.parse::<f64>()
                    .map_err(|_| error(n, format!("'{v}' is not a number")))
            })
            .collect::<Result<Vec<f64>, Error>>()?;
        if row.len() != properties.len() {
            return Err(error(
                n,
                format!("{} values for {} properties", row.len(), properties.len()),
            ));
        }
        vertices.push(row);
    }
    if vertices.len() != declared {
        return Err(error(
            body_start + vertices.len(),
            format!(
                "{} vertices, the header declares {declared}",
                vertices.len()
            ),
        ));
    }
    Ok(AsciiCloud {
        properties,
        vertices,
    })
}

#[cfg(test)]
mod read_back {
    use super::*;

    #[test]
    fn bad_clouds_are_errors_that_name_the_line() {
        let header = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nend_header\n";
        let read =
            |text: &str| read_ascii_cloud(text, Path::new("c.ply")).map_err(|e| e.to_string());
        assert_eq!(read(&format!("{header}1\n2\n")).unwrap().vertices.len(), 2);
        for (text, says) in [
            ("", "c.ply:1: not a PLY file"),
            (
                "ply\nformat ascii 1.0\nelement vertex 1\n",
                "no 'end_header'",
            ),
            (
                "ply\nformat binary_little_endian 1.0\nend_header\n",
                "c.ply:2: format binary",
            ),
            (
                "ply\nformat ascii 1.0\nend_header\n",
                "no 'element vertex N'",
            ),
            (
                "ply\nformat ascii 1.0\nelement vertex two\n",
                "c.ply:3: 'two' is not a vertex count",
            ),
            (
                &format!("{header}1\n"),
                "c.ply:7: 1 vertices, the header declares 2",
            ),
            (
                &format!("{header}1\n2\n3\n"),
                "3 vertices, the header declares 2",
            ),
            (
                &format!("{header}1\nNaNx\n"),
                "c.ply:7: 'NaNx' is not a number",
            ),
            (
                &format!("{header}1\n2 3\n"),
                "c.ply:7: 2 values for 1 properties",
            ),
        ] {
            let err = read(text).unwrap_err();
            assert!(err.contains(says), "{text:?}: {err}");
        }
    }
}
