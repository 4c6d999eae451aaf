//! `laserprof-pipe predict`: chapter-3 predictions: erroneous ovality, distance error, bump pitch, liner over-design.

use std::path::PathBuf;
use std::process::ExitCode;

use laserprof_cli::Length;
use laserprof_pipe::liner::{
    over_design_pct, over_designed_thickness, over_designed_thickness_seed_eq_3_32,
};
use laserprof_pipe::misalignment::{
    bump_pitch, distance_error, erroneous_ovality_pct, major_axis_ratio,
};
use serde::Serialize;

/// Chapter-3 predictions: erroneous ovality, distance error, bump pitch, liner over-design.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  laserprof-pipe predict --theta-h-deg 20 --format json\n  \
laserprof-pipe predict --bump 1in --length 32.358in\n\n\
Erroneous ovality q_e (Eq. 3.18/3.25) of a round pipe seen by a misaligned profiler, the \
maximum distance error e (Eq. 3.23) at --radius, the pitch a bump gives (Eq. 3.24), and the \
CIPP liner thickness a design from q_e gives (ASTM F1216; Eq. 3.31 corrected, beside \
the dissertation's Eq. 3.32 as printed). Lengths are reported in inches."
)]
pub struct Args {
    /// Meander (yaw) angle, degrees.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true, value_parser = laserprof_cli::args::f64_in(-90.0..=90.0))]
    pub theta_h_deg: f64,
    /// Pitch relative to the pipe, degrees (not with --bump).
    #[arg(long, allow_hyphen_values = true, conflicts_with = "bump", value_parser = laserprof_cli::args::f64_in(-90.0..=90.0))]
    pub theta_v_deg: Option<f64>,
    /// Bump height h under one end of the robot (needs --length).
    #[arg(long, requires = "length")]
    pub bump: Option<Length>,
    /// Robot length l between the wheels (for --bump).
    #[arg(long, requires = "bump")]
    pub length: Option<Length>,
    /// Pipe radius r for the distance error.
    #[arg(long, default_value = "6in")]
    pub radius: Length,
    /// Host pipe (= liner) outside diameter OD.
    #[arg(long, default_value = "12in")]
    pub od: Length,
    /// Liner thickness t1 right for the round pipe.
    #[arg(long, default_value = "0.25in")]
    pub t1: Length,
    /// Output format.
    #[arg(long, default_value = "text", value_parser = ["text", "json"])]
    pub format: String,
    /// Write to this file instead of stdout.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

#[derive(Serialize)]
struct Report {
    theta_h_deg: f64,
    theta_v_deg: f64,
    major_axis_ratio: f64,
    erroneous_ovality_pct: f64,
    distance_error: f64,
    liner_thickness: f64,
    liner_over_design_pct: f64,
    liner_thickness_seed_eq_3_32: f64,
    liner_over_design_seed_eq_3_32_pct: f64,
    length_unit: &'static str,
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let theta_h = args.theta_h_deg.to_radians();
    let theta_v = match (args.theta_v_deg, args.bump, args.length) {
        (Some(v), _, _) => v.to_radians(),
        (None, Some(h), Some(l)) => bump_pitch(h.to_inches(), l.to_inches())?,
        _ => 0.0,
    };
    for (what, a) in [("--theta-h-deg", theta_h), ("pitch", theta_v)] {
        anyhow::ensure!(
            a.is_finite() && a.abs() < std::f64::consts::FRAC_PI_2,
            "{what} = {} deg: expected a finite angle strictly between -90 and 90 deg",
            a.to_degrees()
        );
    }
    let q = erroneous_ovality_pct(theta_h, theta_v);
    let (od, t1) = (args.od.to_inches(), args.t1.to_inches());
    let t2 = over_designed_thickness(od, t1, q)?;
    let t2_printed = over_designed_thickness_seed_eq_3_32(od, t1, q)?;
    let r = Report {
        theta_h_deg: args.theta_h_deg,
        theta_v_deg: theta_v.to_degrees(),
        major_axis_ratio: major_axis_ratio(theta_h, theta_v),
        erroneous_ovality_pct: q,
        distance_error: distance_error(args.radius.to_inches(), theta_h, theta_v),
        liner_thickness: t2,
        liner_over_design_pct: over_design_pct(t1, t2),
        liner_thickness_seed_eq_3_32: t2_printed,
        liner_over_design_seed_eq_3_32_pct: over_design_pct(t1, t2_printed),
        length_unit: "in",
    };
    let text = if args.format == "json" {
        serde_json::to_string_pretty(&r)? + "\n"
    } else {
        format!(
            "theta_h {:.6} deg, theta_v {:.6} deg\n\
             erroneous ovality   {:.6} %\n\
             distance error      {:.6} in (r = {} in)\n\
             liner thickness     {:.6} in for t1 = {} in, OD = {} in (+{:.3} %)\n\
             seed Eq. 3.32 as printed: {:.6} in ({:.3} %), see the erratum\n",
            r.theta_h_deg,
            r.theta_v_deg,
            r.erroneous_ovality_pct,
            r.distance_error,
            args.radius.to_inches(),
            r.liner_thickness,
            t1,
            od,
            r.liner_over_design_pct,
            r.liner_thickness_seed_eq_3_32,
            r.liner_over_design_seed_eq_3_32_pct
        )
    };
    crate::ring::write_output(args.output.as_deref(), &text)?;
    Ok(ExitCode::SUCCESS)
}
