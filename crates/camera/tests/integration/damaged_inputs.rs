//! Random and damaged input never panics the camera readers: corner files (mrgingham lines and
//! JSON) and image files give an error naming the file, or records that hold what the board
//! needs.
#![allow(clippy::unwrap_used)]

use std::io::Cursor;
use std::path::Path;
use std::sync::LazyLock;

use laserprof_camera::corner_file::read_corners;
use laserprof_camera::{BoardSize, ChannelImage, ColourChannel};
use proptest::prelude::*;

const BOARD: &str = "3x2";

/// A small grey image encoded as PNG, JPEG, BMP and TIFF.
static IMAGES: LazyLock<Vec<Vec<u8>>> = LazyLock::new(|| {
    let img = image::DynamicImage::ImageLuma8(image::GrayImage::from_fn(24, 16, |x, y| {
        image::Luma([((x * 7 + y * 13) % 256) as u8])
    }));
    [
        image::ImageFormat::Png,
        image::ImageFormat::Jpeg,
        image::ImageFormat::Bmp,
        image::ImageFormat::Tiff,
    ]
    .into_iter()
    .map(|format| {
        let mut bytes = Cursor::new(Vec::new());
        img.write_to(&mut bytes, format).unwrap();
        bytes.into_inner()
    })
    .collect()
});

/// One line of a mrgingham corners file, well formed or not.
fn mrgingham_line() -> impl Strategy<Value = String> {
    let name = prop_oneof![Just("a.png"), Just("b.png"), Just("-"), Just("")];
    let number = prop_oneof![
        (-1e4f64..1e4).prop_map(|v| v.to_string()),
        Just("-".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("1e999".to_string()),
        "[a-z0-9.]{0,4}",
    ];
    prop_oneof![
        (name.clone(), number.clone(), number.clone(), number.clone())
            .prop_map(|(n, x, y, l)| format!("{n} {x} {y} {l}")),
        (name, number.clone(), number).prop_map(|(n, x, y)| format!("{n} {x} {y}")),
        Just("# comment".to_string()),
        "[ -~]{0,30}",
    ]
}

/// Checks what `read_corners` gave for `text`: an error naming the file, or records whose
/// corners fit the board and are finite.
fn check_corners(text: &str) -> Result<(), TestCaseError> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("corners.txt");
    std::fs::write(&path, text).unwrap();
    let board: BoardSize = BOARD.parse().unwrap();
    match read_corners(&path, board) {
        Ok(records) => {
            for r in records {
                if let Some(c) = r.corners {
                    prop_assert_eq!(c.len(), board.count());
                    prop_assert!(c.iter().flatten().all(|v| v.is_finite()));
                }
            }
        }
        Err(e) => prop_assert!(e.to_string().contains("corners.txt"), "{}", e),
    }
    Ok(())
}

fn open_bytes(dir: &Path, bytes: &[u8]) -> Result<(), TestCaseError> {
    let path = dir.join("damaged.img");
    std::fs::write(&path, bytes).unwrap();
    if let Err(e) = ChannelImage::open(&path, ColourChannel::Luma) {
        prop_assert!(e.to_string().contains("damaged.img"), "{}", e);
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn random_mrgingham_lines_never_panic(lines in proptest::collection::vec(mrgingham_line(), 0..12)) {
        check_corners(&lines.join("\n"))?;
    }

    #[test]
    fn mutated_json_corner_files_never_panic(
        corners in proptest::collection::vec(
            prop_oneof![(-1e3f64..1e3).prop_map(|v| v.to_string()), Just("null".to_string()),
                Just("\"x\"".to_string()), Just("1e999".to_string())],
            0..16),
        wrapped in any::<bool>(),
        cut in 0usize..200,
    ) {
        let pairs: Vec<String> = corners.chunks(2).map(|p| format!("[{}]", p.join(","))).collect();
        let list = format!("[{{\"image\": \"a.png\", \"corners\": [{}]}}]", pairs.join(","));
        let text = if wrapped {
            format!("{{\"format\": \"laserprof/corners\", \"version\": 1, \"board\": \"{BOARD}\", \"images\": {list}}}")
        } else {
            list
        };
        let cut = cut.min(text.len());
        check_corners(&text)?;
        check_corners(&text[..cut])?;
    }

    /// Valid images with bytes flipped and cut, and random bytes behind each format's
    /// signature: an error naming the file or an image, never a panic.
    #[test]
    fn damaged_image_headers_never_panic(
        format in 0usize..4,
        flips in proptest::collection::vec((0usize..4096, 1u8..=255), 0..8),
        cut in 0.0f64..1.0,
        noise in proptest::collection::vec(any::<u8>(), 0..256),
    ) {
        let dir = tempfile::tempdir().unwrap();
        let mut bytes = IMAGES[format].clone();
        for (at, mask) in flips {
            let i = at % bytes.len();
            bytes[i] ^= mask;
        }
        bytes.truncate(((cut * bytes.len() as f64) as usize).max(1));
        open_bytes(dir.path(), &bytes)?;
        let signature = &IMAGES[format][..8];
        let mut random = signature.to_vec();
        random.extend(&noise);
        open_bytes(dir.path(), &random)?;
    }
}
