//! A simulated scan as the robot would leave it on disk: the raw data file (dissertation Table
//! 6.1), one laser image per (stop, head, angular stop) named as the dissertation names them, and a
//! head model per head calibrated from rendered jig images through the same peak detector.
//!
//! Shared by laserprof-scan's tests (`tests/process_scan.rs`), its scan generator
//! (`examples/scan_images.rs`) and the end-to-end tests of `laserprof-pipe process`. Ground
//! truth: laserprof-sim's chapter-4 scan simulator (`pipe::simulate_scan`) for the rings, its
//! seed-like camera-laser heads (`jig::seed_like_heads`) for where each radius falls in the
//! image, and its stripe renderer (`stripes::render_stripe`) for the pixels.

use std::path::{Path, PathBuf};

use anyhow::Context;
use laserprof_jig::{CalibrationInput, JigPoint, ModelSpec, Unit, calibrate};
use laserprof_peak::{PeakOptions, RowSpec, RowStatus, detect_file};
use laserprof_pipe::Head;
use laserprof_pipe::image_name::{ImageName, ImageType, Light};
use laserprof_pipe::raw_file::{RawHeader, RawRecord, RawScan, write_raw_scan};
use laserprof_sim::jig::{JigHead, seed_like_heads};
use laserprof_sim::pipe::{
    Hole, PipeShape, ScanSimulation, ScanSpec, SimNoise, Weld, simulate_scan,
};
use laserprof_sim::stripes::{StripeStyle, stripe_profile};

/// The row every image is analysed on (the centre row of the seed-like 1024x768 cameras).
pub const ROW: usize = 384;
/// Rows either side of [`ROW`] that carry the laser line (the rest of the image is dark, which
/// keeps rendering and files small without changing the analysed row).
pub const BAND: usize = 8;
/// The tactile probes' radius at zero rack travel in the generated raw file.
pub const TACTILE_ZERO_IN: f64 = 5.0;

/// What to generate.
#[derive(Debug, Clone)]
pub struct GenSpec {
    /// Robot stops.
    pub stops: usize,
    /// Angular stops per ring.
    pub angular_stops: usize,
    /// Threads rendering images.
    pub threads: usize,
    /// Peak meander, degrees.
    pub meander_deg: f64,
}

/// What was generated, and where.
pub struct Generated {
    /// The raw data file.
    pub raw: PathBuf,
    /// The image directory.
    pub images: PathBuf,
    /// The front head model file.
    pub front_model: PathBuf,
    /// The rear head model file.
    pub rear_model: PathBuf,
    /// The simulated truth.
    pub truth: ScanSimulation,
    /// |PQ|, inches.
    pub pq: f64,
}

/// A clean stripe (sigma 2 px, amplitude 200 on 10, 8 bits): per-pixel noise would make
/// rendering, not processing, the cost of a dissertation-sized scan; the peak detector's behaviour
/// in noise is laserprof-peak's own study.
fn style() -> StripeStyle {
    StripeStyle::default()
}

/// Renders one laser image of a head seeing the wall at `radius` (`None`: the laser vanished)
/// as 8-bit PNG bytes. The laser rows (`ROW +/- BAND`) are laserprof-sim's pixel-integrated
/// stripe profiles ([`stripe_profile`]) in the red channel; every other sample is the
/// background level: what `laserprof_sim::stripes::render_stripe` gives for this noise-free
/// style, made directly because rendering the full 1024x768 float raster and compressing it at
/// the default level cost 65 ms an image, which would dominate a 35,200-image scan.
pub fn laser_png(head: &JigHead, radius: Option<f64>) -> anyhow::Result<Vec<u8>> {
    use image::ImageEncoder;
    let st = style();
    let width = head.camera.intrinsics.width;
    let height = head.camera.intrinsics.height;
    let level = |v: f64| (v.clamp(0.0, st.full_scale) * 255.0 / st.full_scale).round() as u8;
    let bg = level(st.background);
    let mut img = image::RgbImage::from_pixel(width, height, image::Rgb([bg, bg, bg]));
    if let Some(r) = radius {
        for v in ROW - BAND..=ROW + BAND {
            let Ok(centre) = head.column_at_row(r, v as f64) else {
                continue;
            };
            let row = stripe_profile(
                width as usize,
                centre,
                st.sigma_px,
                st.amplitude,
                st.background,
            )?;
            for (u, value) in row.iter().enumerate() {
                img.get_pixel_mut(u as u32, v as u32).0[0] = level(*value);
            }
        }
    }
    let mut bytes = Vec::new();
    image::codecs::png::PngEncoder::new_with_quality(
        &mut bytes,
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Sub,
    )
    .write_image(img.as_raw(), width, height, image::ExtendedColorType::Rgb8)?;
    Ok(bytes)
}

