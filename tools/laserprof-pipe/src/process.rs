//! `laserprof-pipe process`: a whole scan, from the robot's raw data file (and its laser
//! images) to pose-corrected rings, ASTM ovality, point clouds, a radius map, plots and an
//! HTML report.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use laserprof_accel::{AlignmentFile, CalibrationFile, TiltPipeline};
use laserprof_cli::{EXIT_OK, EXIT_SOME_FAILED, Length};
use laserprof_jig::JigModel;
use laserprof_peak::cli::PeakArgs;
use laserprof_peak::{RowSpec, RowStatus, detect_batch};
use laserprof_pipe::accel::{parse_stop_readings_csv, stop_attitudes};
use laserprof_pipe::encoder::StepperConfig;
use laserprof_pipe::output::{Frame, colour_scale, map, plot, ply, report, table};
use laserprof_pipe::records::{
    ImageName, Light, RawScan, ScanLayout, Source, StopInfo, parse_raw_scan, write_scan_points,
};
use laserprof_pipe::repair::{Defect, Reading, RepairOptions, RobustOptions};
use laserprof_pipe::scan::{
    HeadReadings, SEED_LASER_UNCERTAINTY_IN, SEED_TACTILE_UNCERTAINTY_IN, ScanConfig, SeriesResult,
    TactileZero, attitude_of, process_series, tactile_readings,
};
use laserprof_pipe::{ChainKind, Head};
use nalgebra::Vector3;
use serde::Serialize;

/// Process a whole scan: raw records and images to corrected rings, ovality and a report.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Example:\n  laserprof-pipe process --raw scan_raw.csv --images scan/ \
    --front front.json --rear rear.json --pq 32.358in --out results/\n  \
    laserprof-pipe process --raw scan_raw.csv --accel accel.json --align align.json \
    --accel-readings accel_readings.csv --pq 32.358in --out results/\n\n\
    Writes to DIR: rings.csv (one row per ring), scan_points.csv (every point, repaired ones \
    flagged), <source>_uncorrected.ply and <source>_corrected.ply, <source>_radius_map.exr \
    and .png, <source>_ovality.svg, summary.json and report.html. Exit status 1 when images \
    are missing or unreadable, points could not be repaired, or a stop has no pose."
)]
pub struct Args {
    /// The robot's raw data file (seed Table 6.1 layout).
    #[arg(long)]
    pub raw: PathBuf,
    /// Directory of the scan's images, named `{stop}{F|R}L{angular stop}.{ext}` (seed 6.2.4).
    #[arg(long, requires_all = ["front", "rear"])]
    pub images: Option<PathBuf>,
    /// Front head model file (laserprof-jig).
    #[arg(long, requires = "images")]
    pub front: Option<PathBuf>,
    /// Rear head model file (laserprof-jig).
    #[arg(long, requires = "images")]
    pub rear: Option<PathBuf>,
    /// Distance |PQ| between the rear and front points of measurement (`32.358in`, `821.9mm`).
    #[arg(long)]
    pub pq: Length,
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Front tactile probe radius at zero rack travel (radius = zero + reading).
    #[arg(long, default_value = "0in")]
    pub tactile_zero_front: Length,
    /// Rear tactile probe radius at zero rack travel.
    #[arg(long, default_value = "0in")]
    pub tactile_zero_rear: Length,
    /// Leave the tactile probe readings out.
    #[arg(long)]
    pub no_tactile: bool,
    /// Angular stops per revolution [default: one more than the largest in the file].
    #[arg(long)]
    pub stops_per_rev: Option<u32>,
    /// Angle of angular stop 0, degrees counter-clockwise from the robot's right.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub angle_offset_deg: f64,
    /// Also flag outliers with the robust median/MAD detector before repair.
    #[arg(long)]
    pub robust: bool,
    /// Threshold of the robust detector, in robust standard deviations.
    #[arg(long, default_value_t = 5.0)]
    pub robust_threshold: f64,
    /// Transform chain: `exact`, or `seed` (Eq. 4.40 and 4.43 as printed).
    #[arg(long, default_value = "exact", value_parser = ["exact", "seed"])]
    pub chain: String,
    /// Accelerometer calibration file (laserprof-accel): the per-stop pitch and roll then come
    /// from `--accel-readings` through its normalisation, calibration and alignment instead of
    /// the raw file's logged angles.
    #[arg(long, requires = "accel_readings")]
    pub accel: Option<PathBuf>,
    /// Mounting alignment file (laserprof-accel) [default: the calibration file's alignment].
    #[arg(long, requires = "accel")]
    pub align: Option<PathBuf>,
    /// Accelerometer readings per stop: CSV with header `stop,vx,vy,vz` (raw channels in the
    /// calibration's unit; the rows of a stop are averaged). Every stop of the raw file needs
    /// at least one row, and every row a stop of the raw file.
    #[arg(long, requires = "accel")]
    pub accel_readings: Option<PathBuf>,
    /// Bump scans to plot measured against predicted ovality (seed Fig. 7.4-7.5): a CSV with
    /// columns `bump_in,measured_pct,uncertainty_pct`; the prediction is Eq. 7.2 with l = |PQ|
    /// and this scan's mean corrected ovality as the pipe's own. `laserprof-pipe bumps` writes
    /// this file from the bump scans' output directories.
    #[arg(long)]
    pub bumps: Option<PathBuf>,
    /// Worker threads for peak extraction (0: one per core).
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Peak detection [default row: the row the head model was calibrated on].
    #[command(flatten)]
    pub peak: PeakArgs,
}

