//! Colour-difference channels and laser-off background frames on a rendered scene: a red line
//! laser across a printed chessboard on white paper (laserprof-sim's `laser_scene`, which is
//! not the detectors' model), where the paper's red outshines the laser on the black squares.

#![allow(clippy::unwrap_used)] // Test code: a failed unwrap is a failed test.

use std::path::{Path, PathBuf};

use laserprof_peak::{
    Background, BackgroundPattern, Channel, DetectorOptions, Method, PeakOptions, RowRecord,
    RowSpec, RowStatus, detect_batch, detect_file, read_rows,
};

use crate::support::options;
use laserprof_sim::encode::{ImageFormat, encode_raster};
use laserprof_sim::laser_scene::{LaserScene, RenderedScene, render_laser_scene};
use laserprof_sim::stripes::RgbRaster;

/// A point within this distance of the beam's centre is on the laser.
const ON_LINE_PX: f64 = 3.0;

fn write(path: &Path, raster: &RgbRaster, format: ImageFormat) {
    std::fs::write(path, encode_raster(raster, format).unwrap()).unwrap();
}

/// The scene as 8-bit PNGs: `1FL0.png` (laser) and `1FB0.png` (laser off), the dissertation's
/// names.
fn scene_files(dir: &Path, scene: &LaserScene, seed: u64) -> (RenderedScene, PathBuf, PathBuf) {
    let rendered = render_laser_scene(scene, seed).unwrap();
    let (laser, off) = (dir.join("1FL0.png"), dir.join("1FB0.png"));
    write(&laser, &rendered.laser, ImageFormat::Png8);
    write(&off, &rendered.laser_off, ImageFormat::Png8);
    (rendered, laser, off)
}

/// How often a method's points land on the laser.
#[derive(Debug)]
struct Score {
    /// Rows whose point is within [`ON_LINE_PX`] of the beam's centre.
    hit_rate: f64,
    /// Rows whose point is farther.
    off_rate: f64,
    /// RMS distance of the points on the line from the beam's centre (px).
    scatter: f64,
}

fn score(points: &[Option<f64>], centres: &[f64]) -> Score {
    let (mut hits, mut off, mut square) = (0usize, 0usize, 0.0);
    for (point, centre) in points.iter().zip(centres) {
        match point {
            Some(u) if (u - centre).abs() <= ON_LINE_PX => {
                hits += 1;
                square += (u - centre).powi(2);
            }
            Some(_) => off += 1,
            None => {}
        }
    }
    let rows = centres.len() as f64;
    Score {
        hit_rate: hits as f64 / rows,
        off_rate: off as f64 / rows,
        scatter: (square / hits.max(1) as f64).sqrt(),
    }
}

/// The baseline: the first column of largest red value in each row.
fn red_argmax(path: &Path) -> Vec<Option<f64>> {
    let image = read_rows(path, Channel::Red, &RowSpec::All, 0).unwrap();
    image
        .rows
        .into_iter()
        .map(|(_, profile)| {
            let profile = profile.unwrap();
            let best = profile.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            profile.iter().position(|&v| v == best).map(|i| i as f64)
        })
        .collect()
}

fn points(records: &[RowRecord]) -> Vec<Option<f64>> {
    records
        .iter()
        .map(|r| r.peaks.first().map(|p| p.location))
        .collect()
}