/// Calibrates a head from 12 rendered jig images (4.50 to 7.25 in) through the default peak
/// detector on [`ROW`], as `laserprof-jig calibrate` would, and writes the model file.
fn calibrate_head(head: &JigHead, dir: &Path) -> anyhow::Result<PathBuf> {
    let options = PeakOptions {
        rows: RowSpec::List(vec![ROW]),
        ..PeakOptions::default()
    };
    let mut points = Vec::new();
    for i in 0..12u32 {
        let d = 4.5 + 0.25 * f64::from(i);
        let path = dir.join(format!("jig_{}_{i:02}.png", head.name));
        std::fs::write(&path, laser_png(head, Some(d))?)?;
        let rec = detect_file(&path, &options);
        let peak = rec
            .first()
            .filter(|r| r.status == RowStatus::Ok)
            .and_then(|r| r.peaks.first())
            .with_context(|| format!("no laser peak in {}", path.display()))?;
        points.push(JigPoint {
            image: Some(path.display().to_string()),
            pixel: peak.location,
            distance: d,
        });
    }
    let input = CalibrationInput {
        head: head.name.clone(),
        unit: Unit::In,
        points,
        row: Some(ROW as f64),
        image_width: Some(head.camera.intrinsics.width),
        peak_settings: serde_json::Value::Null,
        created: "2026-01-01T00:00:00Z".into(),
        tool_version: "scan_gen".into(),
    };
    let cal = calibrate(&input, ModelSpec::Poly(3))?;
    let path = dir.join(format!("{}.json", head.name));
    std::fs::write(&path, cal.model.to_json_string()?)?;
    Ok(path)
}

/// The scan: a 12 in pipe of 0.34 % ovality with a weld at the crown and one hole, the robot
/// meandering and rolling gently, stops 0.5 in apart.
pub fn scan_spec(spec: &GenSpec) -> ScanSpec {
    let pq = 32.358;
    ScanSpec {
        pipe: PipeShape {
            radius: 6.0,
            ovality_pct: 0.34,
            major_axis_rad: 0.3,
            weld: Some(Weld {
                angle_rad: std::f64::consts::FRAC_PI_2,
                half_width_rad: 0.05,
                height: 0.02,
            }),
            holes: vec![Hole {
                x: 0.5 * pq + 1.0,
                angle_rad: -1.0,
                radius: 0.3,
            }],
            grade_rad: 0.004,
        },
        pq,
        stops: spec.stops,
        stop_spacing: 0.5,
        start_x: 0.5 * pq,
        angular_stops: spec.angular_stops,
        axis_height: 0.25,
        lateral_offset: 0.1,
        meander_amplitude_rad: spec.meander_deg.to_radians(),
        meander_period_stops: 40.0,
        roll_amplitude_rad: 1f64.to_radians(),
        bumps: Vec::new(),
        encoder_pulses_per_length: 179.049311,
        noise: SimNoise::default(),
    }
}