/// What happened to the images of one head.
#[derive(Debug, Default, Serialize)]
struct ImageCounts {
    expected: usize,
    missing: usize,
    unreadable: usize,
    no_peak: usize,
    model_failed: usize,
    extrapolated: usize,
    first_problems: Vec<String>,
}

impl ImageCounts {
    fn note(&mut self, message: String) {
        if self.first_problems.len() < 10 {
            self.first_problems.push(message);
        }
    }
}

#[derive(Debug, Serialize)]
struct SeriesSummary {
    source: &'static str,
    rings: usize,
    stops_without_pose: usize,
    repair: laserprof_pipe::repair::RepairSummary,
    mean_ovality_uncorrected_pct: Option<f64>,
    mean_ovality_pct: Option<f64>,
    mean_ovality_half_width_95_pct: Option<f64>,
}

#[derive(Debug, Serialize)]
struct Summary {
    format: &'static str,
    version: u32,
    raw: String,
    stops: usize,
    stops_per_rev: u32,
    records: usize,
    missing_records: usize,
    pq_in: f64,
    /// `raw file` or `accelerometer`.
    attitude_source: &'static str,
    images: BTreeMap<&'static str, ImageCounts>,
    series: Vec<SeriesSummary>,
    peak_seconds: f64,
    total_seconds: f64,
}

/// Reads the two head models.
fn load_models(args: &Args) -> anyhow::Result<[JigModel; 2]> {
    let load = |p: &Option<PathBuf>, what: &str| -> anyhow::Result<JigModel> {
        let p = p
            .as_ref()
            .with_context(|| format!("--{what} is required with --images"))?;
        JigModel::from_json_file(p).with_context(|| format!("reading the {what} head model"))
    };
    Ok([load(&args.front, "front")?, load(&args.rear, "rear")?])
}

