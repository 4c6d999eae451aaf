//! `laserprof-pipe simulate`: simulate rings or a whole scan of a known pipe along a robot path.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use laserprof_cli::{Length, OutputSet};
use laserprof_pipe::{RadialSample, ring_csv};
use laserprof_sim::pipe::{
    OffsetEllipse, PipeShape, RobotPose, ScanSpec, SimNoise, simulate_scan, simulate_stop,
};
use serde::Serialize;

/// Simulate rings or a whole scan of a known pipe along a robot path.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
laserprof-pipe simulate --out sim/   # the seed's chapter-4 example: sim/rear.csv, sim/front.csv, sim/truth.json\n  \
laserprof-pipe simulate --rear 0,1 --front 0.5,1 --points 200 --model raycast --out sim/\n  \
laserprof-pipe simulate --scan spec.json --out sim/   # a whole scan: sim/scan.json\n\n\
Rings mode: a robot in a round pipe, given each head's offset from its ring centroid (z, y, \
in the robot's axes: the seed's z̄,ȳ and w̄,v̄). `--model seed` uses the seed's closed form \
(Eq. 4.12 with Eq. 4.24-4.35); `--model raycast` casts rays to the wall (they agree). Ring files \
are `angle_deg,radius` in inches. Scan mode reads a laserprof_sim::pipe::ScanSpec as JSON (pipe \
shape with ovality, weld and holes; robot path with meander, roll and bumps; noise; encoder) and \
writes the simulation, truth included, as JSON.")]
pub struct Args {
    /// Pipe inside radius (rings mode).
    #[arg(long, default_value = "6in")]
    pub radius: Length,
    /// Distance |PQ| between the heads (rings mode).
    #[arg(long, default_value = "32.358in")]
    pub pq: Length,
    /// Rear head offset from its ring centroid, `z,y` (rings mode).
    #[arg(long, default_value = "0.5,2", value_parser = parse_offset, allow_hyphen_values = true)]
    pub rear: (f64, f64),
    /// Front head offset from its ring centroid, `w,v` (rings mode).
    #[arg(long, default_value = "3,3.5", value_parser = parse_offset, allow_hyphen_values = true)]
    pub front: (f64, f64),
    /// Samples per ring, evenly spaced from 0 deg.
    #[arg(long, default_value_t = 30, value_parser = laserprof_cli::args::usize_in(3..=100_000))]
    pub points: usize,
    /// Ring model: `seed` (closed form) or `raycast`.
    #[arg(long, default_value = "seed", value_parser = ["seed", "raycast"])]
    pub model: String,
    /// Simulate a whole scan from this ScanSpec JSON instead of one pose.
    #[arg(long)]
    pub scan: Option<PathBuf>,
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
}

/// Parses `z,y` with optional units on each (`0.5in,2in`; bare numbers are inches).
fn parse_offset(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("'{s}': expected two lengths `z,y`, like 0.5,2"))?;
    let a: Length = a.parse()?;
    let b: Length = b.parse()?;
    Ok((a.to_inches(), b.to_inches()))
}

#[derive(Serialize)]
struct RingsTruth {
    model: String,
    radius_in: f64,
    pq_in: f64,
    rear_offset: (f64, f64),
    front_offset: (f64, f64),
    points: usize,
    theta_h_deg: f64,
    theta_v_deg: f64,
    phi_deg: f64,
    major_semi_axis_in: f64,
    k_rear: f64,
    h_rear: f64,
    k_front: f64,
    h_front: f64,
}

/// The most samples (stops x angular stops x 2 heads) a simulated scan may ask for: 100
/// dissertation-sized scans (88 x 200 x 2 = 35,200 each); the JSON of that is already about a
/// gigabyte, so anything larger is a typing error, not a scan.
const MAX_SIMULATED_SAMPLES: u64 = 3_520_000;

