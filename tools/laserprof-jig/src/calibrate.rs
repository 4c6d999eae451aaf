//! `laserprof-jig calibrate`: fit a head model to jig images at known distances, certify it, write the model file.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use laserprof_cli::{Length, OutputSet, progress_bar};
use laserprof_jig::certification_report::{HeadReport, html_report};
use laserprof_jig::jigset::{DistanceTable, default_head_name, list_images, match_images};
use laserprof_jig::{
    CalibrationInput, JigCalibration, ModelSpec, Unit, calibrate, certify, detect_jig_peaks,
};
use laserprof_peak::RowSpec;
use laserprof_peak::cli::PeakArgs;

use crate::common::{jig_unit, parse_unit, utc_now_rfc3339};

/// Fit a head model to jig images at known distances, certify it, write the model file.
///
/// Give one image set per head: `--images` (a folder or a file-name glob) with `--distances`
/// (CSV `image,distance_in` / `image,distance_mm` / `image,distance` + `--unit`) and `--head`;
/// repeat the three for a second head. Peaks come from laserprof-peak with all its options
/// (centre row by default). Images that cannot be read or show no peak, and images and table
/// rows that do not match, are reported and skipped (errors with --strict).
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
laserprof-jig calibrate --images calib-data/jig/front --distances calib-data/jig/front/distances.csv --head front \\\n    \
--images calib-data/jig/rear --distances calib-data/jig/rear/distances.csv --head rear \\\n    \
--model pinhole1d:2 --method gauss-fit --band 2 --threshold 60 --tolerance 0.002in --confidence 0.95 \\\n    \
--out out/ --report out/jig-report.html\n  \
laserprof-jig calibrate --images 'jig/img*.jpg' --base-name img --first 1 --last 27 --start 4.5in --step 0.1in --out front.json\n\n\
Exit status: 0 every head fitted (and PASS when --tolerance is given; skipped images are warnings), \
1 a FAIL, or with --strict an image skipped or without a distance, 2 fatal.")]
pub struct Args {
    /// Images of one head: a folder (its image files) or a glob like 'dir/front_*.jpg' (repeat per head)
    #[arg(long, required = true)]
    pub images: Vec<PathBuf>,
    /// Distances table of one head (repeat per head, in the order of --images)
    #[arg(long)]
    pub distances: Vec<PathBuf>,
    /// Head name (repeat per head) [default: the images folder's name]
    #[arg(long)]
    pub head: Vec<String>,
    /// Unit of distances given without one: in or mm
    #[arg(long, value_parser = parse_unit)]
    pub unit: Option<Unit>,
    /// Seed-style image set instead of --distances: the images' base name (name = base + index)
    #[arg(long, requires_all = ["first", "last", "start", "step"], conflicts_with = "distances")]
    pub base_name: Option<String>,
    /// First image index of a --base-name set
    #[arg(long, value_parser = laserprof_cli::args::usize_in(0..=999_999))]
    pub first: Option<usize>,
    /// Last image index of a --base-name set
    #[arg(long, value_parser = laserprof_cli::args::usize_in(0..=999_999))]
    pub last: Option<usize>,
    /// Distance of the first image of a --base-name set
    #[arg(long)]
    pub start: Option<Length>,
    /// Distance increment per image of a --base-name set
    #[arg(long)]
    pub step: Option<Length>,
    /// Model: poly:N (N 1..9), pinhole1d, pinhole1d:N (N distortion terms, 0..3) or auto
    #[arg(long, default_value = "poly:3")]
    pub model: ModelSpec,
    /// Peak detection
    #[command(flatten)]
    pub peak: PeakArgs,
    /// Certify against this tolerance (e.g. 0.002in or 0.05mm)
    #[arg(long)]
    pub tolerance: Option<Length>,
    /// Confidence of the prediction interval for certification
    #[arg(long, default_value_t = 0.95, value_parser = laserprof_cli::args::open_unit, allow_negative_numbers = true)]
    pub confidence: f64,
    /// Model file (one per head), or one directory for all heads (`DIR/<head>.json`)
    #[arg(long, required = true)]
    pub out: Vec<PathBuf>,
    /// Self-contained HTML report of all heads
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Worker threads for peak detection (0: one per core)
    #[arg(long, default_value_t = 0, value_parser = laserprof_cli::args::jobs, allow_negative_numbers = true)]
    pub jobs: usize,
    /// No progress bar
    #[arg(long, short)]
    pub quiet: bool,
    /// Make every skipped image (unreadable, no peak, no distance row) and every table row
    /// without an image an error: exit 1
    #[arg(long)]
    pub strict: bool,
}

