//! Outputs of a processed scan, produced in memory (bytes or strings) for the caller to write
//! (the tool writes them atomically): PLY point clouds, the ring table CSV, the unrolled radius
//! map (OpenEXR float and a colour PNG), SVG plots and a self-contained HTML report.
//!
//! Colours show a radius's deviation from a nominal radius on a diverging scale: blue inside
//! (smaller), white on nominal, red outside (larger), saturating at +/- `range`.

pub mod map;
pub mod plot;
pub mod ply;
pub mod report;
pub mod table;

use crate::scan::SeriesResult;

/// Which coordinates of a scan's points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Frame {
    /// As measured: the robot frame shifted by the stop's distance; radius from the head.
    Uncorrected,
    /// After the pose correction: the pipe frame shifted by the stop's distance; radius from
    /// the pipe axis.
    Corrected,
}

impl Frame {
    /// A word for file names and captions.
    pub fn word(self) -> &'static str {
        match self {
            Self::Uncorrected => "uncorrected",
            Self::Corrected => "corrected",
        }
    }
}

/// The colour of a deviation `dev` from nominal on the diverging scale saturating at `range`.
pub fn deviation_colour(dev: f64, range: f64) -> [u8; 3] {
    if !dev.is_finite() {
        return [128, 128, 128];
    }
    let t = if range > 0.0 {
        (dev / range).clamp(-1.0, 1.0)
    } else {
        0.0
    };
    let fade = |t: f64| (255.0 * (1.0 - t.abs())).round() as u8;
    if t >= 0.0 {
        [255, fade(t), fade(t)]
    } else {
        [fade(t), fade(t), 255]
    }
}

/// Nominal radius and colour range for a series: the median corrected radius (the
/// uncorrected one when no stop has a pose) and the 99th percentile of the absolute
/// deviations from it (see [`colour_scale_of`]).
pub fn colour_scale(series: &SeriesResult, frame: Frame) -> (f64, f64) {
    colour_scale_of(
        series
            .stops
            .iter()
            .flat_map(|s| s.rings.iter())
            .flat_map(|r| r.points.iter())
            .filter_map(|p| match frame {
                Frame::Uncorrected => p.radius,
                Frame::Corrected => p.corrected_radius(),
            }),
    )
}

