//! `laserprof-accel simulate`: readings through a known sensor at known orientations.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use laserprof_sim::accel::{
    AccelSample, AccelSensor, Adc, continuous_log, random_attitudes, random_directions,
    specific_force, static_set,
};
use nalgebra::{Rotation3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const EXAMPLE: &str = "Examples:
  # 30 static poses uniform on the sphere, 1 mg noise, 14-bit ADC, random sensor errors
  laserprof-accel simulate --poses 30 --noise-mg 1 --bits 14 --seed 7 --out poses.csv --truth truth.json
  # The same as one continuous log with 1.5 s moves between 3 s static poses at 100 Hz
  laserprof-accel simulate --poses 30 --log --static-s 3 --move-s 1.5 --rate 100 --out log.csv
  # A level reading and a 30 deg nose-down reading of a sensor mounted 2 deg off in yaw
  laserprof-accel simulate --attitude 0,0 --mount-deg 0,0,2 --samples-per-pose 2000 --out level.csv
  laserprof-accel simulate --attitude 30,0 --mount-deg 0,0,2 --samples-per-pose 2000 --out pitched.csv
  # The six known poses (+x,-x,+y,-y,+z,-z up) for --model six-position
  laserprof-accel simulate --six-position --out six.csv";

/// Which sensor errors to simulate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum SensorArg {
    /// Zero-g 1.65 V, 0.66 V/g on every axis, no misalignment.
    Ideal,
    /// Datasheet-sized random bias (+/-0.1 V), scale (+/-5 %) and misalignment (+/-0.02).
    Random,
}