/// Checks the sizes a scan spec file asks for before anything is allocated: the ring within
/// the limit every raw data file has, the whole scan within [`MAX_SIMULATED_SAMPLES`].
fn check_spec_size(spec: &ScanSpec, path: &Path) -> anyhow::Result<()> {
    let max_per_rev = laserprof_pipe::scan_layout::MAX_STOPS_PER_REV;
    anyhow::ensure!(
        spec.angular_stops <= max_per_rev as usize,
        "{}: angular_stops {}: at most {max_per_rev} stops per revolution are allowed",
        path.display(),
        spec.angular_stops
    );
    let samples = (spec.stops as u64).saturating_mul(2 * spec.angular_stops as u64);
    anyhow::ensure!(
        samples <= MAX_SIMULATED_SAMPLES,
        "{}: {} stops x {} angular stops x 2 heads = {samples} samples: at most \
         {MAX_SIMULATED_SAMPLES} are allowed",
        path.display(),
        spec.stops,
        spec.angular_stops
    );
    Ok(())
}

fn stage(files: &mut OutputSet, path: &Path, text: &str) -> anyhow::Result<()> {
    files
        .stage(path, text.as_bytes())
        .with_context(|| format!("writing {}", path.display()))
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    args.pq
        .warn_unless_plausible("--pq", crate::PLAUSIBLE_PQ_IN);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    if let Some(spec_path) = &args.scan {
        let text = std::fs::read_to_string(spec_path)
            .with_context(|| format!("reading {}", spec_path.display()))?;
        let spec: ScanSpec = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a ScanSpec", spec_path.display()))?;
        check_spec_size(&spec, spec_path)?;
        let scan = simulate_scan(&spec)?;
        laserprof_cli::write_atomic(
            &args.out.join("scan.json"),
            serde_json::to_string(&scan)?.as_bytes(),
        )
        .context("writing scan.json")?;
        return Ok(ExitCode::SUCCESS);
    }
    let (radius, pq) = (args.radius.to_inches(), args.pq.to_inches());
    let model = OffsetEllipse::new(radius, pq, args.rear, args.front)?;
    anyhow::ensure!(
        args.points >= 3,
        "--points {}: a ring needs at least 3",
        args.points
    );
    let (rear, front): (Vec<RadialSample>, Vec<RadialSample>) = if args.model == "seed" {
        let conv = |front: bool| {
            model
                .ring(front, args.points)
                .into_iter()
                .map(|(angle_rad, radius)| RadialSample { angle_rad, radius })
                .collect()
        };
        (conv(false), conv(true))
    } else {
        let pose = RobotPose::from_seed_offsets(pq, args.rear, args.front);
        let stop = simulate_stop(
            &PipeShape::round(radius),
            &pose,
            pq,
            args.points,
            &SimNoise::default(),
        )?;
        let conv = |ring: &[laserprof_sim::pipe::SimSample]| {
            ring.iter()
                .map(|s| RadialSample {
                    angle_rad: s.angle_rad,
                    radius: s.radius.unwrap_or(0.0),
                })
                .collect()
        };
        (conv(&stop.rear), conv(&stop.front))
    };
    // The two rings and their truth are committed together, or none of them.
    let mut files = OutputSet::new();
    stage(&mut files, &args.out.join("rear.csv"), &ring_csv(&rear))?;
    stage(&mut files, &args.out.join("front.csv"), &ring_csv(&front))?;
    let truth = RingsTruth {
        model: args.model.clone(),
        radius_in: radius,
        pq_in: pq,
        rear_offset: args.rear,
        front_offset: args.front,
        points: args.points,
        theta_h_deg: model.theta_h.to_degrees(),
        theta_v_deg: model.theta_v.to_degrees(),
        phi_deg: model.phi.to_degrees(),
        major_semi_axis_in: model.major_semi_axis,
        k_rear: model.k_rear,
        h_rear: model.h_rear,
        k_front: model.k_front,
        h_front: model.h_front,
    };
    stage(
        &mut files,
        &args.out.join("truth.json"),
        &(serde_json::to_string_pretty(&truth)? + "\n"),
    )?;
    files.commit()?;
    Ok(ExitCode::SUCCESS)
}