#[test]
fn background_subtraction_finds_the_line_where_the_red_argmax_does_not() {
    let dir = tempfile::tempdir().unwrap();
    let (scene, laser, off) = scene_files(dir.path(), &LaserScene::default(), 5);
    let baseline = score(&red_argmax(&laser), &scene.centres);
    let difference = Channel::Weighted([1.0, -0.5, -0.5]);
    let frame = || Some(Background::Frame(off.clone()));
    let cases = [
        ("red + background", Method::Com, Channel::Red, frame()),
        ("red + background", Method::Ni, Channel::Red, frame()),
        ("red + background", Method::GaussFit, Channel::Red, frame()),
        ("r-(g+b)/2 + background", Method::Com, difference, frame()),
        ("r-(g+b)/2", Method::Com, difference, None),
        ("r-(g+b)/2", Method::Ni, difference, None),
        ("red", Method::Com, Channel::Red, None),
    ];
    println!("red argmax: {baseline:?}");
    let mut scores = Vec::new();
    for (name, method, channel, background) in cases {
        let records = detect_file(&laser, &options(method, channel, background));
        assert!(records.iter().all(|r| r.status != RowStatus::Error));
        let found = score(&points(&records), &scene.centres);
        println!("{name}, {method:?}: {found:?}");
        scores.push(found);
    }
    // The paper's red hides the laser on the black squares from the argmax.
    assert!(baseline.hit_rate < 0.8, "{baseline:?}");
    // Red with the laser-off frame subtracted, centre of mass: on the line in >= 98 % of rows,
    // <= 1 % of points off it, and a scatter of at most 0.7 x the baseline's.
    let subtracted = &scores[0];
    assert!(subtracted.hit_rate >= 0.98, "{subtracted:?}");
    assert!(subtracted.off_rate <= 0.01, "{subtracted:?}");
    assert!(
        subtracted.scatter <= 0.7 * baseline.scatter,
        "{subtracted:?} against {baseline:?}"
    );
}

#[test]
fn the_default_threshold_holds_on_subtracted_rows_of_negative_values() {
    let dir = tempfile::tempdir().unwrap();
    // No laser at all: the subtracted rows are noise about 0, half of it negative.
    let dark = LaserScene {
        laser_peak_dn: 0.0,
        ..LaserScene::default()
    };
    let (_, laser, off) = scene_files(dir.path(), &dark, 8);
    for channel in [Channel::Red, Channel::Weighted([1.0, -0.5, -0.5])] {
        let records = detect_file(
            &laser,
            &options(Method::Com, channel, Some(Background::Frame(off.clone()))),
        );
        // The noise is not the same across a row (paper is noisier than ink, by its shot
        // noise), and the threshold's single noise figure lies between the two, so the paper's
        // noise crosses it a little more often than 5 SDs would: measured 6 rows in 480 for
        // r-(g+b)/2.
        let false_peaks = records
            .iter()
            .filter(|r| r.status != RowStatus::NoPeak)
            .count();
        assert!(
            false_peaks <= records.len() / 50,
            "{channel}: {false_peaks} rows"
        );
        // Each row's threshold: its median (about 0, the ambient flicker's 1 %) plus 5 noise
        // SDs of the difference of two frames (about 2 to 4 DN each).
        for r in &records {
            let t = r.threshold.unwrap();
            assert!((5.0..30.0).contains(&t), "{channel} row {:?}: {t}", r.row);
        }
    }
    // A profile that is negative everywhere, a stripe standing 12 noise SDs above it.
    let y: Vec<f64> = (0..400)
        .map(|i| {
            let noise = [0.0, 1.5, -1.0, 2.0, -2.5, 0.5, -1.5][i % 7];
            let d = (i as f64 - 210.4) / 2.0;
            -120.0 + noise + 25.0 * (-d * d).exp()
        })
        .collect();
    let found = laserprof_peak::detect(&y, &DetectorOptions::default()).unwrap();
    assert!(found.threshold < -100.0, "{}", found.threshold);
    assert_eq!(found.peaks_found, 1);
    assert!(
        (found.peaks[0].location - 210.4).abs() < 0.2,
        "{:?}",
        found.peaks
    );
}

