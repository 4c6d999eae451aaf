//! Raster sources and the batch engine on laserprof-sim stripe images.

#![allow(clippy::unwrap_used)] // Test code: a failed unwrap is a failed test.

use std::path::{Path, PathBuf};

use laserprof_peak::{
    Channel, DetectorOptions, Method, PeakOptions, RowRecord, RowSpec, RowStatus, detect_batch,
    detect_file, read_decoded, read_rows,
};
use laserprof_sim::encode::{ImageFormat, encode_raster};
use laserprof_sim::stripes::{StripeLine, StripeStyle, render_stripe};
use proptest::prelude::*;

const WIDTH: usize = 160;
const HEIGHT: usize = 48;
const LINE: StripeLine = StripeLine {
    x0: 80.3,
    slope: 0.15,
    curvature: 0.001,
};

fn write_stripe(dir: &Path, name: &str, format: ImageFormat, style: &StripeStyle) -> PathBuf {
    let raster = render_stripe(WIDTH, HEIGHT, &LINE.centres(HEIGHT), style, 11).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, encode_raster(&raster, format).unwrap()).unwrap();
    path
}

fn fit_options(rows: RowSpec) -> PeakOptions {
    PeakOptions {
        detector: DetectorOptions {
            method: Method::GaussFit,
            threshold: Some(40.0),
            ..DetectorOptions::default()
        },
        rows,
        ..PeakOptions::default()
    }
}

#[test]
fn every_format_gives_the_true_centre_on_every_row() {
    let dir = tempfile::tempdir().unwrap();
    let style = StripeStyle::default();
    // Tolerances: EXR holds the unquantised f32 signal; 16-bit quantisation is 0.004 DN;
    // 8-bit rounding moves the centre by up to ~0.01 px; JPEG's DCT loss by more.
    let cases = [
        ("s.exr", ImageFormat::Exr, 1e-5),
        ("s16.png", ImageFormat::Png16, 2e-4),
        ("s8.png", ImageFormat::Png8, 0.02),
        ("s.bmp", ImageFormat::Bmp, 0.02),
        ("s.jpg", ImageFormat::Jpeg { quality: 95 }, 0.1),
    ];
    for (name, format, tol) in cases {
        let path = write_stripe(dir.path(), name, format, &style);
        let records = detect_file(&path, &fit_options(RowSpec::All));
        assert_eq!(records.len(), HEIGHT, "{name}");
        for (r, rec) in records.iter().enumerate() {
            assert_eq!(rec.row, Some(r));
            assert_eq!(rec.status, RowStatus::Ok, "{name} row {r}: {}", rec.message);
            let truth = LINE.centre(r, HEIGHT);
            let err = (rec.peaks[0].location - truth).abs();
            assert!(
                err < tol,
                "{name} row {r}: {} vs {truth}",
                rec.peaks[0].location
            );
        }
    }
}

#[test]
fn streaming_png_and_seeking_bmp_read_what_a_full_decode_reads() {
    let dir = tempfile::tempdir().unwrap();
    let style = StripeStyle {
        read_noise: 2.0,
        crosstalk_green: 0.3,
        crosstalk_blue: 0.1,
        ..StripeStyle::default()
    };
    for (name, format) in [
        ("a.png", ImageFormat::Png8),
        ("b.png", ImageFormat::Png16),
        ("c.bmp", ImageFormat::Bmp),
    ] {
        let path = write_stripe(dir.path(), name, format, &style);
        for channel in [
            Channel::Red,
            Channel::Green,
            Channel::Blue,
            Channel::Luma,
            Channel::Index(2),
        ] {
            for (rows, band) in [
                (RowSpec::Centre, 0),
                (RowSpec::List(vec![47, 0, 13]), 2),
                (
                    RowSpec::Range {
                        first: 20,
                        last: 30,
                    },
                    1,
                ),
                (RowSpec::All, 0),
            ] {
                let fast = read_rows(&path, channel, &rows, band).unwrap();
                let full = read_decoded(&path, channel, &rows, band).unwrap();
                assert_eq!(fast.width, full.width);
                assert_eq!(fast.full_scale, full.full_scale);
                assert_eq!(fast.rows.len(), full.rows.len());
                for ((ra, a), (rb, b)) in fast.rows.iter().zip(&full.rows) {
                    assert_eq!(ra, rb);
                    assert_eq!(
                        a.as_ref().unwrap(),
                        b.as_ref().unwrap(),
                        "{name} {channel} row {ra}"
                    );
                }
            }
        }
    }
}

