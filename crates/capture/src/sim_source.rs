//! The simulated camera (`sim:`): the jig image of a known head, rendered by laserprof-sim at
//! the distance asked for, with fresh sensor noise on every frame.
//!
//! The laser light at a distance (beam, speckle, crosstalk, background) is rendered once, when
//! the target moves there, with laserprof-sim's jig renderer; speckle is a property of the
//! target, so it stays the same from frame to frame, as on a real bench. Every frame then adds
//! its own read noise and shot noise (variance `read_noise^2 + shot_gain * signal`, in 8-bit
//! DN), drawn from a ChaCha8 stream keyed by the seed, the frame's number and the row: the same
//! settings give the same frames on every machine, and averaging N frames divides the noise by
//! sqrt(N).
//!
//! # Keys
//!
//! `sim:key=value,...`; every key is optional. The defaults are the front head and the image
//! look of the shipped `calib-data/jig` set (`laserprof-sim jig`'s defaults with read noise 1.2).
//!
//! | key | meaning | default | range |
//! |---|---|---|---|
//! | `head` | the built-in head, `front` or `rear` (`laserprof_sim::jig::seed_like_heads`) | `front` | |
//! | `distance` | where the target starts, inches (a jig session moves it) | `5.875` | 0.5 ..= 50 |
//! | `seed` | seed of every random stream | `2026` | any whole number |
//! | `layout` | `rgb` (a colour camera) or `grey` (a mono camera: the red channel) | `rgb` | |
//! | `bits` | sample depth, `8` or `16` (16-bit samples are the 8-bit DN x 257) | `8` | |
//! | `sigma` | beam standard deviation across the line, px | `2.2` | 0.3 ..= 50 |
//! | `amplitude` | beam peak, 8-bit DN | `180` | 0 ..= 10000 |
//! | `background` | ambient level, 8-bit DN | `12` | 0 ..= 255 |
//! | `read_noise` | read noise standard deviation, 8-bit DN | `1.2` | 0 ..= 100 |
//! | `shot_gain` | shot noise, DN per photo-electron | `0.25` | 0 ..= 10 |
//! | `speckle` | speckle contrast on the laser light | `0.04` | 0 ..= 1 |
//! | `crosstalk` | red light reaching green and blue, fraction | `0.12` | 0 ..= 1 |
//! | `fail_after` | after this many frames every grab fails as if the camera were unplugged | never | any whole number |

use std::time::Duration;

use laserprof_sim::jig::{JigHead, JigSet, seed_like_heads};
use laserprof_sim::stripes::StripeStyle;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

use crate::{CaptureError, Frame, FrameSource, PixelLayout, Samples, SourceInfo, SpecOption};

/// Full scale of the rendered light, 8-bit DN.
const FULL_SCALE_DN: f64 = 255.0;
/// The simulated camera's frame rate, for its timestamps.
const FRAMES_PER_SECOND: f64 = 30.0;
/// The device name the simulated camera reports.
const DEVICE: &str = "simulated camera";

/// The simulated camera; see the module documentation for its keys and noise.
#[derive(Debug)]
pub struct SimCamera {
    info: SourceInfo,
    head: JigHead,
    /// The look of the image without sensor noise (that is added per frame).
    style: StripeStyle,
    read_noise: f64,
    shot_gain: f64,
    seed: u64,
    layout: PixelLayout,
    bits: u8,
    distance: f64,
    /// The light at `distance` in DN, `layout` channels per pixel; rendered on first use.
    light: Option<Vec<f64>>,
    grabbed: u64,
    fail_after: Option<u64>,
}