#[test]
fn a_weighted_channel_reads_the_same_from_every_format() {
    let dir = tempfile::tempdir().unwrap();
    let scene = LaserScene {
        width: 96,
        height: 12,
        x0: 40.0,
        ..LaserScene::default()
    };
    let rendered = render_laser_scene(&scene, 9).unwrap();
    let difference = Channel::Weighted([1.0, -0.5, -0.5]);
    // The encoders map full scale (255) to 65535 in 16-bit PNG; EXR holds the DN unscaled.
    for (name, format, scale, tol) in [
        ("s.png", ImageFormat::Png8, 1.0, 1.0),
        ("s.bmp", ImageFormat::Bmp, 1.0, 1.0),
        ("s16.png", ImageFormat::Png16, 257.0, 1.0),
        ("s.exr", ImageFormat::Exr, 1.0, 1e-3),
    ] {
        let path = dir.path().join(name);
        write(&path, &rendered.laser, format);
        let image = read_rows(&path, difference, &RowSpec::List(vec![6]), 1).unwrap();
        let profile = image.rows[0].1.as_ref().unwrap().clone();
        // The expected value from the raster itself, band averaged.
        for (u, v) in profile.iter().enumerate() {
            let mut want = 0.0;
            for row in 5..=7 {
                let [r, g, b] = rendered.laser.pixel(u, row).unwrap();
                want += scale * (r - 0.5 * g - 0.5 * b) / 3.0;
            }
            // Rounding moves each channel by up to half a quantum (f32 in EXR).
            assert!((v - want).abs() <= tol, "{name} u {u}: {v} vs {want}");
        }
        // The clip probe is the brightest positive-weight channel: red here.
        let probe = &image.clip_probes.as_ref().unwrap()[0];
        let red = read_rows(&path, Channel::Red, &RowSpec::List(vec![6]), 1).unwrap();
        assert_eq!(probe, red.rows[0].1.as_ref().unwrap(), "{name}");
        // g - r is negative on the warm-lit paper: negatives are kept.
        let negative = read_rows(&path, Channel::Weighted([-1.0, 1.0, 0.0]), &RowSpec::All, 0);
        let mut negative = negative
            .unwrap()
            .rows
            .into_iter()
            .flat_map(|(_, p)| p.unwrap());
        assert!(negative.any(|v| v < -3.0 * scale), "{name}");
    }
}

#[test]
fn clipped_red_clips_the_difference_so_gauss_fit_leaves_it_out() {
    let dir = tempfile::tempdir().unwrap();
    // A bright laser on paper only (no ink): the red top is clipped at 255.
    let scene = LaserScene {
        width: 120,
        height: 8,
        x0: 60.3,
        ink: [0.85, 0.84, 0.80],
        brightness_variation: 0.0,
        ..LaserScene::default()
    };
    let (rendered, laser, off) = scene_files(dir.path(), &scene, 3);
    let red = read_rows(&laser, Channel::Red, &RowSpec::List(vec![4]), 0).unwrap();
    let red = red.rows[0].1.as_ref().unwrap();
    let clipped: Vec<usize> = (0..120).filter(|&u| red[u] >= 255.0).collect();
    assert!(clipped.len() >= 3, "{clipped:?}");
    for background in [None, Some(Background::Frame(off.clone()))] {
        let records = detect_file(
            &laser,
            &PeakOptions {
                rows: RowSpec::List(vec![4]),
                ..options(
                    Method::GaussFit,
                    Channel::Weighted([1.0, -0.5, -0.5]),
                    background.clone(),
                )
            },
        );
        let found = records[0].peaks[0].location;
        // The flat top is left out of the fit; the flanks give the centre.
        assert!(
            (found - rendered.centres[4]).abs() < 0.5,
            "{background:?}: {found} vs {}",
            rendered.centres[4]
        );
    }
}