#[test]
fn band_averaging_and_row_selection() {
    let dir = tempfile::tempdir().unwrap();
    let path = write_stripe(
        dir.path(),
        "a.exr",
        ImageFormat::Exr,
        &StripeStyle::default(),
    );
    let one = read_rows(&path, Channel::Red, &RowSpec::List(vec![9, 10, 11]), 0).unwrap();
    let band = read_rows(&path, Channel::Red, &RowSpec::List(vec![10, 0]), 1).unwrap();
    let rows: Vec<&Vec<f64>> = one.rows.iter().map(|(_, r)| r.as_ref().unwrap()).collect();
    let mean: Vec<f64> = (0..WIDTH)
        .map(|x| (rows[0][x] + rows[1][x] + rows[2][x]) / 3.0)
        .collect();
    let got = band.rows[0].1.as_ref().unwrap();
    for x in 0..WIDTH {
        assert!((got[x] - mean[x]).abs() < 1e-9);
    }
    // Row 0's band is clipped to rows 0..=1.
    let edge = read_rows(&path, Channel::Red, &RowSpec::List(vec![0, 1]), 0).unwrap();
    let (e0, e1) = (
        edge.rows[0].1.as_ref().unwrap(),
        edge.rows[1].1.as_ref().unwrap(),
    );
    let got0 = band.rows[1].1.as_ref().unwrap();
    for x in 0..WIDTH {
        assert!((got0[x] - 0.5 * (e0[x] + e1[x])).abs() < 1e-9);
    }
    // The default row is height / 2.
    let centre = detect_file(&path, &PeakOptions::default());
    assert_eq!(centre.len(), 1);
    assert_eq!(centre[0].row, Some(HEIGHT / 2));
}

/// A pool of good and bad inputs: every kind of failure the batch must turn into records.
fn input_pool(dir: &Path) -> Vec<PathBuf> {
    let style = StripeStyle::default();
    let good = write_stripe(dir, "good.png", ImageFormat::Png8, &style);
    let bytes = std::fs::read(&good).unwrap();
    let truncated = dir.join("truncated.png");
    std::fs::write(&truncated, &bytes[..bytes.len() / 3]).unwrap();
    let corrupt = dir.join("corrupt.png");
    let mut flipped = bytes.clone();
    for b in &mut flipped[100..400] {
        *b ^= 0x5a;
    }
    std::fs::write(&corrupt, flipped).unwrap();
    let empty = dir.join("empty.png");
    std::fs::write(&empty, b"").unwrap();
    let text = dir.join("notes.png");
    std::fs::write(&text, b"this is not an image\n").unwrap();
    let bmp = write_stripe(dir, "good.bmp", ImageFormat::Bmp, &style);
    let bmp_bytes = std::fs::read(&bmp).unwrap();
    let short_bmp = dir.join("short.bmp");
    std::fs::write(&short_bmp, &bmp_bytes[..bmp_bytes.len() - 100]).unwrap();
    let header_bmp = dir.join("header.bmp");
    std::fs::write(&header_bmp, &bmp_bytes[..20]).unwrap();
    let jpg = write_stripe(dir, "good.jpg", ImageFormat::Jpeg { quality: 90 }, &style);
    let jpg_bytes = std::fs::read(&jpg).unwrap();
    let short_jpg = dir.join("short.jpg");
    std::fs::write(&short_jpg, &jpg_bytes[..jpg_bytes.len() / 2]).unwrap();
    let exr = write_stripe(dir, "good.exr", ImageFormat::Exr, &style);
    let exr_bytes = std::fs::read(&exr).unwrap();
    let short_exr = dir.join("short.exr");
    std::fs::write(&short_exr, &exr_bytes[..exr_bytes.len() / 2]).unwrap();
    let png16 = write_stripe(dir, "good16.png", ImageFormat::Png16, &style);
    vec![
        good,
        truncated,
        corrupt,
        empty,
        text,
        dir.join("missing.png"),
        bmp,
        short_bmp,
        header_bmp,
        jpg,
        short_jpg,
        exr,
        short_exr,
        png16,
        dir.to_path_buf(),
    ]
}

