//! The certification report of jig-calibrated heads: one self-contained HTML page (inline SVG
//! drawn with plotters) for one or more heads — calibration curve with the data, residuals
//! against distance with the tolerance band and the prediction band, a normal Q-Q plot of the
//! residuals, the regression table, the model comparison and the verdict. This module only
//! builds strings; the tool writes the file.

use std::fmt::Write as _;

use plotters::prelude::*;

use crate::JigError;
use crate::certify::Certification;
use crate::model::{CandidateSummary, JigModel};

/// What the report shows for one head.
#[derive(Debug, Clone)]
pub struct HeadReport {
    /// The model.
    pub model: JigModel,
    /// The candidates compared on the same data (may be empty).
    pub comparison: Vec<CandidateSummary>,
    /// The verdict, when a tolerance was given.
    pub certification: Option<Certification>,
    /// Warnings about the data.
    pub warnings: Vec<String>,
}

const PLOT_SIZE: (u32, u32) = (620, 380);

fn report_error(e: impl std::fmt::Display) -> JigError {
    JigError::Report(e.to_string())
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn padded(lo: f64, hi: f64, frac: f64) -> (f64, f64) {
    let span = (hi - lo).abs().max(1e-12);
    (lo - frac * span, hi + frac * span)
}

/// Model curve and prediction band over the valid range and 10 % beyond each end:
/// `(pixel, distance, half-width)`.
fn curve(model: &JigModel, t: f64) -> Result<Vec<(f64, f64, f64)>, JigError> {
    let r = model.valid_range;
    let (lo, hi) = padded(r.pixel_min, r.pixel_max, 0.1);
    (0..=200)
        .map(|i| {
            let p = lo + (hi - lo) * f64::from(i) / 200.0;
            let e = model.distance_at(p)?;
            Ok((p, e.distance, t * e.u))
        })
        .collect()
}

fn calibration_svg(model: &JigModel, t: f64) -> Result<String, JigError> {
    let pts = curve(model, t)?;
    let unit = model.unit;
    let (xlo, xhi) = (pts[0].0, pts[pts.len() - 1].0);
    let (ylo, yhi) = pts
        .iter()
        .map(|p| p.1)
        .chain(model.calibration.iter().map(|c| c.distance))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    let (ylo, yhi) = padded(ylo, yhi, 0.05);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, PLOT_SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(report_error)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!(
                    "{}: calibration curve ({})",
                    model.head,
                    model.model.label()
                ),
                ("sans-serif", 16),
            )
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(xlo..xhi, ylo..yhi)
            .map_err(report_error)?;
        chart
            .configure_mesh()
            .x_desc("peak pixel")
            .y_desc(format!("distance ({unit})"))
            .draw()
            .map_err(report_error)?;
        let r = model.valid_range;
        for (range, color) in [
            (
                pts.iter().filter(|p| p.0 < r.pixel_min).collect::<Vec<_>>(),
                RGBColor(200, 120, 0),
            ),
            (
                pts.iter()
                    .filter(|p| p.0 >= r.pixel_min && p.0 <= r.pixel_max)
                    .collect(),
                BLUE,
            ),
            (
                pts.iter().filter(|p| p.0 > r.pixel_max).collect(),
                RGBColor(200, 120, 0),
            ),
        ] {
            chart
                .draw_series(LineSeries::new(
                    range.iter().map(|p| (p.0, p.1)),
                    color.stroke_width(2),
                ))
                .map_err(report_error)?;
        }
        chart
            .draw_series(
                model
                    .calibration
                    .iter()
                    .map(|c| Circle::new((c.pixel, c.distance), 3, BLACK.filled())),
            )
            .map_err(report_error)?;
        root.present().map_err(report_error)?;
    }
    Ok(svg)
}