/// Laser radii of every (stop, head, angular stop) from the images through the head models.
fn laser_readings(
    args: &Args,
    dir: &Path,
    scan: &RawScan,
    layout: &ScanLayout,
    counts: &mut BTreeMap<&'static str, ImageCounts>,
) -> anyhow::Result<HeadReadings> {
    let models = load_models(args)?;
    let n_stops = layout.stops.len();
    let per_rev = layout.stops_per_rev as usize;
    let image_type = scan.header.image_type;
    let mut readings = HeadReadings {
        source: Source::Laser,
        front: vec![vec![Err(Defect::Missing); per_rev]; n_stops],
        rear: vec![vec![Err(Defect::Missing); per_rev]; n_stops],
    };
    let total: usize = 2 * n_stops * per_rev;
    let bar = laserprof_cli::progress_bar(total as u64, "peaks", args.quiet);
    for (head, model) in [Head::Front, Head::Rear].into_iter().zip(&models) {
        let c = counts.entry(head.word()).or_default();
        let mut options = args.peak.to_options();
        let user_rows = args.peak.all_rows || args.peak.rows.is_some() || !args.peak.row.is_empty();
        if let (false, Some(row)) = (user_rows, model.row) {
            options.rows = RowSpec::List(vec![row.round().max(0.0) as usize]);
        }
        // (stop index, angular stop, path) of every image the records call for.
        let mut wanted: Vec<(usize, usize, PathBuf)> = Vec::new();
        for (s, info) in layout.stops.iter().enumerate() {
            for k in 0..per_rev {
                c.expected += 1;
                if layout.record(s, head, k).is_none() {
                    continue; // no record: counted as a missing record, not a missing image
                }
                let name = ImageName {
                    stop: info.stop,
                    head,
                    light: Light::Laser,
                    angular_stop: k as u32,
                    image_type,
                };
                let path = dir.join(name.to_string());
                if path.is_file() {
                    wanted.push((s, k, path));
                } else {
                    c.missing += 1;
                    c.note(format!("missing image {}", path.display()));
                    bar.inc(1);
                }
            }
        }
        let paths: Vec<&Path> = wanted.iter().map(|w| w.2.as_path()).collect();
        let to_inches = 1.0 / model.unit.per_inch();
        let target = match head {
            Head::Front => &mut readings.front,
            Head::Rear => &mut readings.rear,
        };
        detect_batch(
            &paths,
            &options,
            args.jobs,
            |i, records| -> anyhow::Result<()> {
                bar.inc(1);
                let (s, k, path) = &wanted[i];
                let reading: Reading = match records.first() {
                    Some(r) if r.status == RowStatus::Ok => match r.peaks.first() {
                        Some(peak) => match model.distance_at(peak.location) {
                            Ok(d) => {
                                if d.extrapolated {
                                    c.extrapolated += 1;
                                }
                                Ok(d.distance * to_inches)
                            }
                            Err(e) => {
                                c.model_failed += 1;
                                c.note(format!("{}: {e}", path.display()));
                                Err(Defect::Missing)
                            }
                        },
                        None => Err(Defect::Missing),
                    },
                    Some(r) if r.status == RowStatus::NoPeak => {
                        c.no_peak += 1;
                        Err(Defect::Missing)
                    }
                    Some(r) => {
                        c.unreadable += 1;
                        c.note(r.message.clone());
                        Err(Defect::Missing)
                    }
                    None => {
                        c.unreadable += 1;
                        c.note(format!("{}: no row was analysed", path.display()));
                        Err(Defect::Missing)
                    }
                };
                target[*s][*k] = reading;
                Ok(())
            },
        )?;
    }
    bar.finish_and_clear();
    Ok(readings)
}

/// The stops with pitch and roll from the calibrated accelerometer (with their standard
/// uncertainties), or as the raw file logged them without `--accel`.
fn stops_with_attitude(args: &Args, stops: &[StopInfo]) -> anyhow::Result<Vec<StopInfo>> {
    let (Some(cal_path), Some(readings_path)) = (&args.accel, &args.accel_readings) else {
        return Ok(stops.to_vec());
    };
    let cal = CalibrationFile::load(cal_path).with_context(|| {
        format!(
            "reading the accelerometer calibration {}",
            cal_path.display()
        )
    })?;
    let alignment = match &args.align {
        Some(p) => Some(
            AlignmentFile::load(p)
                .with_context(|| format!("reading the accelerometer alignment {}", p.display()))?
                .alignment,
        ),
        None => cal.alignment.clone(),
    };
    let pipeline = TiltPipeline {
        normalisation: cal.reading.normalisation,
        noise_sd: Vector3::from(cal.calibration.reading_noise_sd),
        calibration: Some(cal.calibration),
        alignment,
    };
    let name = readings_path.display().to_string();
    let text = std::fs::read_to_string(readings_path)
        .with_context(|| format!("reading the accelerometer readings {name}"))?;
    let readings = parse_stop_readings_csv(&text, &name, cal.reading.unit)?;
    let attitudes = stop_attitudes(&pipeline, stops, &readings, &name)?;
    let failed: Vec<&str> = attitudes
        .iter()
        .filter_map(|a| a.as_ref().err().map(String::as_str))
        .collect();
    if !failed.is_empty() {
        bail!("{name}: {}", failed.join("; "));
    }
    Ok(stops
        .iter()
        .zip(attitudes.iter().flatten())
        .map(|(s, a)| a.apply_to(s))
        .collect())
}