#[test]
fn bad_files_give_error_records_and_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    let pool = input_pool(dir.path());
    let good = ["good.png", "good.bmp", "good.jpg", "good.exr", "good16.png"];
    for path in &pool {
        let name = path.file_name().unwrap().to_str().unwrap().to_string();
        let records = detect_file(path, &fit_options(RowSpec::Centre));
        assert_eq!(records.len(), 1, "{name}");
        let rec = &records[0];
        if good.contains(&name.as_str()) {
            assert_eq!(rec.status, RowStatus::Ok, "{name}: {}", rec.message);
        } else {
            assert_eq!(rec.status, RowStatus::Error, "{name}");
            assert_eq!(rec.row, None);
            assert!(rec.message.contains(&name), "{name}: {}", rec.message);
        }
    }
    let by_name = |n: &str| {
        let p = pool.iter().find(|p| p.ends_with(n)).unwrap();
        detect_file(p, &PeakOptions::default())[0].message.clone()
    };
    assert!(by_name("empty.png").contains("empty"));
    assert!(by_name("notes.png").contains("unsupported format"));
    assert!(by_name("missing.png").contains("cannot read"));
    assert!(by_name("truncated.png").contains("cannot decode"));
    assert!(by_name("short.bmp").contains("truncated"));
}

#[test]
fn rows_out_of_range_and_missing_channels_are_per_row_errors() {
    let dir = tempfile::tempdir().unwrap();
    let path = write_stripe(
        dir.path(),
        "a.png",
        ImageFormat::Png8,
        &StripeStyle::default(),
    );
    let records = detect_file(&path, &fit_options(RowSpec::List(vec![3, 48, 1000, 47])));
    let status: Vec<_> = records.iter().map(|r| (r.row, r.status)).collect();
    assert_eq!(
        status,
        vec![
            (Some(3), RowStatus::Ok),
            (Some(48), RowStatus::Error),
            (Some(1000), RowStatus::Error),
            (Some(47), RowStatus::Ok)
        ]
    );
    assert!(
        records[1].message.contains("row 48 is out of range"),
        "{}",
        records[1].message
    );
    let missing = detect_file(
        &path,
        &PeakOptions {
            channel: Channel::Index(5),
            rows: RowSpec::Range { first: 1, last: 2 },
            ..PeakOptions::default()
        },
    );
    assert_eq!(missing.len(), 2);
    assert!(
        missing
            .iter()
            .all(|r| r.status == RowStatus::Error && r.message.contains("channel 5"))
    );
    // A missing file with explicit rows: one error record per row.
    let gone = detect_file(
        &dir.path().join("gone.png"),
        &fit_options(RowSpec::Range { first: 5, last: 7 }),
    );
    assert_eq!(
        gone.iter().map(|r| r.row).collect::<Vec<_>>(),
        vec![Some(5), Some(6), Some(7)]
    );
}

#[test]
fn a_blank_row_is_no_peak_not_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let style = StripeStyle::default();
    let mut centres = LINE.centres(HEIGHT);
    centres[24] = None;
    let raster = render_stripe(WIDTH, HEIGHT, &centres, &style, 1).unwrap();
    let path = dir.path().join("gap.png");
    std::fs::write(&path, encode_raster(&raster, ImageFormat::Png8).unwrap()).unwrap();
    let rec = &detect_file(&path, &fit_options(RowSpec::Centre))[0];
    assert_eq!(rec.status, RowStatus::NoPeak);
    assert!(rec.peaks.is_empty());
}