/// Generates the scan into `dir` (raw file `scan_raw.csv`, images in `images/`, models).
///
/// # Errors
/// Any simulation, rendering or file error.
pub fn generate(dir: &Path, spec: &GenSpec) -> anyhow::Result<Generated> {
    let scan_spec = scan_spec(spec);
    let truth = simulate_scan(&scan_spec)?;
    let heads = seed_like_heads()?;
    let head_of = |name: &str| {
        heads
            .iter()
            .find(|h| h.name == name)
            .with_context(|| format!("no {name} head in seed_like_heads"))
    };
    let (front, rear) = (head_of("front")?, head_of("rear")?);
    std::fs::create_dir_all(dir)?;
    let front_model = calibrate_head(front, dir)?;
    let rear_model = calibrate_head(rear, dir)?;
    let images = dir.join("images");
    std::fs::create_dir_all(&images)?;

    let ppi = scan_spec.encoder_pulses_per_length;
    let mut records = Vec::new();
    let mut jobs: Vec<(PathBuf, &JigHead, Option<f64>)> = Vec::new();
    let mut previous_count = 0;
    for stop in &truth.stops {
        let increment = (stop.encoder_count - previous_count) as f64 / ppi;
        previous_count = stop.encoder_count;
        for k in 0..spec.angular_stops {
            for (head, samples, jig) in [
                (Head::Front, &stop.front, front),
                (Head::Rear, &stop.rear, rear),
            ] {
                let sample = &samples[k];
                records.push(RawRecord {
                    line: 0,
                    stop: stop.stop as u32,
                    head,
                    angular_stop: k as u32,
                    distance_traveled_in: increment,
                    roll_deg: stop.accel.roll_rad.to_degrees(),
                    pitch_deg: stop.accel.pitch_rad.to_degrees(),
                    tactile_in: Some(sample.true_radius - TACTILE_ZERO_IN),
                });
                let name = ImageName {
                    stop: stop.stop as u32,
                    head,
                    light: Light::Laser,
                    angular_stop: k as u32,
                    image_type: ImageType::Png,
                };
                jobs.push((images.join(name.to_string()), jig, sample.radius));
            }
        }
    }
    let raw = RawScan {
        header: RawHeader {
            path: "C:\\laserprof\\simulated scan raw.csv".into(),
            date_time: "01/01/2026 12:00:00 PM".into(),
            image_type: ImageType::Png,
        },
        records,
    };
    let raw_path = dir.join("scan_raw.csv");
    std::fs::write(&raw_path, write_raw_scan(&raw))?;
    let threads = spec.threads.max(1);
    let chunk = jobs.len().div_ceil(threads).max(1);
    std::thread::scope(|scope| -> anyhow::Result<()> {
        let handles: Vec<_> = jobs
            .chunks(chunk)
            .map(|part| {
                scope.spawn(move || -> anyhow::Result<()> {
                    for (path, head, radius) in part {
                        std::fs::write(path, laser_png(head, *radius)?)
                            .with_context(|| format!("writing {}", path.display()))?;
                    }
                    Ok(())
                })
            })
            .collect();
        for h in handles {
            h.join()
                .map_err(|_| anyhow::anyhow!("an image thread panicked"))??;
        }
        Ok(())
    })?;
    Ok(Generated {
        raw: raw_path,
        images,
        front_model,
        rear_model,
        pq: scan_spec.pq,
        truth,
    })
}

/// Copies the scan's images from `images` into `dest` with two of them spoiled: `2FL5.png`
/// missing and `3RL9.png` not an image.
///
/// # Errors
/// Any file error.
pub fn copy_with_two_bad_images(images: &Path, dest: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dest)?;
    for entry in std::fs::read_dir(images)? {
        let entry = entry?;
        std::fs::copy(entry.path(), dest.join(entry.file_name()))?;
    }
    std::fs::remove_file(dest.join("2FL5.png"))?;
    std::fs::write(dest.join("3RL9.png"), b"not a png")?;
    Ok(())
}