impl SimCamera {
    /// The simulated camera of a `sim:` source's settings; `spec` (the source text) names it
    /// in errors and in its [`SourceInfo`].
    ///
    /// # Errors
    ///
    /// [`CaptureError::Spec`] for an unknown key or a value out of its range.
    pub fn new(options: &[SpecOption], spec: &str) -> Result<Self, CaptureError> {
        let bad = |message: String| CaptureError::Spec {
            spec: spec.to_owned(),
            message,
        };
        let mut head_name = "front".to_owned();
        let mut distance = 5.875;
        let mut seed = 2026;
        let mut layout = PixelLayout::Rgb;
        let mut bits = 8;
        let mut read_noise = 1.2;
        let mut shot_gain = 0.25;
        let mut crosstalk = 0.12;
        let mut fail_after = None;
        let mut style = StripeStyle {
            sigma_px: 2.2,
            amplitude: 180.0,
            background: 12.0,
            speckle_contrast: 0.04,
            full_scale: FULL_SCALE_DN,
            ..StripeStyle::default()
        };
        for option in options {
            match option.key.as_str() {
                "head" => head_name.clone_from(&option.value),
                "distance" => distance = option.number(spec, 0.5..=50.0)?,
                "seed" => seed = option.whole(spec, 0..=u64::MAX)?,
                "layout" => {
                    layout = match option.value.as_str() {
                        "rgb" => PixelLayout::Rgb,
                        "grey" | "gray" => PixelLayout::Grey,
                        other => return Err(bad(format!("layout={other}: expected rgb or grey"))),
                    }
                }
                "bits" => {
                    bits = match option.value.as_str() {
                        "8" => 8,
                        "16" => 16,
                        other => return Err(bad(format!("bits={other}: expected 8 or 16"))),
                    }
                }
                "sigma" => style.sigma_px = option.number(spec, 0.3..=50.0)?,
                "amplitude" => style.amplitude = option.number(spec, 0.0..=10_000.0)?,
                "background" => style.background = option.number(spec, 0.0..=FULL_SCALE_DN)?,
                "read_noise" => read_noise = option.number(spec, 0.0..=100.0)?,
                "shot_gain" => shot_gain = option.number(spec, 0.0..=10.0)?,
                "speckle" => style.speckle_contrast = option.number(spec, 0.0..=1.0)?,
                "crosstalk" => crosstalk = option.number(spec, 0.0..=1.0)?,
                "fail_after" => fail_after = Some(option.whole(spec, 0..=u64::MAX)?),
                other => {
                    return Err(bad(format!(
                        "unknown key `{other}`: the keys are head, distance, seed, layout, bits, \
                         sigma, amplitude, background, read_noise, shot_gain, speckle, crosstalk, \
                         fail_after"
                    )));
                }
            }
        }
        style.crosstalk_green = crosstalk;
        style.crosstalk_blue = crosstalk;
        let head = seed_like_heads()
            .map_err(|e| bad(e.to_string()))?
            .into_iter()
            .find(|h| h.name == head_name)
            .ok_or_else(|| {
                bad(format!(
                    "head={head_name}: the built-in heads are front, rear"
                ))
            })?;
        let k = &head.camera.intrinsics;
        let format = match (layout, bits) {
            (PixelLayout::Grey, 8) => "GREY",
            (PixelLayout::Grey, _) => "Y16",
            (PixelLayout::Rgb, 8) => "RGB3",
            (PixelLayout::Rgb, _) => "RGB48",
        };
        let info = SourceInfo {
            source: spec.to_owned(),
            device: format!("{DEVICE} (head {})", head.name),
            format: format.to_owned(),
            width: k.width,
            height: k.height,
            exposure_us: None,
            gain: None,
        };
        Ok(Self {
            info,
            head,
            style,
            read_noise,
            shot_gain,
            seed,
            layout,
            bits,
            distance,
            light: None,
            grabbed: 0,
            fail_after,
        })
    }

    /// The head the camera belongs to.
    pub fn head(&self) -> &JigHead {
        &self.head
    }

    /// Where the target is, inches.
    pub fn distance(&self) -> f64 {
        self.distance
    }