#[test]
fn missing_and_mismatched_backgrounds_are_error_records_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let small = LaserScene {
        width: 80,
        height: 20,
        x0: 40.0,
        ..LaserScene::default()
    };
    let rendered = render_laser_scene(&small, 1).unwrap();
    let d = dir.path();
    // Stop 1: a good pair. Stop 2: no B image. Stop 3: a B image of another size.
    // Stop 4: a 16-bit B image. Stop 5: a good pair again; and a name outside the pattern.
    write(&d.join("1FL0.png"), &rendered.laser, ImageFormat::Png8);
    write(&d.join("1FB0.png"), &rendered.laser_off, ImageFormat::Png8);
    write(&d.join("2FL0.png"), &rendered.laser, ImageFormat::Png8);
    write(&d.join("3FL0.png"), &rendered.laser, ImageFormat::Png8);
    let other = render_laser_scene(
        &LaserScene {
            width: 81,
            ..small.clone()
        },
        1,
    )
    .unwrap();
    write(&d.join("3FB0.png"), &other.laser_off, ImageFormat::Png8);
    write(&d.join("4FL0.png"), &rendered.laser, ImageFormat::Png8);
    write(&d.join("4FB0.png"), &rendered.laser_off, ImageFormat::Png16);
    write(&d.join("5RL12.png"), &rendered.laser, ImageFormat::Png8);
    write(&d.join("5RB12.png"), &rendered.laser_off, ImageFormat::Png8);
    write(&d.join("board.png"), &rendered.laser, ImageFormat::Png8);
    let names = [
        "1FL0.png",
        "2FL0.png",
        "3FL0.png",
        "4FL0.png",
        "5RL12.png",
        "board.png",
        "1FB0.png",
    ];
    let paths: Vec<PathBuf> = names.iter().map(|n| d.join(n)).collect();
    let options = PeakOptions {
        channel: Channel::Weighted([1.0, -1.0, 0.0]),
        background: Some(Background::Pattern(BackgroundPattern::Seed)),
        ..PeakOptions::default()
    };
    for jobs in [1, 3] {
        let mut got = Vec::new();
        detect_batch(&paths, &options, jobs, |index, records| {
            got.push((index, records));
            Ok::<(), laserprof_peak::PeakError>(())
        })
        .unwrap();
        assert_eq!(got.len(), names.len());
        for (k, (index, records)) in got.iter().enumerate() {
            assert_eq!(*index, k);
            assert_eq!(records.len(), 1, "one record per image: {records:?}");
            assert_eq!(records[0].path, paths[k]);
        }
        let record = |k: usize| &got[k].1[0];
        assert_eq!(record(0).status, RowStatus::Ok, "{:?}", record(0));
        assert_eq!(record(4).status, RowStatus::Ok, "{:?}", record(4));
        let message = |k: usize| {
            assert_eq!(record(k).status, RowStatus::Error, "{:?}", record(k));
            record(k).message.clone()
        };
        assert!(
            message(1).contains("2FL0.png: background frame: "),
            "{}",
            message(1)
        );
        assert!(
            message(1).contains("2FB0.png: cannot read"),
            "{}",
            message(1)
        );
        assert!(
            message(2).contains("3FB0.png does not match: the frame is 81 x 20 pixels"),
            "{}",
            message(2)
        );
        assert!(
            message(3).contains(
                "the frame is 80 x 20 pixels, 16-bit, 3 channel(s), the image 80 x 20 pixels, 8-bit"
            ),
            "{}",
            message(3)
        );
        assert!(
            message(5).contains("board.png: no background frame"),
            "{}",
            message(5)
        );
        assert!(
            message(6).contains("backlight (B) image itself"),
            "{}",
            message(6)
        );
    }
    // One fixed frame that is missing: every image gets its error record.
    let fixed = PeakOptions {
        background: Some(Background::Frame(d.join("none.png"))),
        rows: RowSpec::List(vec![3, 4]),
        ..PeakOptions::default()
    };
    let mut got = Vec::new();
    detect_batch(&paths[..2], &fixed, 2, |_, records| {
        got.extend(records);
        Ok::<(), laserprof_peak::PeakError>(())
    })
    .unwrap();
    assert_eq!(got.len(), 4);
    assert!(
        got.iter()
            .all(|r| r.status == RowStatus::Error && r.message.contains("none.png: cannot read"))
    );
    assert_eq!(
        got.iter().map(|r| r.row).collect::<Vec<_>>(),
        [Some(3), Some(4), Some(3), Some(4)]
    );
}

#[test]
fn a_difference_channel_on_a_grey_image_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("grey.png");
    image::GrayImage::from_pixel(16, 4, image::Luma([90]))
        .save(&path)
        .unwrap();
    let records = detect_file(
        &path,
        &PeakOptions {
            channel: Channel::Weighted([1.0, -1.0, 0.0]),
            ..PeakOptions::default()
        },
    );
    assert_eq!(records[0].status, RowStatus::Error);
    assert!(
        records[0]
            .message
            .contains("channel r-g does not exist: the image has 1 channel(s)"),
        "{}",
        records[0].message
    );
}