fn residual_svg(model: &JigModel, t: f64, tolerance: Option<f64>) -> Result<String, JigError> {
    let pts = curve(model, t)?;
    let unit = model.unit;
    let r = model.valid_range;
    let inside: Vec<&(f64, f64, f64)> = pts
        .iter()
        .filter(|p| p.0 >= r.pixel_min && p.0 <= r.pixel_max)
        .collect();
    let (xlo, xhi) = padded(r.distance_min, r.distance_max, 0.03);
    let ymax = model
        .calibration
        .iter()
        .map(|c| c.residual.abs())
        .chain(inside.iter().map(|p| p.2))
        .chain(tolerance)
        .fold(0.0, f64::max)
        .max(1e-9)
        * 1.15;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, PLOT_SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(report_error)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("{}: residuals, prediction band, tolerance", model.head),
                ("sans-serif", 16),
            )
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(xlo..xhi, -ymax..ymax)
            .map_err(report_error)?;
        chart
            .configure_mesh()
            .x_desc(format!("distance ({unit})"))
            .y_desc(format!("residual ({unit})"))
            .draw()
            .map_err(report_error)?;
        if let Some(tol) = tolerance {
            for sign in [-1.0, 1.0] {
                chart
                    .draw_series(LineSeries::new(
                        [(xlo, sign * tol), (xhi, sign * tol)],
                        RED.stroke_width(2),
                    ))
                    .map_err(report_error)?;
            }
        }
        for sign in [-1.0, 1.0] {
            chart
                .draw_series(LineSeries::new(
                    inside.iter().map(|p| (p.1, sign * p.2)),
                    BLUE.stroke_width(1),
                ))
                .map_err(report_error)?;
        }
        chart
            .draw_series(LineSeries::new(
                [(xlo, 0.0), (xhi, 0.0)],
                BLACK.stroke_width(1),
            ))
            .map_err(report_error)?;
        chart
            .draw_series(
                model
                    .calibration
                    .iter()
                    .map(|c| Circle::new((c.distance, c.residual), 3, BLACK.filled())),
            )
            .map_err(report_error)?;
        root.present().map_err(report_error)?;
    }
    Ok(svg)
}

fn qq_svg(model: &JigModel) -> Result<String, JigError> {
    let s = model.statistics.residual_sd.max(1e-300);
    let mut z: Vec<f64> = model.calibration.iter().map(|c| c.residual / s).collect();
    z.sort_by(f64::total_cmp);
    let n = z.len() as f64;
    // Blom's plotting positions (i - 3/8) / (n + 1/4).
    let q: Vec<f64> = (0..z.len())
        .map(|i| laserprof_stats::dist::normal_quantile((i as f64 + 1.0 - 0.375) / (n + 0.25)))
        .collect::<Result<_, _>>()?;
    let lim = z.iter().chain(&q).fold(1.0_f64, |m, v| m.max(v.abs())) * 1.1;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, PLOT_SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(report_error)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("{}: normal Q-Q plot of standardised residuals", model.head),
                ("sans-serif", 16),
            )
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(-lim..lim, -lim..lim)
            .map_err(report_error)?;
        chart
            .configure_mesh()
            .x_desc("normal quantile")
            .y_desc("residual / SER")
            .draw()
            .map_err(report_error)?;
        chart
            .draw_series(LineSeries::new(
                [(-lim, -lim), (lim, lim)],
                RED.stroke_width(1),
            ))
            .map_err(report_error)?;
        chart
            .draw_series(
                q.iter()
                    .zip(&z)
                    .map(|(a, b)| Circle::new((*a, *b), 3, BLACK.filled())),
            )
            .map_err(report_error)?;
        root.present().map_err(report_error)?;
    }
    Ok(svg)
}