/// One head's image set as given on the command line.
struct HeadSpec {
    name: String,
    images: PathBuf,
    table: DistanceTable,
    table_path: Option<PathBuf>,
}

fn head_specs(args: &Args) -> anyhow::Result<Vec<HeadSpec>> {
    let n = args.images.len();
    if let Some(base) = &args.base_name {
        if n != 1 {
            bail!("--base-name describes one head's images; give one --images with it");
        }
        let (Some(first), Some(last), Some(start), Some(step)) =
            (args.first, args.last, args.start, args.step)
        else {
            bail!("--base-name needs --first, --last, --start and --step");
        };
        if start.unit != step.unit {
            bail!(
                "--start is in {} but --step in {}: mixed units",
                start.unit,
                step.unit
            );
        }
        let unit = jig_unit(start.unit);
        let table = DistanceTable::from_sequence(base, first, last, start.value, step.value, unit)?;
        return Ok(vec![HeadSpec {
            name: head_name(args, 0),
            images: args.images[0].clone(),
            table,
            table_path: None,
        }]);
    }
    if args.distances.len() != n {
        bail!(
            "{} --images but {} --distances: give one distances table per image set (or --base-name ...)",
            n,
            args.distances.len()
        );
    }
    if !args.head.is_empty() && args.head.len() != n {
        bail!(
            "{} --images but {} --head: name every head or none",
            n,
            args.head.len()
        );
    }
    let mut specs = Vec::new();
    for i in 0..n {
        let table = DistanceTable::from_csv(&args.distances[i], args.unit)?;
        specs.push(HeadSpec {
            name: head_name(args, i),
            images: args.images[i].clone(),
            table,
            table_path: Some(args.distances[i].clone()),
        });
    }
    let mut names: Vec<&str> = specs.iter().map(|s| s.name.as_str()).collect();
    names.sort_unstable();
    if names.windows(2).any(|w| w[0] == w[1]) {
        bail!("two heads have the same name; give --head for each");
    }
    Ok(specs)
}

fn head_name(args: &Args, i: usize) -> String {
    args.head
        .get(i)
        .cloned()
        .unwrap_or_else(|| default_head_name(&args.images[i], i))
}

fn out_paths(args: &Args, heads: &[HeadSpec]) -> anyhow::Result<Vec<PathBuf>> {
    // A path that exists as a folder or ends in a separator names a folder.
    let is_dir = |p: &Path| p.is_dir() || p.as_os_str().to_string_lossy().ends_with(['/', '\\']);
    if args.out.len() == heads.len() && !(heads.len() == 1 && is_dir(&args.out[0])) {
        return Ok(args.out.clone());
    }
    if args.out.len() == 1 {
        let dir = &args.out[0];
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        return Ok(heads
            .iter()
            .map(|h| dir.join(format!("{}.json", h.name)))
            .collect());
    }
    bail!(
        "{} --out for {} heads: give one model file per head, or one directory",
        args.out.len(),
        heads.len()
    )
}