    /// Renders the light at the current distance (speckle keyed by the seed and the distance).
    fn render_light(&self) -> Result<Vec<f64>, CaptureError> {
        let set = JigSet {
            head: self.head.clone(),
            distances: vec![self.distance],
            caliper_sd: 0.0,
            caliper_resolution: 0.0,
            style: self.style.clone(),
            reflection_images: Vec::new(),
            seed: self.seed ^ self.distance.to_bits().rotate_left(17),
        };
        let image = set.render(0).map_err(|e| CaptureError::Device {
            device: self.info.device.clone(),
            message: format!("cannot render the target at {} in: {e}", self.distance),
        })?;
        let rgb = image.raster.as_slice();
        Ok(match self.layout {
            PixelLayout::Rgb => rgb.to_vec(),
            PixelLayout::Grey => rgb.iter().step_by(3).copied().collect(),
        })
    }
}

/// The ChaCha8 stream of one row of one frame: the seed, the frame and the row make the key, so
/// rows can be drawn in any order (in parallel) and give the same frame.
fn row_rng(seed: u64, frame: u64, row: usize) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&frame.to_le_bytes());
    key[16..24].copy_from_slice(&(row as u64).to_le_bytes());
    key[24..].copy_from_slice(b"simframe");
    ChaCha8Rng::from_seed(key)
}

impl FrameSource for SimCamera {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn grab(&mut self) -> Result<Frame, CaptureError> {
        if self.fail_after.is_some_and(|k| self.grabbed >= k) {
            return Err(CaptureError::Disconnected {
                device: self.info.device.clone(),
            });
        }
        if self.light.is_none() {
            self.light = Some(self.render_light()?);
        }
        let light = self.light.as_deref().unwrap_or_default();
        let frame_number = self.grabbed;
        self.grabbed += 1;
        let row_len = self.info.width as usize * self.layout.channels();
        let (read_variance, shot_gain, seed) =
            (self.read_noise * self.read_noise, self.shot_gain, self.seed);
        let noisy = |row: usize, values: &mut dyn FnMut(usize, f64)| {
            let mut rng = row_rng(seed, frame_number, row);
            for (i, &signal) in light[row * row_len..(row + 1) * row_len].iter().enumerate() {
                let z: f64 = StandardNormal.sample(&mut rng);
                let sigma = (read_variance + shot_gain * signal.max(0.0)).sqrt();
                values(i, (signal + sigma * z).clamp(0.0, FULL_SCALE_DN));
            }
        };
        let samples = if self.bits == 8 {
            let mut out = vec![0u8; light.len()];
            out.par_chunks_mut(row_len)
                .enumerate()
                .for_each(|(row, out)| {
                    noisy(row, &mut |i, dn| out[i] = dn.round() as u8);
                });
            Samples::U8(out)
        } else {
            let mut out = vec![0u16; light.len()];
            out.par_chunks_mut(row_len)
                .enumerate()
                .for_each(|(row, out)| {
                    noisy(row, &mut |i, dn| out[i] = (dn * 257.0).round() as u16);
                });
            Samples::U16(out)
        };
        Ok(Frame {
            width: self.info.width,
            height: self.info.height,
            layout: self.layout,
            samples,
            sequence: Some(frame_number),
            timestamp: Some(Duration::from_secs_f64(
                frame_number as f64 / FRAMES_PER_SECOND,
            )),
        })
    }