fn sequential(paths: &[PathBuf], options: &PeakOptions) -> Vec<Vec<RowRecord>> {
    paths.iter().map(|p| detect_file(p, options)).collect()
}

fn parallel(paths: &[PathBuf], options: &PeakOptions, jobs: usize) -> Vec<Vec<RowRecord>> {
    let mut out = Vec::new();
    detect_batch(paths, options, jobs, |index, records| {
        assert_eq!(index, out.len());
        out.push(records);
        Ok::<(), laserprof_peak::PeakError>(())
    })
    .unwrap();
    out
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    #[test]
    fn parallel_output_equals_sequential(
        picks in proptest::collection::vec(0usize..15, 0..40),
        jobs in 1usize..=4,
        all_rows in any::<bool>(),
    ) {
        let dir = tempfile::tempdir().unwrap();
        let pool = input_pool(dir.path());
        let paths: Vec<PathBuf> = picks.iter().map(|&i| pool[i].clone()).collect();
        let options = PeakOptions {
            rows: if all_rows { RowSpec::All } else { RowSpec::List(vec![2, 24, 60]) },
            ..PeakOptions::default()
        };
        prop_assert_eq!(parallel(&paths, &options, jobs), sequential(&paths, &options));
    }
}

#[test]
fn a_sink_error_stops_the_batch() {
    let paths = vec![PathBuf::from("/nonexistent/a.png"); 100];
    let mut calls = 0;
    let result = detect_batch(&paths, &PeakOptions::default(), 2, |_, _| {
        calls += 1;
        if calls == 3 {
            Err(laserprof_peak::PeakError::InvalidOption("stop".to_string()))
        } else {
            Ok(())
        }
    });
    assert_eq!(result.unwrap_err().to_string(), "invalid option: stop");
    assert_eq!(calls, 3);
}

#[test]
fn tiff_8_and_16_bit_read_like_png() {
    let dir = tempfile::tempdir().unwrap();
    let style = StripeStyle::default();
    let raster = render_stripe(WIDTH, HEIGHT, &LINE.centres(HEIGHT), &style, 5).unwrap();
    let png16 = dir.path().join("a.png");
    std::fs::write(&png16, encode_raster(&raster, ImageFormat::Png16).unwrap()).unwrap();
    let png8 = dir.path().join("a8.png");
    std::fs::write(&png8, encode_raster(&raster, ImageFormat::Png8).unwrap()).unwrap();
    // The same pixels re-encoded as TIFF through `image`.
    let wide = image::open(&png16).unwrap().into_rgb16();
    let tiff16 = dir.path().join("a16.tif");
    wide.save(&tiff16).unwrap();
    let narrow = image::open(&png8).unwrap().into_rgb8();
    let tiff8 = dir.path().join("a8.tif");
    narrow.save(&tiff8).unwrap();
    for (tiff, png, scale) in [(&tiff16, &png16, 65535.0), (&tiff8, &png8, 255.0)] {
        let t = read_rows(tiff, Channel::Red, &RowSpec::All, 0).unwrap();
        let p = read_rows(png, Channel::Red, &RowSpec::All, 0).unwrap();
        assert_eq!(t.full_scale, Some(scale));
        for ((_, a), (_, b)) in t.rows.iter().zip(&p.rows) {
            assert_eq!(a.as_ref().unwrap(), b.as_ref().unwrap());
        }
    }
}

