//! The replay source (`replay:DIR`): the images of a folder, in name order, as if captured.

use std::path::{Path, PathBuf};

use image::DynamicImage;

use crate::{CaptureError, Frame, FrameSource, PixelLayout, Samples, SourceInfo};

/// A folder of images played back one per grab; the end of the folder is an error
/// ([`CaptureError::EndOfReplay`]), not a wrap-around, so a session never reuses a frame.
#[derive(Debug)]
pub struct ReplaySource {
    info: SourceInfo,
    dir: PathBuf,
    images: Vec<PathBuf>,
    next: usize,
    /// The first image, decoded to learn the size and format, handed out by the first grab.
    first: Option<Frame>,
}

impl ReplaySource {
    /// Lists the images of `dir` (PNG, JPEG, BMP, TIFF by extension, sorted by name) and
    /// decodes the first to learn the frame size and format.
    ///
    /// # Errors
    ///
    /// [`CaptureError::Io`] when the folder cannot be read, [`CaptureError::Spec`] when it has
    /// no image, and the first image's decoding error.
    pub fn open(dir: &Path, spec: &str) -> Result<Self, CaptureError> {
        let images = laserprof_peak::list_image_folder(dir).map_err(|source| CaptureError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let Some(first_path) = images.first() else {
            return Err(CaptureError::Spec {
                spec: spec.to_owned(),
                message: format!(
                    "{} has no image file ({})",
                    dir.display(),
                    laserprof_peak::IMAGE_EXTENSIONS.join(", ")
                ),
            });
        };
        let (first, format) = decode(first_path)?;
        let info = SourceInfo {
            source: spec.to_owned(),
            device: dir.display().to_string(),
            format,
            width: first.width,
            height: first.height,
            exposure_us: None,
            gain: None,
        };
        Ok(Self {
            info,
            dir: dir.to_path_buf(),
            images,
            next: 0,
            first: Some(first),
        })
    }

    /// The file the next grab reads, if any.
    pub fn next_file(&self) -> Option<&Path> {
        self.images.get(self.next).map(PathBuf::as_path)
    }
}

impl FrameSource for ReplaySource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn grab(&mut self) -> Result<Frame, CaptureError> {
        let Some(path) = self.images.get(self.next) else {
            return Err(CaptureError::EndOfReplay {
                dir: self.dir.clone(),
                count: self.images.len(),
            });
        };
        let index = self.next;
        self.next += 1;
        let mut frame = match self.first.take() {
            Some(first) => first,
            None => decode(path)?.0,
        };
        if (frame.width, frame.height) != (self.info.width, self.info.height) {
            return Err(CaptureError::Image {
                path: path.clone(),
                message: format!(
                    "{}x{} px where the folder's first image is {}x{}",
                    frame.width, frame.height, self.info.width, self.info.height
                ),
            });
        }
        frame.sequence = Some(index as u64);
        Ok(frame)
    }
}

/// Decodes an image file into a frame and names its sample format (`GREY`, `Y16`, `RGB3`,
/// `RGB48`, as V4L2 would).
fn decode(path: &Path) -> Result<(Frame, String), CaptureError> {
    let bad = |message: String| CaptureError::Image {
        path: path.to_path_buf(),
        message,
    };
    let image = image::ImageReader::open(path)
        .map_err(|source| CaptureError::Io {
            path: path.to_path_buf(),
            source,
        })?
        .with_guessed_format()
        .map_err(|source| CaptureError::Io {
            path: path.to_path_buf(),
            source,
        })?
        .decode()
        .map_err(|e| bad(format!("cannot decode: {e}")))?;
    let (width, height) = (image.width(), image.height());
    let (layout, samples, format) = match image {
        DynamicImage::ImageLuma8(_) | DynamicImage::ImageLumaA8(_) => (
            PixelLayout::Grey,
            Samples::U8(image.into_luma8().into_raw()),
            "GREY",
        ),
        DynamicImage::ImageLuma16(_) | DynamicImage::ImageLumaA16(_) => (
            PixelLayout::Grey,
            Samples::U16(image.into_luma16().into_raw()),
            "Y16",
        ),
        DynamicImage::ImageRgb8(_) | DynamicImage::ImageRgba8(_) => (
            PixelLayout::Rgb,
            Samples::U8(image.into_rgb8().into_raw()),
            "RGB3",
        ),
        DynamicImage::ImageRgb16(_) | DynamicImage::ImageRgba16(_) => (
            PixelLayout::Rgb,
            Samples::U16(image.into_rgb16().into_raw()),
            "RGB48",
        ),
        other => {
            return Err(bad(format!(
                "{:?} samples: a camera frame is 8- or 16-bit grey or RGB",
                other.color()
            )));
        }
    };
    Ok((
        Frame {
            width,
            height,
            layout,
            samples,
            sequence: None,
            timestamp: None,
        },
        format.to_owned(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write_grey(path: &Path, width: u32, value: u8) {
        image::GrayImage::from_pixel(width, 4, image::Luma([value]))
            .save(path)
            .unwrap();
    }

    #[test]
    fn plays_the_folder_in_name_order_then_stops_with_a_clear_error() {
        let dir = tempfile::tempdir().unwrap();
        write_grey(&dir.path().join("b.png"), 6, 20);
        write_grey(&dir.path().join("a.png"), 6, 10);
        std::fs::write(dir.path().join("notes.txt"), "not an image").unwrap();
        let mut replay = ReplaySource::open(dir.path(), "replay:x").unwrap();
        assert_eq!(replay.info().format, "GREY");
        let values: Vec<Samples> = (0..2).map(|_| replay.grab().unwrap().samples).collect();
        assert_eq!(
            values,
            [Samples::U8(vec![10; 24]), Samples::U8(vec![20; 24])]
        );
        let end = replay.grab().unwrap_err();
        assert!(
            matches!(end, CaptureError::EndOfReplay { count: 2, .. }),
            "{end}"
        );
        assert!(end.to_string().contains("end of the replay folder after 2"));
    }

    #[test]
    fn missing_folders_empty_folders_and_broken_images_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("missing");
        let err = ReplaySource::open(&missing, "replay:missing").unwrap_err();
        assert!(err.to_string().contains("missing"), "{err}");
        let err = ReplaySource::open(dir.path(), "replay:empty").unwrap_err();
        assert!(err.to_string().contains("has no image file"), "{err}");

        write_grey(&dir.path().join("a.png"), 6, 10);
        std::fs::write(dir.path().join("b.png"), b"\x89PNG broken").unwrap();
        write_grey(&dir.path().join("c.png"), 8, 10);
        let mut replay = ReplaySource::open(dir.path(), "replay:x").unwrap();
        assert!(replay.grab().is_ok());
        let err = replay.grab().unwrap_err();
        assert!(err.to_string().contains("b.png: cannot decode"), "{err}");
        let err = replay.grab().unwrap_err();
        assert!(
            err.to_string()
                .contains("8x4 px where the folder's first image is 6x4"),
            "{err}"
        );
    }
}
