//! The peaks of one head's jig images: one [`JigPoint`] per usable image from laserprof-peak's
//! records, and why each other image was skipped.
//!
//! Rules: an image is used when its row has a peak (the first one kept by the selection; more
//! are warned about). All images must be read on the same row: the first usable image fixes it
//! (unless the caller fixed it), and an image whose centre row differs (another image size) is
//! skipped. Images with no peak or an error are skipped with the reason.

use std::path::Path;

use laserprof_peak::{PeakOptions, RowRecord, RowStatus, detect_batch};

use crate::JigError;
use crate::calibration::JigPoint;
use crate::jigset::MatchedImage;

/// The calibration points of one head's images and what was skipped.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct JigPeaks {
    /// One point per usable image, in the order the images were added.
    pub points: Vec<JigPoint>,
    /// Images skipped (no record, another row, no peak, an error).
    pub skipped: usize,
    /// The row every point was read on, once known.
    pub row: Option<usize>,
    /// Why each image was skipped, or what was odd about it; in order.
    pub warnings: Vec<String>,
}

impl JigPeaks {
    /// No points yet; `fixed_row` is the row asked for, `None` for each image's centre row.
    pub fn new(fixed_row: Option<usize>) -> Self {
        Self {
            row: fixed_row,
            ..Self::default()
        }
    }

    /// Adds one image's records (its one requested row) by the rules of the module doc.
    pub fn add(&mut self, image: &MatchedImage, records: &[RowRecord]) {
        let path = image.path.display();
        let Some(rec) = records.first() else {
            self.warnings.push(format!("{path}: no record; skipped"));
            self.skipped += 1;
            return;
        };
        match rec.status {
            RowStatus::Ok => {
                if self.row.is_none() {
                    self.row = rec.row;
                }
                if rec.row.is_some() && rec.row != self.row {
                    self.warnings.push(format!(
                        "{path}: centre row {:?} differs from {:?} (image size differs); skipped",
                        rec.row, self.row
                    ));
                    self.skipped += 1;
                    return;
                }
                if rec.peaks.len() > 1 {
                    self.warnings.push(format!(
                        "{path}: {} peaks kept by --select; using the first",
                        rec.peaks.len()
                    ));
                }
                self.points.push(JigPoint {
                    image: Some(image.name.clone()),
                    pixel: rec.peaks[0].location,
                    distance: image.distance,
                });
            }
            RowStatus::NoPeak => {
                self.warnings.push(format!(
                    "{path}: no peak on row {} ({} found before selection); skipped",
                    rec.row.map_or("?".into(), |r| r.to_string()),
                    rec.peaks_found
                ));
                self.skipped += 1;
            }
            RowStatus::Error => {
                self.warnings
                    .push(format!("{}; skipped", rec.message.trim()));
                self.skipped += 1;
            }
        }
    }

    /// The width of the images the points came from (the first whose header can be read), which
    /// fixes the `pinhole1d` distortion centre.
    pub fn image_width(&self, images: &[MatchedImage]) -> Option<u32> {
        self.points
            .iter()
            .filter_map(|p| {
                images
                    .iter()
                    .find(|m| p.image.as_deref() == Some(m.name.as_str()))
            })
            .find_map(|m| image::image_dimensions(&m.path).ok())
            .map(|(w, _)| w)
    }
}

/// Detects the peak of every image (laserprof-peak, `jobs` threads, 0 for one per core) and
/// collects them by the rules of the module doc; `on_image` is called once per image done.
///
/// # Errors
/// [`JigError::Peak`] when the worker threads cannot start.
pub fn detect_jig_peaks(
    images: &[MatchedImage],
    options: &PeakOptions,
    jobs: usize,
    fixed_row: Option<usize>,
    mut on_image: impl FnMut(),
) -> Result<JigPeaks, JigError> {
    let paths: Vec<&Path> = images.iter().map(|m| m.path.as_path()).collect();
    let mut peaks = JigPeaks::new(fixed_row);
    detect_batch(&paths, options, jobs, |i, records| {
        on_image();
        peaks.add(&images[i], &records);
        Ok::<(), JigError>(())
    })?;
    Ok(peaks)
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use laserprof_peak::Peak;

    use super::*;

    fn image(name: &str, distance: f64) -> MatchedImage {
        MatchedImage {
            path: PathBuf::from(format!("jig/{name}.png")),
            name: name.into(),
            distance,
        }
    }

    fn record(row: Option<usize>, status: RowStatus, locations: &[f64]) -> RowRecord {
        RowRecord {
            path: PathBuf::new(),
            row,
            status,
            peaks: locations
                .iter()
                .map(|&location| Peak {
                    location,
                    amplitude: 1.0,
                    second_derivative: -1.0,
                })
                .collect(),
            peaks_found: locations.len(),
            width_used: None,
            threshold: None,
            message: if status == RowStatus::Error {
                "jig/c.png: cannot read\n".into()
            } else {
                String::new()
            },
        }
    }

    #[test]
    fn the_first_row_fixes_the_row_and_every_skip_says_why() {
        let mut peaks = JigPeaks::new(None);
        peaks.add(
            &image("a", 4.5),
            &[record(Some(384), RowStatus::Ok, &[400.0, 700.0])],
        );
        peaks.add(
            &image("b", 4.6),
            &[record(Some(240), RowStatus::Ok, &[410.0])],
        );
        peaks.add(&image("c", 4.7), &[record(None, RowStatus::Error, &[])]);
        peaks.add(
            &image("d", 4.8),
            &[record(Some(384), RowStatus::NoPeak, &[])],
        );
        peaks.add(&image("e", 4.9), &[]);
        peaks.add(
            &image("f", 5.0),
            &[record(Some(384), RowStatus::Ok, &[420.0])],
        );
        assert_eq!(peaks.row, Some(384));
        assert_eq!(peaks.skipped, 4);
        let used: Vec<(f64, f64)> = peaks.points.iter().map(|p| (p.pixel, p.distance)).collect();
        assert_eq!(used, vec![(400.0, 4.5), (420.0, 5.0)]);
        assert_eq!(
            peaks.warnings,
            vec![
                "jig/a.png: 2 peaks kept by --select; using the first",
                "jig/b.png: centre row Some(240) differs from Some(384) (image size differs); skipped",
                "jig/c.png: cannot read; skipped",
                "jig/d.png: no peak on row 384 (0 found before selection); skipped",
                "jig/e.png: no record; skipped",
            ]
        );
    }

    #[test]
    fn a_fixed_row_is_kept() {
        let mut peaks = JigPeaks::new(Some(100));
        peaks.add(
            &image("a", 4.5),
            &[record(Some(384), RowStatus::Ok, &[400.0])],
        );
        assert_eq!((peaks.row, peaks.skipped), (Some(100), 1));
        assert!(peaks.points.is_empty());
    }
}