fn peak_settings(args: &Args, row: Option<usize>) -> serde_json::Value {
    let p = &args.peak;
    let d = &p.detector;
    serde_json::json!({
        "row": row,
        "band": p.band,
        "channel": p.image.channel.0.to_string(),
        "method": d.method.0.name(),
        "width": d.width,
        "threshold": d.threshold,
        "selection": p.selection.0.name(),
        "valleys": d.valleys,
        "fallback": !d.no_fallback,
        "saturation": d.saturation,
    })
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let options = args.peak.to_options();
    let fixed_row = match &options.rows {
        RowSpec::Centre => None,
        RowSpec::List(rows) if rows.len() == 1 => Some(rows[0]),
        _ => bail!("calibrate reads one row per image (the centre row, or --row N)"),
    };
    let heads = head_specs(args)?;
    let outs = out_paths(args, &heads)?;
    let created = utc_now_rfc3339();
    let mut some_failed = false;
    let mut not_used = 0;
    let mut reports = Vec::new();
    // Every model and the report are staged and committed together at the end: a head that
    // fails to calibrate leaves no model file of the heads before it.
    let mut files = OutputSet::new();
    let mut summaries = String::new();
    for (spec, out) in heads.iter().zip(&outs) {
        let HeadOutcome {
            cal,
            skipped,
            unmatched,
            row,
            warnings,
        } = calibrate_head(args, spec, &options, fixed_row, &created)?;
        not_used += skipped + unmatched;
        let verdict = match args.tolerance {
            Some(t) => Some(certify(
                &cal.model,
                t.to_unit(crate::common::cli_unit(cal.model.unit)),
                args.confidence,
            )?),
            None => None,
        };
        if verdict.as_ref().is_some_and(|v| !v.pass) {
            some_failed = true;
        }
        files
            .stage(out, cal.model.to_json_string()?.as_bytes())
            .with_context(|| format!("writing {}", out.display()))?;
        summaries.push_str(&crate::common::text_summary(
            &cal.model,
            Some(&cal.comparison),
            verdict.as_ref(),
        ));
        summaries.push_str(&format!(
            "  images skipped: {skipped}; row {}; model file {}\n\n",
            row.map_or("?".into(), |r| r.to_string()),
            out.display()
        ));
        reports.push(HeadReport {
            model: cal.model,
            comparison: cal.comparison,
            certification: verdict,
            warnings,
        });
    }
    if let Some(path) = &args.report {
        let html = html_report(&reports)?;
        files
            .stage(path, html.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    files.commit()?;
    print!("{summaries}");
    if let Some(path) = &args.report {
        eprintln!("report: {}", path.display());
    }
    if args.strict && not_used > 0 {
        eprintln!(
            "error: --strict: {not_used} image(s) or distances row(s) skipped (see the warnings)"
        );
        some_failed = true;
    }
    Ok(if some_failed {
        ExitCode::from(laserprof_cli::EXIT_SOME_FAILED)
    } else {
        ExitCode::SUCCESS
    })
}

/// One head's calibration and what was left out of it.
struct HeadOutcome {
    cal: JigCalibration,
    /// Images matched to a distance but not used (unreadable, no peak, another row).
    skipped: usize,
    /// Images without a distances row and rows without an image.
    unmatched: usize,
    /// The image row the peaks were taken on.
    row: Option<usize>,
    /// Every warning, in order.
    warnings: Vec<String>,
}

/// Detects the peaks of one head's images and fits its model.
fn calibrate_head(
    args: &Args,
    spec: &HeadSpec,
    options: &laserprof_peak::PeakOptions,
    fixed_row: Option<usize>,
    created: &str,
) -> anyhow::Result<HeadOutcome> {
    let head = &spec.name;
    let mut warnings: Vec<String> = spec.table.warnings.clone();
    let images = list_images(&spec.images)?;
    let (matched, match_warnings) = match_images(&spec.table, &images);
    // One warning per image without a row and per row without an image.
    let unmatched = match_warnings.len();
    warnings.extend(match_warnings);
    if matched.is_empty() {
        bail!(
            "{head}: no image of {} is named in {}",
            spec.images.display(),
            spec.table_path
                .as_deref()
                .map_or("the sequence".into(), |p: &Path| p.display().to_string())
        );
    }
    let bar = progress_bar(matched.len() as u64, head, args.quiet);
    let peaks = detect_jig_peaks(&matched, options, args.jobs, fixed_row, || bar.inc(1))?;
    bar.finish_and_clear();
    warnings.extend(peaks.warnings.iter().cloned());
    let input = CalibrationInput {
        head: head.clone(),
        unit: spec.table.unit,
        row: peaks.row.map(|r| r as f64),
        image_width: peaks.image_width(&matched),
        peak_settings: peak_settings(args, peaks.row),
        created: created.to_string(),
        tool_version: format!("laserprof-jig {}", env!("CARGO_PKG_VERSION")),
        points: peaks.points,
    };
    for w in &warnings {
        eprintln!("warning: {head}: {w}");
    }
    let cal = calibrate(&input, args.model)
        .with_context(|| format!("{head}: calibrating {} points", input.points.len()))?;
    for w in &cal.warnings {
        eprintln!("warning: {head}: {w}");
    }
    warnings.extend(cal.warnings.iter().cloned());
    Ok(HeadOutcome {
        cal,
        skipped: peaks.skipped,
        unmatched,
        row: peaks.row,
        warnings,
    })
}
