//! SVG plots (plotters, SVG backend): ovality along the pipe before and after correction, and
//! measured versus predicted ovality for a set of bump scans with error bars (dissertation Fig.
//! 7.4-7.5).

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::error::Error;
use crate::ring::Head;
use crate::scan::SeriesResult;

fn fail(what: &str, e: impl std::fmt::Display) -> Error {
    Error::Output {
        what: what.into(),
        message: e.to_string(),
    }
}

/// The range of `values` padded by 5 % (or +/- 1 around a single value), for an axis.
fn axis_range(values: impl Iterator<Item = f64>) -> Option<std::ops::Range<f64>> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return None;
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        lo.abs().max(1.0) * 0.05
    };
    Some(lo - pad..hi + pad)
}

/// The 2-D chart both plots draw on: white background, caption, labelled axes.
type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

fn chart_on<'a, 'b>(
    root: &'a DrawingArea<SVGBackend<'b>, Shift>,
    what: &str,
    caption: &str,
    (x, y): (std::ops::Range<f64>, std::ops::Range<f64>),
    x_desc: &str,
) -> Result<Chart<'a, 'b>, Error> {
    root.fill(&WHITE).map_err(|e| fail(what, e))?;
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x, y)
        .map_err(|e| fail(what, e))?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc("ovality (%)")
        .draw()
        .map_err(|e| fail(what, e))?;
    Ok(chart)
}

/// Ovality along the pipe: max-based ASTM ovality of every ring against the stop's distance,
/// uncorrected and corrected, front and rear, with the corrected rings' Kline-McClintock
/// uncertainty as error bars.
///
/// # Errors
/// [`Error::Output`] when no ring has an ovality, or plotting fails.
pub fn ovality_along_pipe_svg(series: &SeriesResult) -> Result<String, Error> {
    const WHAT: &str = "ovality plot";
    // (label, colour, points as (distance, ovality, uncertainty))
    type Line = (String, RGBColor, Vec<(f64, f64, f64)>);
    let mut lines: Vec<Line> = Vec::new();
    for (head, colours) in [
        (Head::Front, [RGBColor(240, 150, 150), RED]),
        (Head::Rear, [RGBColor(150, 150, 240), BLUE]),
    ] {
        for (corrected, colour) in [(false, colours[0]), (true, colours[1])] {
            let pts: Vec<(f64, f64, f64)> = series
                .stops
                .iter()
                .filter_map(|s| {
                    let r = s.ring(head);
                    let g = if corrected {
                        &r.corrected
                    } else {
                        &r.uncorrected
                    };
                    let q = g.as_ref().ok()?.ovality.max_based_pct;
                    let u = if corrected {
                        r.ovality_uncertainty_pct.unwrap_or(0.0)
                    } else {
                        0.0
                    };
                    Some((s.info.distance_in, q, u))
                })
                .collect();
            let label = format!(
                "{} {}",
                head.word(),
                if corrected {
                    "corrected"
                } else {
                    "uncorrected"
                }
            );
            lines.push((label, colour, pts));
        }
    }
    let all = || lines.iter().flat_map(|l| l.2.iter());
    let x = axis_range(all().map(|p| p.0)).ok_or_else(|| fail(WHAT, "no ring has an ovality"))?;
    let y = axis_range(all().flat_map(|p| [p.1 - p.2, p.1 + p.2]))
        .ok_or_else(|| fail(WHAT, "no ring has an ovality"))?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 500)).into_drawing_area();
        let caption = format!(
            "ASTM F1216 ovality along the pipe ({})",
            series.source.word()
        );
        let mut chart = chart_on(
            &root,
            WHAT,
            &caption,
            (x, y),
            "distance along the pipe (in)",
        )?;
        for (label, colour, pts) in &lines {
            let colour = *colour;
            chart
                .draw_series(LineSeries::new(pts.iter().map(|p| (p.0, p.1)), colour))
                .map_err(|e| fail(WHAT, e))?
                .label(label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
            chart
                .draw_series(
                    pts.iter()
                        .filter(|p| p.2 > 0.0)
                        .map(|p| ErrorBar::new_vertical(p.0, p.1 - p.2, p.1, p.1 + p.2, colour, 4)),
                )
                .map_err(|e| fail(WHAT, e))?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| fail(WHAT, e))?;
        root.present().map_err(|e| fail(WHAT, e))?;
    }
    Ok(svg)
}

/// One bump scan: the bump height and the ovality the profiler perceived.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BumpPoint {
    /// Bump height, inches.
    pub bump_in: f64,
    /// Measured (uncorrected) ovality, percent.
    pub measured_pct: f64,
    /// Its uncertainty (Kline-McClintock), percent.
    pub uncertainty_pct: f64,
}

/// Measured versus predicted ovality for a set of bump scans (dissertation Fig. 7.4-7.5): the
/// measured points with error bars, and the predicted curve `predicted` (bump height, ovality %).
///
/// # Errors
/// [`Error::Output`] when there are no points, or plotting fails.
pub fn bump_ovality_svg(points: &[BumpPoint], predicted: &[(f64, f64)]) -> Result<String, Error> {
    const WHAT: &str = "bump ovality plot";
    let x = axis_range(
        points
            .iter()
            .map(|p| p.bump_in)
            .chain(predicted.iter().map(|p| p.0)),
    )
    .ok_or_else(|| fail(WHAT, "no bump scans"))?;
    let y = axis_range(
        points
            .iter()
            .flat_map(|p| {
                [
                    p.measured_pct - p.uncertainty_pct,
                    p.measured_pct + p.uncertainty_pct,
                ]
            })
            .chain(predicted.iter().map(|p| p.1)),
    )
    .ok_or_else(|| fail(WHAT, "no bump scans"))?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (800, 500)).into_drawing_area();
        let mut chart = chart_on(
            &root,
            WHAT,
            "Ovality perceived by a robot on a bump",
            (x, y),
            "bump height (in)",
        )?;
        chart
            .draw_series(LineSeries::new(predicted.iter().copied(), BLACK))
            .map_err(|e| fail(WHAT, e))?
            .label("predicted (Eq. 7.2)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
        chart
            .draw_series(points.iter().map(|p| {
                ErrorBar::new_vertical(
                    p.bump_in,
                    p.measured_pct - p.uncertainty_pct,
                    p.measured_pct,
                    p.measured_pct + p.uncertainty_pct,
                    RED.filled(),
                    8,
                )
            }))
            .map_err(|e| fail(WHAT, e))?
            .label("measured +/- U")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, RED.filled()));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| fail(WHAT, e))?;
        root.present().map_err(|e| fail(WHAT, e))?;
    }
    Ok(svg)
}
