//! Jig images that end early are skipped with a warning naming "truncated" (what
//! `laserprof-jig calibrate` reports), the others give their points.
#![allow(clippy::unwrap_used)]

use std::io::Cursor;
use std::path::Path;

use laserprof_jig::detect_jig_peaks;
use laserprof_jig::jigset::MatchedImage;
use laserprof_peak::PeakOptions;

#[test]
fn cut_jig_images_are_skipped_as_truncated() {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../calib-data/jig/front");
    let dir = tempfile::tempdir().unwrap();
    let jpeg = std::fs::read(shipped.join("front_00.jpg")).unwrap();
    let mut png = Cursor::new(Vec::new());
    image::load_from_memory(&jpeg)
        .unwrap()
        .write_to(&mut png, image::ImageFormat::Png)
        .unwrap();
    let png = png.into_inner();
    let mut images = Vec::new();
    let mut add = |name: String, bytes: &[u8]| {
        let path = dir.path().join(&name);
        std::fs::write(&path, bytes).unwrap();
        images.push(MatchedImage {
            path,
            name,
            distance: 4.5,
        });
    };
    add("whole.jpg".into(), &jpeg);
    add("whole.png".into(), &png);
    for cut in [0.3, 0.6, 0.99] {
        for (ext, bytes) in [("jpg", &jpeg), ("png", &png)] {
            let name = format!("cut{:02}.{ext}", (cut * 100.0) as u32);
            add(name, &bytes[..(cut * bytes.len() as f64) as usize]);
        }
    }
    let peaks = detect_jig_peaks(&images, &PeakOptions::default(), 1, None, || {}).unwrap();
    assert_eq!(peaks.points.len(), 2, "{:?}", peaks.warnings);
    assert_eq!(peaks.skipped, 6, "{:?}", peaks.warnings);
    for image in &images[2..] {
        assert!(
            peaks
                .warnings
                .iter()
                .any(|w| w.contains(&image.name) && w.contains("truncated")),
            "{}: {:?}",
            image.name,
            peaks.warnings
        );
    }
}
