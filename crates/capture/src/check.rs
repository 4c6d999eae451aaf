//! The on-the-spot check of a captured frame: is the laser on the calibration row, how bright,
//! how many samples clipped.

use laserprof_peak::{DetectorOptions, Method, detect};

use crate::CaptureError;
use crate::average::AveragedFrame;

/// What the calibration row of a frame shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaserCheck {
    /// The row looked at.
    pub row: u32,
    /// The laser's column (px, `gauss-fit`), `None` when no peak clears the row's noise
    /// threshold.
    pub location: Option<f64>,
    /// The laser's peak in the device's DN (8-bit DN for 8-bit frames).
    pub amplitude: Option<f64>,
    /// Samples of the row at full scale in at least one frame.
    pub clipped: usize,
}

/// Why a frame is refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// No laser peak on the row.
    NoLaser,
    /// More clipped samples than allowed.
    TooManyClipped {
        /// Clipped samples on the row.
        clipped: usize,
        /// The most allowed.
        allowed: usize,
    },
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NoLaser => f.write_str("no laser found on the calibration row"),
            Self::TooManyClipped { clipped, allowed } => write!(
                f,
                "{clipped} clipped samples on the calibration row (at most {allowed} allowed): \
                 lower the exposure or gain"
            ),
        }
    }
}

impl LaserCheck {
    /// Looks for the laser on `row` of `frame` (grey: the grey value; RGB: red, the
    /// laser's colour, as `laserprof-jig calibrate` reads it by default).
    ///
    /// # Errors
    ///
    /// [`CaptureError::Image`] (naming `name`) when the row is past the image.
    pub fn of(frame: &AveragedFrame, row: u32, name: &str) -> Result<Self, CaptureError> {
        let (profile, clipped) = frame.row(row, 0).ok_or_else(|| CaptureError::Image {
            path: name.into(),
            message: format!(
                "calibration row {row} is past the frame's {} rows",
                frame.height
            ),
        })?;
        let options = DetectorOptions {
            method: Method::GaussFit,
            saturation: Some(f64::from(u16::MAX)),
            ..DetectorOptions::default()
        };
        // The mean is finite by construction, so detection cannot fail on it; a failure
        // reads as "no laser".
        let peak = detect(&profile, &options)
            .ok()
            .and_then(|found| found.peaks.first().copied());
        let to_device_dn = if frame.input_bits == 8 {
            1.0 / 257.0
        } else {
            1.0
        };
        Ok(Self {
            row,
            location: peak.map(|p| p.location),
            amplitude: peak.map(|p| p.amplitude * to_device_dn),
            clipped: clipped.iter().filter(|&&c| c).count(),
        })
    }

    /// Why the frame should be refused, if it should: no laser, or more than
    /// `max_clipped` clipped samples.
    pub fn refusal(&self, max_clipped: usize) -> Option<Refusal> {
        if self.location.is_none() {
            Some(Refusal::NoLaser)
        } else if self.clipped > max_clipped {
            Some(Refusal::TooManyClipped {
                clipped: self.clipped,
                allowed: max_clipped,
            })
        } else {
            None
        }
    }
}

impl std::fmt::Display for LaserCheck {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self.location, self.amplitude) {
            (Some(location), Some(amplitude)) => write!(
                f,
                "row {}: laser at {location:.2} px, amplitude {amplitude:.1} DN, {} clipped",
                self.row, self.clipped
            ),
            _ => write!(f, "row {}: no laser, {} clipped", self.row, self.clipped),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::average::grab_average;
    use crate::sim_source::SimCamera;
    use crate::{FrameSource, SpecOption};

    fn sim(options: &[(&str, &str)]) -> SimCamera {
        let options: Vec<SpecOption> = options
            .iter()
            .map(|(k, v)| SpecOption {
                key: (*k).into(),
                value: (*v).into(),
            })
            .collect();
        SimCamera::new(&options, "sim").unwrap()
    }

    #[test]
    fn finds_the_laser_where_the_geometry_puts_it() {
        let mut camera = sim(&[]);
        camera.move_to(6.0).unwrap();
        let frame = grab_average(&mut camera, 2).unwrap();
        let check = LaserCheck::of(&frame, 384, "f").unwrap();
        let truth = camera.head().column_at_row(6.0, 384.0).unwrap();
        assert!(
            (check.location.unwrap() - truth).abs() < 0.2,
            "{check} vs {truth}"
        );
        assert!(
            (150.0..210.0).contains(&check.amplitude.unwrap()),
            "{check}"
        );
        assert_eq!(check.refusal(0), None);
    }

    #[test]
    fn refuses_a_frame_without_laser_or_with_a_saturated_line() {
        let mut dark = sim(&[("amplitude", "0")]);
        let check = LaserCheck::of(&grab_average(&mut dark, 1).unwrap(), 384, "f").unwrap();
        assert_eq!(check.refusal(5), Some(Refusal::NoLaser), "{check}");

        let mut bright = sim(&[("amplitude", "900")]);
        let check = LaserCheck::of(&grab_average(&mut bright, 1).unwrap(), 384, "f").unwrap();
        assert!(check.clipped > 3, "{check}");
        assert!(matches!(
            check.refusal(3),
            Some(Refusal::TooManyClipped { .. })
        ));
        assert!(LaserCheck::of(&grab_average(&mut bright, 1).unwrap(), 768, "f").is_err());
    }
}