/// The whole report as one HTML document.
///
/// # Errors
/// [`JigError::Report`] when a plot cannot be drawn; [`JigError::Pixel`] when a model cannot be
/// evaluated over its range.
pub fn html_report(heads: &[HeadReport]) -> Result<String, JigError> {
    let mut h = String::from(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>laserprof-jig calibration report</title>\
         <style>body{font-family:sans-serif;max-width:1300px;margin:1em auto;padding:0 1em}\
         table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #bbb;padding:2px 8px;text-align:right}\
         th{background:#eee}.pass{color:#060;font-weight:bold}.fail{color:#a00;font-weight:bold}\
         .plots{display:flex;flex-wrap:wrap;gap:8px}.warn{color:#850}</style></head><body>\n\
         <h1>laserprof-jig calibration report</h1>\n",
    );
    for head in heads {
        let m = &head.model;
        let u = m.unit;
        let t = match &head.certification {
            Some(c) => c.t_critical,
            None => laserprof_stats::dist::t_quantile(0.975, m.statistics.dof.max(1) as f64)?,
        };
        let _ = write!(
            h,
            "<h2>Head {}: {}</h2>\n<p>",
            escape(&m.head),
            escape(&m.model.label())
        );
        match &head.certification {
            Some(c) => {
                let _ = write!(
                    h,
                    "Verdict: <span class=\"{}\">{}</span> at tolerance {} {u}, confidence {}.",
                    if c.pass { "pass" } else { "fail" },
                    if c.pass { "PASS" } else { "FAIL" },
                    c.tolerance,
                    c.confidence
                );
                for r in &c.reasons {
                    let _ = write!(h, "<br>Reason: {}", escape(r));
                }
            }
            None => h.push_str("No tolerance given: no verdict."),
        }
        let s = &m.statistics;
        let _ = write!(
            h,
            "</p>\n<p>{} points, row {}, valid pixel range {:.3}–{:.3}, distance {:.4}–{:.4} {u}. \
             Standard error of regression {:.6} {u}; the seed's average error sqrt(SS<sub>res</sub>)/n {:.6} {u}; \
             RMS residual {:.6} {u}; max |residual| {:.6} {u}; leave-one-out RMSE {:.6} {u} (max {:.6}); \
             R<sup>2</sup> {:.8}; AIC {:.2}; BIC {:.2}. Created {} by {}.</p>\n",
            s.n,
            m.row.map_or("?".to_string(), |r| r.to_string()),
            m.valid_range.pixel_min,
            m.valid_range.pixel_max,
            m.valid_range.distance_min,
            m.valid_range.distance_max,
            s.residual_sd,
            s.seed_average_error,
            s.rms,
            s.max_abs_residual,
            s.loo_rmse,
            s.max_abs_loo,
            s.r_squared,
            s.aic,
            s.bic,
            escape(&m.created),
            escape(&m.tool_version)
        );
        if let Some(c) = &head.certification {
            let _ = writeln!(
                h,
                "<table><tr><th>figure</th><th>worst value ({u})</th><th>where</th></tr>\
                 <tr><td>prediction-interval half-width (t = {:.4})</td><td>{:.6}</td><td>pixel {:.2}, distance {:.4}</td></tr>\
                 <tr><td>|residual|</td><td>{:.6}</td><td>{} pixel {:.2}, distance {:.4}</td></tr>\
                 <tr><td>|leave-one-out error|</td><td>{:.6}</td><td>{} pixel {:.2}, distance {:.4}</td></tr></table>",
                c.t_critical,
                c.max_prediction_half_width.value,
                c.max_prediction_half_width.pixel,
                c.max_prediction_half_width.distance,
                c.max_abs_residual.value,
                escape(c.max_abs_residual.image.as_deref().unwrap_or("")),
                c.max_abs_residual.pixel,
                c.max_abs_residual.distance,
                c.max_abs_loo.value,
                escape(c.max_abs_loo.image.as_deref().unwrap_or("")),
                c.max_abs_loo.pixel,
                c.max_abs_loo.distance,
            );
        }
        h.push_str("<div class=\"plots\">");
        h.push_str(&calibration_svg(m, t)?);
        h.push_str(&residual_svg(
            m,
            t,
            head.certification.as_ref().map(|c| c.tolerance),
        )?);
        h.push_str(&qq_svg(m)?);
        h.push_str("</div>\n<h3>Regression table</h3>\n<table><tr><th>parameter</th><th>estimate</th><th>std. error</th><th>t</th><th>p</th></tr>");
        for r in &m.regression_table {
            let _ = write!(
                h,
                "<tr><td>{}</td><td>{:.6e}</td><td>{:.3e}</td><td>{:.3}</td><td>{:.3e}</td></tr>",
                escape(&r.name),
                r.estimate,
                r.std_error,
                r.t_value,
                r.p_value
            );
        }
        h.push_str("</table>\n");
        if !head.comparison.is_empty() {
            h.push_str("<h3>Model comparison (same points)</h3>\n<table><tr><th>model</th><th>k</th><th>SER</th><th>LOO RMSE</th><th>max |LOO|</th><th>AIC</th><th>BIC</th></tr>");
            for c in &head.comparison {
                match &c.error {
                    Some(e) => {
                        let _ = write!(
                            h,
                            "<tr><td>{}</td><td colspan=\"6\">not fitted: {}</td></tr>",
                            escape(&c.model),
                            escape(e)
                        );
                    }
                    None => {
                        let _ = write!(
                            h,
                            "<tr><td>{}</td><td>{}</td><td>{:.6}</td><td>{:.6}</td><td>{:.6}</td><td>{:.2}</td><td>{:.2}</td></tr>",
                            escape(&c.model),
                            c.n_params,
                            c.residual_sd,
                            c.loo_rmse,
                            c.max_abs_loo,
                            c.aic,
                            c.bic
                        );
                    }
                }
            }
            h.push_str("</table>\n");
        }
        if let Some(sel) = &m.selection {
            let _ = writeln!(h, "<p>auto: {}</p>", escape(&sel.reason));
        }
        h.push_str("<h3>Calibration points</h3>\n<table><tr><th>image</th><th>pixel</th><th>distance</th><th>residual</th><th>LOO error</th></tr>");
        for c in &m.calibration {
            let _ = write!(
                h,
                "<tr><td>{}</td><td>{:.4}</td><td>{:.5}</td><td>{:.6}</td><td>{:.6}</td></tr>",
                escape(c.image.as_deref().unwrap_or("")),
                c.pixel,
                c.distance,
                c.residual,
                c.loo_error
            );
        }
        h.push_str("</table>\n");
        for w in &head.warnings {
            let _ = writeln!(h, "<p class=\"warn\">warning: {}</p>", escape(w));
        }
    }
    h.push_str("</body></html>\n");
    Ok(h)
}