/// Simulated readings through a known sensor at known orientations.
#[derive(Debug, clap::Args)]
#[command(after_help = EXAMPLE)]
pub struct Args {
    /// Readings CSV to write (pose,t,vx,vy,vz; t,vx,vy,vz for --log).
    #[arg(long)]
    out: PathBuf,
    /// Ground truth JSON to write (sensor, true calibration, poses).
    #[arg(long)]
    truth: Option<PathBuf>,
    /// Number of random poses.
    #[arg(long, default_value_t = 30, value_parser = laserprof_cli::args::usize_in(1..=100_000))]
    poses: usize,
    /// Random attitudes with pitch and roll uniform within +/- this (deg) instead of
    /// directions uniform on the sphere.
    #[arg(long, value_parser = laserprof_cli::args::f64_in(0.0..=180.0), allow_negative_numbers = true)]
    max_tilt_deg: Option<f64>,
    /// A given attitude 'pitch_deg,roll_deg' (repeatable) instead of random poses.
    #[arg(long, allow_hyphen_values = true, conflicts_with_all = ["poses", "max_tilt_deg"])]
    attitude: Vec<String>,
    /// The six known poses +x,-x,+y,-y,+z,-z (that sensor axis up).
    #[arg(long, conflicts_with_all = ["poses", "max_tilt_deg", "attitude"])]
    six_position: bool,
    /// Samples per static pose.
    #[arg(long, default_value_t = 200, value_parser = laserprof_cli::args::usize_in(1..=1_000_000))]
    samples_per_pose: usize,
    /// White noise per axis, mg.
    #[arg(long, default_value_t = 1.0, value_parser = laserprof_cli::args::non_negative, allow_negative_numbers = true)]
    noise_mg: f64,
    /// ADC resolution over +/-10 V (0: no quantisation).
    #[arg(long, default_value_t = 14, value_parser = clap::value_parser!(u32).range(0..=32))]
    bits: u32,
    /// Write whole ADC codes instead of volts.
    #[arg(long)]
    counts: bool,
    /// Sensor errors.
    #[arg(long, value_enum, default_value = "random")]
    sensor: SensorArg,
    /// Mounting 'roll,pitch,yaw' in deg (G_robot = Rz Ry Rx s).
    #[arg(long, allow_hyphen_values = true)]
    mount_deg: Option<String>,
    /// A continuous log with moves between the poses instead of a labelled static set.
    #[arg(long)]
    log: bool,
    /// Continuous log: seconds at each pose.
    #[arg(long, default_value_t = 3.0, value_parser = laserprof_cli::args::positive, requires = "log", allow_negative_numbers = true)]
    static_s: f64,
    /// Continuous log: seconds per move.
    #[arg(long, default_value_t = 1.5, value_parser = laserprof_cli::args::non_negative, requires = "log", allow_negative_numbers = true)]
    move_s: f64,
    /// Sample rate, Hz.
    #[arg(long, default_value_t = 100.0, value_parser = laserprof_cli::args::positive, allow_negative_numbers = true)]
    rate: f64,
    /// Seed (ChaCha8).
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

/// Pose labels, robot-frame specific forces and (when given as attitudes) pitch and roll.
type PoseList = (Vec<String>, Vec<Vector3<f64>>, Vec<Option<(f64, f64)>>);

fn pair(text: &str, what: &str) -> anyhow::Result<Vec<f64>> {
    text.split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<Vec<_>, _>>()
        .with_context(|| format!("--{what} '{text}': expected comma-separated numbers"))
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let mut sensor = match args.sensor {
        SensorArg::Ideal => AccelSensor::ideal(args.noise_mg * 1e-3),
        SensorArg::Random => AccelSensor::random(args.noise_mg * 1e-3, &mut rng),
    };
    sensor.adc = (args.bits > 0).then_some(Adc {
        bits: args.bits,
        ..Adc::usb6009()
    });
    if let Some(m) = &args.mount_deg {
        let a = pair(m, "mount-deg")?;
        let [roll, pitch, yaw] = a.as_slice() else {
            bail!("--mount-deg '{m}': expected roll,pitch,yaw");
        };
        let r =
            Rotation3::from_euler_angles(roll.to_radians(), pitch.to_radians(), yaw.to_radians());
        sensor.mounting = [0, 1, 2].map(|i| [0, 1, 2].map(|j| r.matrix()[(i, j)]));
    }
    sensor.validate()?;
    let mount = sensor.mounting_matrix();
    let (labels, forces, attitudes): PoseList = if args.six_position {
        let axes = [
            Vector3::x(),
            -Vector3::x(),
            Vector3::y(),
            -Vector3::y(),
            Vector3::z(),
            -Vector3::z(),
        ];
        let labels = ["+x", "-x", "+y", "-y", "+z", "-z"]
            .map(String::from)
            .to_vec();
        (
            labels,
            axes.iter().map(|s| mount * s).collect(),
            vec![None; 6],
        )
    } else if !args.attitude.is_empty() {
        let mut atts = Vec::new();
        for a in &args.attitude {
            let v = pair(a, "attitude")?;
            let [p, r] = v.as_slice() else {
                bail!("--attitude '{a}': expected pitch_deg,roll_deg");
            };
            atts.push((p.to_radians(), r.to_radians()));
        }
        let labels = (0..atts.len()).map(|i| format!("p{i}")).collect();
        (
            labels,
            atts.iter().map(|&(p, r)| specific_force(p, r)).collect(),
            atts.into_iter().map(Some).collect(),
        )
    } else if let Some(max) = args.max_tilt_deg {
        if !(max.is_finite() && max > 0.0 && max <= 90.0) {
            bail!("--max-tilt-deg {max} must be in (0, 90]");
        }
        let atts = random_attitudes(args.poses, max.to_radians(), &mut rng);
        let labels = (0..atts.len()).map(|i| format!("p{i}")).collect();
        (
            labels,
            atts.iter().map(|&(p, r)| specific_force(p, r)).collect(),
            atts.into_iter().map(Some).collect(),
        )
    } else {
        let dirs = random_directions(args.poses, &mut rng);
        let labels = (0..dirs.len()).map(|i| format!("p{i}")).collect();
        (labels, dirs, vec![None; args.poses])
    };
    let stream_seed = args
        .seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(1);
    let samples: Vec<AccelSample> = if args.log {
        continuous_log(
            &sensor,
            &forces,
            args.static_s,
            args.move_s,
            args.rate,
            stream_seed,
        )?
    } else {
        static_set(
            &sensor,
            &forces,
            args.samples_per_pose,
            args.rate,
            stream_seed,
        )?
    };
    // The samples and the truth file are committed together, or neither.
    let mut files = laserprof_cli::OutputSet::new();
    let mut out = Vec::new();
    writeln!(
        out,
        "{}",
        if args.log {
            "t,vx,vy,vz"
        } else {
            "pose,t,vx,vy,vz"
        }
    )?;
    for s in &samples {
        if !args.log {
            write!(out, "{},", labels[s.pose])?;
        }
        match (args.counts, sensor.adc) {
            (true, Some(adc)) => writeln!(
                out,
                "{:.6},{},{},{}",
                s.t,
                adc.code(s.v[0]),
                adc.code(s.v[1]),
                adc.code(s.v[2])
            )?,
            (true, None) => bail!("--counts needs an ADC (--bits > 0)"),
            _ => writeln!(out, "{:.6},{:.7},{:.7},{:.7}", s.t, s.v[0], s.v[1], s.v[2])?,
        }
    }
    files
        .stage(&args.out, &out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    if let Some(path) = &args.truth {
        let m = sensor.calibration_matrix();
        let poses: Vec<serde_json::Value> = labels
            .iter()
            .zip(&forces)
            .zip(&attitudes)
            .map(|((l, g), a)| {
                serde_json::json!({
                    "label": l,
                    "g_robot": [g.x, g.y, g.z],
                    "pitch_deg": a.map(|(p, _)| p.to_degrees()),
                    "roll_deg": a.map(|(_, r)| r.to_degrees()),
                })
            })
            .collect();
        let rows = [0, 1, 2].map(|r| [m[(r, 0)], m[(r, 1)], m[(r, 2)]]);
        let scale = sensor.sensitivity_v_per_g.map(|s| 1.0 / s);
        let truth = serde_json::json!({
            "format": "laserprof/accel-sim-truth",
            "version": 1,
            "seed": args.seed,
            "sensor": sensor,
            "calibration_matrix": rows,
            "bias_v": sensor.bias_v,
            "scale_g_per_v": scale,
            "misalignment": sensor.misalignment,
            "poses": poses,
        });
        let text = serde_json::to_string_pretty(&truth)?;
        files
            .stage(path, text.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    files.commit()?;
    eprintln!(
        "{} samples at {} poses -> {}",
        samples.len(),
        forces.len(),
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