/// CRC-32 (ISO-HDLC) of a PNG chunk's type and data, bit by bit.
fn png_crc(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 1 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

#[test]
fn a_header_claiming_a_huge_image_is_an_error_not_an_allocation() {
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend_from_slice(&1024u32.to_be_bytes());
    ihdr.extend_from_slice(&0x7FFF_FFFFu32.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    png.extend_from_slice(&13u32.to_be_bytes());
    png.extend_from_slice(&ihdr);
    png.extend_from_slice(&png_crc(&ihdr).to_be_bytes());
    png.extend_from_slice(&0u32.to_be_bytes());
    png.extend_from_slice(b"IEND");
    png.extend_from_slice(&png_crc(b"IEND").to_be_bytes());
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.png");
    std::fs::write(&path, png).unwrap();
    for rows in [RowSpec::Centre, RowSpec::All] {
        let records = detect_file(
            &path,
            &PeakOptions {
                rows,
                ..PeakOptions::default()
            },
        );
        assert_eq!(records.len(), 1);
        assert_eq!(records[0].status, RowStatus::Error);
        assert!(
            records[0].message.contains("huge.png"),
            "{}",
            records[0].message
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    /// Truncated and bit-flipped files of every format give records, never a panic.
    #[test]
    fn damaged_files_never_panic(
        format in 0usize..5,
        cut in 0.0f64..1.0,
        flips in proptest::collection::vec((0.0f64..1.0, 1u8..=255), 0..8),
    ) {
        let formats = [
            ImageFormat::Png8,
            ImageFormat::Png16,
            ImageFormat::Bmp,
            ImageFormat::Jpeg { quality: 80 },
            ImageFormat::Exr,
        ];
        let raster = render_stripe(40, 12, &LINE.centres(12), &StripeStyle::default(), 2).unwrap();
        let mut bytes = encode_raster(&raster, formats[format]).unwrap();
        for (at, mask) in flips {
            let i = ((at * bytes.len() as f64) as usize).min(bytes.len() - 1);
            bytes[i] ^= mask;
        }
        bytes.truncate(((cut * bytes.len() as f64) as usize).max(1));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(format!("damaged.{}", formats[format].extension()));
        std::fs::write(&path, &bytes).unwrap();
        let records = detect_file(&path, &PeakOptions { rows: RowSpec::All, ..PeakOptions::default() });
        prop_assert!(!records.is_empty());
        for r in &records {
            prop_assert!(r.status != RowStatus::Error || r.message.contains("damaged"));
        }
    }
}

#[test]
fn records_report_the_threshold_each_row_used() {
    let dir = tempfile::tempdir().unwrap();
    let style = StripeStyle {
        read_noise: 2.0,
        texture: Some(laserprof_sim::stripes::BackgroundTexture {
            amplitude: 30.0,
            wavelength_px: 60.0,
        }),
        background: 40.0,
        ..StripeStyle::default()
    };
    let path = write_stripe(dir.path(), "t16.png", ImageFormat::Png16, &style);
    for method in Method::ALL {
        let options = PeakOptions {
            detector: DetectorOptions {
                method,
                ..DetectorOptions::default()
            },
            rows: RowSpec::All,
            ..PeakOptions::default()
        };
        let records = detect_file(&path, &options);
        let thresholds: Vec<f64> = records.iter().map(|r| r.threshold.unwrap()).collect();
        for (r, rec) in records.iter().enumerate() {
            assert_eq!(rec.status, RowStatus::Ok, "{method} row {r}");
            let truth = LINE.centre(r, HEIGHT);
            assert!(
                (rec.peaks[0].location - truth).abs() < 0.5,
                "{method} row {r}: {} vs {truth}",
                rec.peaks[0].location
            );
            // 16-bit samples are DN of the 255 full scale x 257: the threshold sits above
            // the lowest background (40 - 30) and well below the stripe's top (240).
            let t = thresholds[r] / 257.0;
            assert!(t > 20.0 && t < 150.0, "{method} row {r}: threshold {t}");
        }
        // Each row's own: the texture moves the rows' medians.
        assert!(thresholds.iter().any(|&t| t != thresholds[0]), "{method}");
    }
    let fixed = detect_file(&path, &fit_options(RowSpec::Centre));
    assert_eq!(fixed[0].threshold, Some(40.0));
}