    /// Moves the target and renders its light there.
    ///
    /// # Errors
    ///
    /// [`CaptureError::Device`] when the distance is not finite or the laser line at it falls
    /// outside the image.
    fn move_to(&mut self, distance_in: f64) -> Result<(), CaptureError> {
        if !(distance_in.is_finite() && distance_in > 0.0) {
            return Err(CaptureError::Device {
                device: self.info.device.clone(),
                message: format!("cannot move the target to {distance_in} in"),
            });
        }
        if distance_in != self.distance || self.light.is_none() {
            self.distance = distance_in;
            self.light = Some(self.render_light()?);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SourceSpec;

    fn camera(text: &str) -> SimCamera {
        let SourceSpec::Sim { options } = SourceSpec::parse(text).unwrap() else {
            panic!("{text} is not a sim source")
        };
        SimCamera::new(&options, text).unwrap()
    }

    fn row_of(frame: &Frame, row: usize) -> Vec<f64> {
        let width = frame.width as usize * frame.layout.channels();
        match &frame.samples {
            Samples::U8(v) => v[row * width..(row + 1) * width]
                .iter()
                .map(|&x| f64::from(x))
                .collect(),
            Samples::U16(v) => v[row * width..(row + 1) * width]
                .iter()
                .map(|&x| f64::from(x))
                .collect(),
        }
    }

    #[test]
    fn the_laser_sits_where_the_head_geometry_puts_it() {
        let mut sim = camera("sim:layout=grey,read_noise=0,shot_gain=0,speckle=0");
        for distance in [4.5, 7.25] {
            sim.move_to(distance).unwrap();
            let frame = sim.grab().unwrap();
            assert!(frame.is_consistent());
            let row = row_of(&frame, 384);
            let brightest = row
                .iter()
                .enumerate()
                .max_by(|a, b| a.1.total_cmp(b.1))
                .unwrap()
                .0 as f64;
            let truth = sim.head().column_at_row(distance, 384.0).unwrap();
            assert!(
                (brightest - truth).abs() <= 1.0,
                "{distance}: {brightest} vs {truth}"
            );
        }
    }

    #[test]
    fn frames_differ_by_their_noise_and_repeat_with_the_seed() {
        let mut a = camera("sim:seed=7");
        let mut b = camera("sim:seed=7");
        let (a0, a1) = (a.grab().unwrap(), a.grab().unwrap());
        assert_eq!(a0, b.grab().unwrap());
        assert_ne!(a0.samples, a1.samples);
        assert_eq!((a0.sequence, a1.sequence), (Some(0), Some(1)));
        let mut other_seed = camera("sim:seed=8");
        assert_ne!(a0.samples, other_seed.grab().unwrap().samples);
    }

    #[test]
    fn sixteen_bit_frames_carry_the_same_light_on_a_finer_scale() {
        let mut eight = camera("sim:layout=grey,read_noise=0,shot_gain=0");
        let mut sixteen = camera("sim:layout=grey,bits=16,read_noise=0,shot_gain=0");
        let (e, s) = (eight.grab().unwrap(), sixteen.grab().unwrap());
        assert_eq!(sixteen.info().format, "Y16");
        for (x, y) in row_of(&e, 384).iter().zip(row_of(&s, 384)) {
            assert!((x * 257.0 - y).abs() <= 129.0, "{x} vs {y}");
        }
    }

    #[test]
    fn a_camera_that_fails_after_k_frames_reports_a_disconnection() {
        let mut sim = camera("sim:fail_after=2");
        assert!(sim.grab().is_ok() && sim.grab().is_ok());
        let err = sim.grab().unwrap_err();
        assert!(matches!(err, CaptureError::Disconnected { .. }), "{err}");
        assert!(err.to_string().contains("disconnected"));
    }

    #[test]
    fn bad_keys_and_values_are_named_with_their_range() {
        for (text, needle) in [
            ("sim:colour=red", "unknown key `colour`"),
            (
                "sim:distance=-3",
                "distance=-3 is not a number in 0.5 ..= 50",
            ),
            ("sim:head=middle", "the built-in heads are front, rear"),
            ("sim:bits=12", "expected 8 or 16"),
        ] {
            let SourceSpec::Sim { options } = SourceSpec::parse(text).unwrap() else {
                panic!()
            };
            let message = SimCamera::new(&options, text).unwrap_err().to_string();
            assert!(message.contains(needle), "{message}");
        }
        let mut sim = camera("sim");
        assert!(sim.move_to(f64::NAN).is_err());
        assert!(
            sim.move_to(40.0).is_err(),
            "a line outside the image must be refused"
        );
    }
}