/// Nominal radius and colour range of any scan's radii: their median and the 99th percentile
/// of the absolute deviations from it (at least 1e-4 so that a perfect pipe still draws);
/// NaN radii are left out, and no radius at all gives a NaN nominal.
pub fn colour_scale_of(radii: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let mut radii: Vec<f64> = radii.into_iter().filter(|r| !r.is_nan()).collect();
    if radii.is_empty() {
        return (f64::NAN, 1e-4);
    }
    radii.sort_by(f64::total_cmp);
    let nominal = radii[radii.len() / 2];
    let mut dev: Vec<f64> = radii.iter().map(|r| (r - nominal).abs()).collect();
    dev.sort_by(f64::total_cmp);
    let p99 = dev[((dev.len() - 1) as f64 * 0.99).round() as usize];
    (nominal, p99.max(1e-4))
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::pose::Attitude;
    use crate::readings::HeadReadings;
    use crate::repair::{Defect, Reading};
    use crate::ring::Source;
    use crate::scan::{ScanConfig, process_series};
    use crate::scan_layout::StopInfo;
    use crate::stepper::{StepMode, StepperConfig};

    /// Four stops of a round 6 in pipe seen by heads 1 in and 1.5 in above its axis (a slightly
    /// pitched robot, rings treated as circles), 36 angular stops, a hole on one ring and one
    /// ring of zeros.
    pub(crate) fn small_series() -> SeriesResult {
        let n = 36u32;
        let config = ScanConfig {
            stepper: StepperConfig {
                full_steps_per_rev: n,
                mode: StepMode::Full,
                stops_per_rev: n,
            },
            ..ScanConfig::seed_laser(32.358)
        };
        let ring = |dy: f64| -> Vec<Reading> {
            (0..n)
                .map(|k| {
                    let t = config.angle_of(k).unwrap();
                    let b = -t.sin() * dy;
                    Ok(b + (b * b - (dy * dy - 36.0)).sqrt() + 0.01 * (3.0 * t).cos())
                })
                .collect()
        };
        let mut readings = HeadReadings {
            source: Source::Laser,
            front: vec![ring(1.5); 4],
            rear: vec![ring(1.0); 4],
        };
        readings.front[1][5] = Err(Defect::Missing);
        readings.rear[3] = vec![Err(Defect::Zero); n as usize];
        let stops: Vec<StopInfo> = (0..4)
            .map(|i| StopInfo {
                stop: i + 1,
                increment_in: 0.5,
                distance_in: 0.5 * f64::from(i + 1),
                roll_deg: 0.0,
                pitch_deg: 0.0,
                u_roll_deg: None,
                u_pitch_deg: None,
            })
            .collect();
        process_series(&stops, &[Attitude::default(); 4], &readings, &config).unwrap()
    }

    #[test]
    fn ply_header_counts_its_vertices() {
        let series = small_series();
        for frame in [Frame::Uncorrected, Frame::Corrected] {
            let (nominal, range) = colour_scale(&series, frame);
            let text = ply::point_cloud_ply(&series, frame, nominal, range);
            // The reader checks the declared count and each row's length.
            let cloud = ply::read_ascii_cloud(&text, std::path::Path::new("cloud.ply")).unwrap();
            let declared = cloud.vertices.len();
            assert_eq!(cloud.properties.len(), 11);
            // Stop 4's rear ring is all zeros: uncorrected drops its 36 points; corrected also
            // the front ring of that stop (no pose).
            let expected = if frame == Frame::Uncorrected {
                4 * 72 - 36
            } else {
                3 * 72
            };
            assert_eq!(declared, expected, "{frame:?}");
            assert!(text.contains(&format!("comment omitted {} points", 4 * 72 - expected)));
        }
    }

    #[test]
    fn ring_table_round_trips_and_says_why_a_ring_failed() {
        let series = small_series();
        let text = table::ring_table_csv(&[&series]).unwrap();
        let rows = table::read_ring_table(&text, Path::new("rings.csv")).unwrap();
        assert_eq!(rows, table::ring_rows(&series));
        assert_eq!(rows.len(), 8);
        assert_eq!(rows[2].repaired, 1);
        assert!(rows[0].ovality_pct.unwrap() > 0.1);
        assert!(rows[7].status.contains("rejected"), "{}", rows[7].status);
        assert!(rows[6].ovality_pct.is_none() && rows[6].ovality_uncorrected_pct.is_some());
        assert!(
            text.lines()
                .next()
                .unwrap()
                .starts_with("source,stop,head,distance_in,theta_h_deg")
        );
    }

    #[test]
    fn radius_maps_decode_with_their_dimensions() {
        use exr::prelude::*;
        let series = small_series();
        let map = map::RadiusMap::of(&series, Frame::Corrected);
        assert_eq!((map.width, map.height), (36, 4));
        let bytes = map.to_exr().unwrap();
        let image = read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .first_valid_layer()
            .all_attributes()
            .from_buffered(std::io::Cursor::new(bytes))
            .unwrap();
        let layer = &image.layer_data;
        assert_eq!((layer.size.width(), layer.size.height()), (36, 4));
        let names: Vec<String> = layer
            .channel_data
            .list
            .iter()
            .map(|c| c.name.to_string())
            .collect();
        assert_eq!(names, ["front", "rear"]);
        let front = &layer.channel_data.list[0].sample_data;
        assert!(
            (front.value_by_flat_index(0).to_f32() - map.channel("front").unwrap()[0]).abs() < 1e-6
        );
        let rear = &layer.channel_data.list[1].sample_data;
        assert!(rear.value_by_flat_index(3 * 36).to_f32().is_nan());
        let (nominal, range) = colour_scale(&series, Frame::Corrected);
        let png = map.to_png(nominal, range, 3).unwrap();
        let decoded = image::load_from_memory(&png).unwrap();
        assert_eq!(
            (decoded.width(), decoded.height()),
            ((2 * 36 + 2) * 3, 4 * 3)
        );
    }

    #[test]
    fn plots_and_report_are_documents() {
        let series = small_series();
        let svg = plot::ovality_along_pipe_svg(&series).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("front corrected"));
        let bumps = [
            plot::BumpPoint {
                bump_in: 0.0,
                measured_pct: 0.34,
                uncertainty_pct: 0.017,
            },
            plot::BumpPoint {
                bump_in: 1.0,
                measured_pct: 0.36,
                uncertainty_pct: 0.017,
            },
        ];
        let bump_svg = plot::bump_ovality_svg(&bumps, &[(0.0, 0.338), (1.0, 0.362)]).unwrap();
        assert!(bump_svg.contains("predicted"));
        assert!(plot::bump_ovality_svg(&[], &[]).is_err());
        let html = report::render_html(&report::Report {
            title: "Scan <1>".into(),
            summary: vec![("rings".into(), "8".into())],
            figures: vec![
                report::Figure::Svg {
                    caption: "ovality".into(),
                    svg,
                },
                report::Figure::Png {
                    caption: "map".into(),
                    png: vec![1, 2, 3],
                },
            ],
            table: report::ring_table(&table::ring_rows(&series)),
            files: vec![("rings.csv".into(), "ring table".into())],
        });
        assert!(html.contains("<title>Scan &lt;1&gt;</title>"));
        assert!(html.contains("data:image/png;base64,AQID"));
        assert_eq!(html.matches("<tr class=\"bad\">").count(), 2);
    }

    #[test]
    fn colours_diverge_from_white() {
        assert_eq!(deviation_colour(0.0, 1.0), [255, 255, 255]);
        assert_eq!(deviation_colour(2.0, 1.0), [255, 0, 0]);
        assert_eq!(deviation_colour(-1.0, 1.0), [0, 0, 255]);
        assert_eq!(deviation_colour(0.5, 1.0), [255, 128, 128]);
        assert_eq!(deviation_colour(f64::NAN, 1.0), [128, 128, 128]);
    }
}