fn summary_of(series: &SeriesResult) -> SeriesSummary {
    let corrected = series.mean_ovality(true);
    SeriesSummary {
        source: series.source.word(),
        rings: 2 * series.stops.len(),
        stops_without_pose: series.stops_without_pose(),
        repair: series.repair,
        mean_ovality_uncorrected_pct: series.mean_ovality(false).map(|m| m.mean_pct),
        mean_ovality_pct: corrected.map(|m| m.mean_pct),
        mean_ovality_half_width_95_pct: corrected.map(|m| m.half_width_95_pct),
    }
}

fn read_bumps(path: &Path) -> anyhow::Result<Vec<plot::BumpPoint>> {
    #[derive(serde::Deserialize)]
    struct Row {
        bump_in: f64,
        measured_pct: f64,
        uncertainty_pct: f64,
    }
    let mut reader = csv::Reader::from_path(path)
        .with_context(|| format!("reading bump scans {}", path.display()))?;
    let mut out = Vec::new();
    for (i, row) in reader.deserialize::<Row>().enumerate() {
        let row = row.with_context(|| format!("{}: line {}", path.display(), i + 2))?;
        if ![row.bump_in, row.measured_pct, row.uncertainty_pct]
            .iter()
            .all(|v| v.is_finite())
        {
            bail!("{}: line {}: a value is not finite", path.display(), i + 2);
        }
        out.push(plot::BumpPoint {
            bump_in: row.bump_in,
            measured_pct: row.measured_pct,
            uncertainty_pct: row.uncertainty_pct,
        });
    }
    Ok(out)
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> anyhow::Result<()> {
    let path = dir.join(name);
    laserprof_cli::write_atomic(&path, bytes).with_context(|| format!("writing {}", path.display()))
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let started = Instant::now();
    let raw_name = args.raw.display().to_string();
    let text = std::fs::read_to_string(&args.raw)
        .with_context(|| format!("reading the raw data file {raw_name}"))?;
    let scan = parse_raw_scan(&text, &raw_name)?;
    let layout = ScanLayout::new(&scan, &raw_name, args.stops_per_rev)?;
    let pq_in = args.pq.to_inches();
    let mut config = ScanConfig::seed_laser(pq_in);
    config.stepper = StepperConfig {
        full_steps_per_rev: layout.stops_per_rev,
        mode: laserprof_pipe::encoder::StepMode::Full,
        stops_per_rev: layout.stops_per_rev,
    };
    config.angle_offset_rad = args.angle_offset_deg.to_radians();
    config.chain = if args.chain == "seed" {
        ChainKind::Seed
    } else {
        ChainKind::Exact
    };
    config.repair = RepairOptions {
        robust: args.robust.then_some(RobustOptions {
            threshold: args.robust_threshold,
            ..RobustOptions::default()
        }),
        ..RepairOptions::default()
    };
    let stops = stops_with_attitude(args, &layout.stops)?;
    let attitudes: Vec<_> = stops.iter().map(attitude_of).collect();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating the output directory {}", args.out.display()))?;

    let mut images = BTreeMap::new();
    let mut all: Vec<SeriesResult> = Vec::new();
    let mut peak_seconds = 0.0;
    if let Some(dir) = &args.images {
        let t = Instant::now();
        let readings = laser_readings(args, dir, &scan, &layout, &mut images)?;
        peak_seconds = t.elapsed().as_secs_f64();
        let laser_config = ScanConfig {
            radius_uncertainty_in: SEED_LASER_UNCERTAINTY_IN,
            ..config.clone()
        };
        all.push(process_series(
            &stops,
            &attitudes,
            &readings,
            &laser_config,
        )?);
    }
    let has_tactile = scan.records.iter().any(|r| r.tactile_in.is_some());
    if has_tactile && !args.no_tactile {
        let zero = TactileZero {
            front_in: args.tactile_zero_front.to_inches(),
            rear_in: args.tactile_zero_rear.to_inches(),
        };
        let readings = tactile_readings(&scan, &layout, &zero);
        let tactile_config = ScanConfig {
            radius_uncertainty_in: SEED_TACTILE_UNCERTAINTY_IN,
            ..config.clone()
        };
        all.push(process_series(
            &stops,
            &attitudes,
            &readings,
            &tactile_config,
        )?);
    }
    if all.is_empty() {
        bail!(
            "{raw_name}: nothing to process: no tactile readings in the file (or --no-tactile) \
             and no --images"
        );
    }

    // Outputs.
    let mut figures = Vec::new();
    let mut files = vec![
        ("rings.csv".to_string(), "ring table".to_string()),
        (
            "scan_points.csv".to_string(),
            "every point, repaired ones flagged".to_string(),
        ),
        (
            "summary.json".to_string(),
            "counts and mean ovality".to_string(),
        ),
    ];
    let refs: Vec<&SeriesResult> = all.iter().collect();
    write(
        &args.out,
        "rings.csv",
        table::ring_table_csv(&refs)?.as_bytes(),
    )?;
    let points: Vec<_> = all.iter().flat_map(SeriesResult::scan_points).collect();
    write(
        &args.out,
        "scan_points.csv",
        write_scan_points(&points)?.as_bytes(),
    )?;
    for series in &all {
        let src = series.source.word();
        for frame in [Frame::Uncorrected, Frame::Corrected] {
            let (nominal, range) = colour_scale(series, frame);
            let name = format!("{src}_{}.ply", frame.word());
            write(
                &args.out,
                &name,
                ply::point_cloud_ply(series, frame, nominal, range).as_bytes(),
            )?;
            files.push((name, format!("{src} point cloud, {}", frame.word())));
        }
        let radius_map = map::RadiusMap::of(series, Frame::Corrected);
        let (nominal, range) = colour_scale(series, Frame::Corrected);
        write(
            &args.out,
            &format!("{src}_radius_map.exr"),
            &radius_map.to_exr()?,
        )?;
        files.push((
            format!("{src}_radius_map.exr"),
            format!("{src} radius map (float, in)"),
        ));
        let png = radius_map.to_png(nominal, range, 3)?;
        write(&args.out, &format!("{src}_radius_map.png"), &png)?;
        figures.push(report::Figure::Png {
            caption: format!(
                "{src}: corrected radius map, front (left) and rear (right); rows are stops, \
                 columns angular stops; blue below, red above {nominal:.4} in by up to \
                 {range:.4} in; grey: no value"
            ),
            png,
        });
        match plot::ovality_along_pipe_svg(series) {
            Ok(svg) => {
                write(&args.out, &format!("{src}_ovality.svg"), svg.as_bytes())?;
                figures.push(report::Figure::Svg {
                    caption: format!("{src}: ovality along the pipe"),
                    svg,
                });
            }
            Err(e) => eprintln!("warning: {e}"),
        }
    }
    if let Some(path) = &args.bumps {
        let bumps = read_bumps(path)?;
        let own = all
            .first()
            .and_then(|s| s.mean_ovality(true))
            .map_or(0.0, |m| m.mean_pct);
        let h_max = bumps.iter().map(|b| b.bump_in).fold(0.0f64, f64::max);
        let predicted: Vec<(f64, f64)> = (0..=50)
            .filter_map(|i| {
                let h = h_max * f64::from(i) / 50.0;
                laserprof_pipe::misalignment::erroneous_ovality_bump_level_pct(h, pq_in)
                    .ok()
                    .map(|q| (h, q + own))
            })
            .collect();
        let svg = plot::bump_ovality_svg(&bumps, &predicted)?;
        write(&args.out, "bump_ovality.svg", svg.as_bytes())?;
        figures.push(report::Figure::Svg {
            caption: format!(
                "measured and predicted ovality of {} bump scans",
                bumps.len()
            ),
            svg,
        });
    }
    let series_summaries: Vec<SeriesSummary> = all.iter().map(summary_of).collect();
    let summary = Summary {
        format: "laserprof/pipe-process-summary",
        version: 1,
        raw: raw_name.clone(),
        stops: stops.len(),
        stops_per_rev: layout.stops_per_rev,
        records: scan.records.len(),
        missing_records: layout.missing_records(),
        pq_in,
        attitude_source: if args.accel.is_some() {
            "accelerometer"
        } else {
            "raw file"
        },
        images,
        series: series_summaries,
        peak_seconds,
        total_seconds: started.elapsed().as_secs_f64(),
    };
    write(
        &args.out,
        "summary.json",
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;

    let mut lines: Vec<(String, String)> = vec![
        ("raw data file".into(), raw_name.clone()),
        (
            "stops".into(),
            format!(
                "{} x {} angular stops",
                summary.stops, summary.stops_per_rev
            ),
        ),
        (
            "records (missing)".into(),
            format!("{} ({})", summary.records, summary.missing_records),
        ),
        ("|PQ|".into(), format!("{pq_in} in")),
        ("pitch and roll from".into(), summary.attitude_source.into()),
    ];
    for (head, c) in &summary.images {
        lines.push((
            format!("{head} images"),
            format!(
                "{} expected, {} missing, {} unreadable, {} without a peak, {} extrapolated",
                c.expected, c.missing, c.unreadable, c.no_peak, c.extrapolated
            ),
        ));
    }
    for s in &summary.series {
        lines.push((
            format!("{} repair", s.source),
            format!(
                "{} flagged ({} missing, {} zero, {} outliers): {} repaired from the ring, {} from \
                 adjacent rings, {} unrepaired; {} rings rejected",
                s.repair.flagged(),
                s.repair.missing,
                s.repair.zero,
                s.repair.outliers,
                s.repair.repaired_ring,
                s.repair.repaired_adjacent,
                s.repair.unrepaired,
                s.repair.rejected_rings
            ),
        ));
        if let (Some(u), Some(m), Some(h)) = (
            s.mean_ovality_uncorrected_pct,
            s.mean_ovality_pct,
            s.mean_ovality_half_width_95_pct,
        ) {
            lines.push((
                format!("{} mean ovality", s.source),
                format!("{m:.4} % +/- {h:.4} % (95 %) corrected; {u:.4} % as measured"),
            ));
        }
        lines.push((
            format!("{} stops without a pose", s.source),
            s.stops_without_pose.to_string(),
        ));
    }
    let html = report::render_html(&report::Report {
        title: format!("laserprof-pipe scan report: {}", scan.header.path),
        summary: lines.clone(),
        figures,
        rings: all.iter().flat_map(table::ring_rows).collect(),
        files,
    });
    write(&args.out, "report.html", html.as_bytes())?;
    for (k, v) in &lines {
        println!("{k}: {v}");
    }
    println!(
        "peak extraction {:.2} s, total {:.2} s; outputs in {}",
        summary.peak_seconds,
        started.elapsed().as_secs_f64(),
        args.out.display()
    );
    let failed = summary
        .images
        .values()
        .any(|c| c.missing + c.unreadable + c.model_failed > 0)
        || summary.missing_records > 0
        || summary
            .series
            .iter()
            .any(|s| s.repair.unrepaired > 0 || s.stops_without_pose > 0);
    for c in summary.images.values() {
        for p in &c.first_problems {
            eprintln!("warning: {p}");
        }
    }
    Ok(ExitCode::from(if failed {
        EXIT_SOME_FAILED
    } else {
        EXIT_OK
    }))
}
