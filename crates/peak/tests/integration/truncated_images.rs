//! An image that ends early is an error record naming "truncated", in every format and however
//! few rows are read (a JPEG decoder pads a short file; a PNG read to its first rows never
//! reaches its end).

#![allow(clippy::unwrap_used)] // Test code: a failed unwrap is a failed test.

use std::io::Cursor;
use std::path::{Path, PathBuf};

use laserprof_peak::{PeakOptions, RowSpec, RowStatus, detect_batch, image_truncation};
use laserprof_sim::encode::{ImageFormat, encode_raster};
use laserprof_sim::stripes::{StripeLine, StripeStyle, render_stripe};

const CUTS: [f64; 3] = [0.3, 0.6, 0.99];

/// A stripe image in each format the row readers take: (file name, bytes).
fn complete_images() -> Vec<(&'static str, Vec<u8>)> {
    let line = StripeLine {
        x0: 60.4,
        slope: 0.1,
        curvature: 0.0,
    };
    let raster = render_stripe(120, 40, &line.centres(40), &StripeStyle::default(), 3).unwrap();
    let png8 = encode_raster(&raster, ImageFormat::Png8).unwrap();
    let mut tiff = Cursor::new(Vec::new());
    image::load_from_memory(&png8)
        .unwrap()
        .write_to(&mut tiff, image::ImageFormat::Tiff)
        .unwrap();
    vec![
        ("stripe.png", png8),
        (
            "stripe16.png",
            encode_raster(&raster, ImageFormat::Png16).unwrap(),
        ),
        (
            "stripe.jpg",
            encode_raster(&raster, ImageFormat::Jpeg { quality: 90 }).unwrap(),
        ),
        (
            "stripe.bmp",
            encode_raster(&raster, ImageFormat::Bmp).unwrap(),
        ),
        ("stripe.tif", tiff.into_inner()),
    ]
}

/// Writes each image whole and cut at each of [`CUTS`]: (path, whether cut).
fn write_cut_images(dir: &Path) -> Vec<(PathBuf, bool)> {
    let mut files = Vec::new();
    for (name, bytes) in complete_images() {
        let whole = dir.join(name);
        std::fs::write(&whole, &bytes).unwrap();
        files.push((whole, false));
        for cut in CUTS {
            let path = dir.join(format!("cut{:02}_{name}", (cut * 100.0) as u32));
            std::fs::write(&path, &bytes[..(cut * bytes.len() as f64) as usize]).unwrap();
            files.push((path, true));
        }
    }
    files
}

#[test]
fn a_cut_image_of_any_format_is_an_error_record_naming_truncated() {
    let dir = tempfile::tempdir().unwrap();
    let files = write_cut_images(dir.path());
    let paths: Vec<&Path> = files.iter().map(|(p, _)| p.as_path()).collect();
    // Row 0 only: the PNG and BMP readers stop long before the end of the file.
    for rows in [RowSpec::List(vec![0]), RowSpec::Centre] {
        let options = PeakOptions {
            rows: rows.clone(),
            ..PeakOptions::default()
        };
        let mut seen = 0;
        detect_batch(&paths, &options, 1, |i, records| {
            let (path, cut) = &files[i];
            let name = path.file_name().unwrap().to_str().unwrap();
            assert_eq!(records.len(), 1, "{name}");
            let record = &records[0];
            if *cut {
                assert_eq!(record.status, RowStatus::Error, "{name} {rows:?}");
                assert!(
                    record.message.contains(name) && record.message.contains("truncated"),
                    "{name}: {}",
                    record.message
                );
            } else {
                assert_eq!(record.status, RowStatus::Ok, "{name}: {}", record.message);
            }
            seen += 1;
            Ok::<(), laserprof_peak::PeakError>(())
        })
        .unwrap();
        assert_eq!(seen, files.len());
    }
}

#[test]
fn trailing_bytes_after_the_end_are_allowed() {
    for (name, mut bytes) in complete_images() {
        bytes.extend([0u8; 64]);
        let found = image_truncation(&mut Cursor::new(&bytes)).unwrap();
        assert_eq!(found, None, "{name}");
    }
}

#[test]
fn every_cut_is_found_by_the_check_itself() {
    for (name, bytes) in complete_images() {
        // Every cut past the signature, in 1 % steps: the check never calls a short file whole.
        for percent in 1..100 {
            let cut = bytes.len() * percent / 100;
            if cut < 8 {
                continue;
            }
            let found = image_truncation(&mut Cursor::new(&bytes[..cut])).unwrap();
            assert!(
                found
                    .as_deref()
                    .is_some_and(|m| m.starts_with("file is truncated")),
                "{name} cut at {percent} %: {found:?}"
            );
        }
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]

    /// Random bytes behind each format's signature, and a header of each format with bytes
    /// replaced: an error record naming the file or rows read, never a panic.
    #[test]
    fn random_and_mutated_headers_never_panic(
        format in 0usize..5,
        noise in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..512),
        edits in proptest::collection::vec((0usize..128, proptest::prelude::any::<u8>()), 1..6),
    ) {
        let images = complete_images();
        let (name, whole) = &images[format];
        let dir = tempfile::tempdir().unwrap();
        let mut random = whole[..8].to_vec();
        random.extend(&noise);
        let mut mutated = whole.clone();
        for (at, value) in edits {
            let i = at % mutated.len();
            mutated[i] = value;
        }
        for (label, bytes) in [("random", random), ("mutated", mutated)] {
            let path = dir.path().join(format!("{label}_{name}"));
            std::fs::write(&path, &bytes).unwrap();
            let options = PeakOptions { rows: RowSpec::All, ..PeakOptions::default() };
            let mut records = Vec::new();
            detect_batch(&[path.as_path()], &options, 1, |_, r| {
                records.extend(r);
                Ok::<(), laserprof_peak::PeakError>(())
            })
            .unwrap();
            proptest::prop_assert!(!records.is_empty());
            for r in &records {
                proptest::prop_assert!(
                    r.status != RowStatus::Error || r.message.contains(label),
                    "{}", r.message
                );
            }
        }
    }
}
