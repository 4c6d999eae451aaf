//! Encoders: quadrature decoding of sampled A/B channels, pulse-to-length conversion through a
//! gear train (dissertation Eq. 6.1 and 6.11) and cumulative axial distance per stop (dissertation
//! 7.1.1 step 1). The head's stepper, which sets the ring angles, is [`crate::stepper`].
//!
//! Conventions: a *pulse* is one cycle of one encoder track (the "pulses per revolution" of the
//! data sheet and of the dissertation's equations); a *count* is one edge seen by the 4x decoder,
//! so one pulse is four counts. Channel A leading channel B by 90 deg is the forward direction
//! (counts increase). Lengths are inches, angles radians.

use serde::{Deserialize, Serialize};

use crate::error::Error;

/// The quadrature state of the two channels in Gray order: 00, 10, 11, 01 (A high first, then B)
/// is the forward sequence.
fn gray_index(a: bool, b: bool) -> u8 {
    match (a, b) {
        (false, false) => 0,
        (true, false) => 1,
        (true, true) => 2,
        (false, true) => 3,
    }
}

/// The outcome of one sample pushed into a [`QuadratureDecoder`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QuadratureStep {
    /// Neither channel changed.
    Hold,
    /// One legal edge in the forward direction (+1 count).
    Forward,
    /// One legal edge in the reverse direction (-1 count).
    Reverse,
    /// Both channels changed between two samples: an edge was missed (sampling too slow or
    /// noise), so the direction is unknown and no count is made.
    Illegal,
}

/// Direction of travel over a decoded stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// Net counts are positive (A leads B).
    Forward,
    /// Net counts are negative (B leads A).
    Reverse,
    /// No net motion.
    Stationary,
}

/// The totals of a decoded stream.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct QuadratureCount {
    /// Net 4x counts: forward edges minus reverse edges.
    pub counts: i64,
    /// Legal forward edges.
    pub forward_edges: u64,
    /// Legal reverse edges.
    pub reverse_edges: u64,
    /// Sample indices at which both channels changed at once (illegal transitions). Each
    /// is a missed edge pair whose direction cannot be known, so the count may be off by up
    /// to two per entry.
    pub illegal_at: Vec<usize>,
}

impl QuadratureCount {
    /// The number of illegal transitions.
    pub fn illegal_transitions(&self) -> usize {
        self.illegal_at.len()
    }

    /// The net direction of travel.
    pub fn direction(&self) -> Direction {
        match self.counts.signum() {
            1 => Direction::Forward,
            -1 => Direction::Reverse,
            _ => Direction::Stationary,
        }
    }

    /// Net encoder pulses (cycles): counts / 4.
    pub fn pulses(&self) -> f64 {
        self.counts as f64 / 4.0
    }
}

/// A 4x quadrature decoder: every edge of either channel is one count.
#[derive(Debug, Clone)]
pub struct QuadratureDecoder {
    state: Option<u8>,
    total: QuadratureCount,
    samples: usize,
}

impl Default for QuadratureDecoder {
    fn default() -> Self {
        Self::new()
    }
}

impl QuadratureDecoder {
    /// A decoder that takes its initial state from the first sample.
    pub fn new() -> Self {
        Self {
            state: None,
            total: QuadratureCount::default(),
            samples: 0,
        }
    }

    /// Feeds one sample of channels A and B.
    pub fn push(&mut self, a: bool, b: bool) -> QuadratureStep {
        let next = gray_index(a, b);
        let index = self.samples;
        self.samples += 1;
        let Some(prev) = self.state.replace(next) else {
            return QuadratureStep::Hold;
        };
        match (next + 4 - prev) % 4 {
            0 => QuadratureStep::Hold,
            1 => {
                self.total.counts += 1;
                self.total.forward_edges += 1;
                QuadratureStep::Forward
            }
            3 => {
                self.total.counts -= 1;
                self.total.reverse_edges += 1;
                QuadratureStep::Reverse
            }
            _ => {
                self.total.illegal_at.push(index);
                QuadratureStep::Illegal
            }
        }
    }

    /// The totals so far.
    pub fn count(&self) -> &QuadratureCount {
        &self.total
    }

    /// Ends decoding and returns the totals.
    pub fn finish(self) -> QuadratureCount {
        self.total
    }
}

/// Decodes two sampled channels (one bool per sample and channel) with 4x decoding.
///
/// # Errors
/// [`Error::Config`] when the channels have different lengths.
pub fn decode_quadrature(a: &[bool], b: &[bool]) -> Result<QuadratureCount, Error> {
    if a.len() != b.len() {
        return Err(Error::Config {
            what: "quadrature channels".into(),
            message: format!(
                "channel A has {} samples and channel B {}; they must be sampled together",
                a.len(),
                b.len()
            ),
        });
    }
    let mut decoder = QuadratureDecoder::new();
    for (&sa, &sb) in a.iter().zip(b) {
        decoder.push(sa, sb);
    }
    Ok(decoder.finish())
}

/// Converts sampled voltages to logic levels: high when above `threshold_v` (TTL: 1.4 V).
pub fn logic_levels(volts: &[f64], threshold_v: f64) -> Vec<bool> {
    volts.iter().map(|&v| v > threshold_v).collect()
}

/// An encoder and the gear train between it and the measured length.
///
/// Length per encoder revolution = `output_revs_per_encoder_rev` x `inches_per_output_rev`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EncoderTrain {
    /// A name for reports (`"tactile-probe"`, `"axial-wheel"`, or the user's).
    pub name: String,
    /// Encoder pulses (cycles of one track) per encoder-shaft revolution.
    pub pulses_per_rev: f64,
    /// Revolutions of the output member per encoder-shaft revolution (the gear ratio).
    pub output_revs_per_encoder_rev: f64,
    /// Length travelled per revolution of the output member, inches.
    pub inches_per_output_rev: f64,
}

impl EncoderTrain {
    /// Seed Eq. 6.1, the tactile probe: a 192-pulse encoder with a 20-tooth, 48 diametral-pitch
    /// gear driving the rack 1:1, 5 pi/2304 in/pulse = 146.677196 pulses/in.
    pub fn tactile_probe_seed() -> Self {
        Self::rack_and_pinion("tactile-probe", 192.0, 20.0, 48.0)
    }

    /// Seed Eq. 6.11, the axial distance encoder: 900 pulses/rev on a 1.6 in wheel riding a
    /// 4.5 in robot wheel, 0.00558505 in/pulse = 179.049311 pulses/in.
    pub fn axial_wheel_seed() -> Self {
        Self::friction_wheel("axial-wheel", 900.0, 1.6, 4.5)
    }

    /// The named seed configurations: `tactile-probe` (Eq. 6.1) and `axial-wheel` (Eq. 6.11).
    ///
    /// # Errors
    /// [`Error::Config`] for any other name.
    pub fn named(name: &str) -> Result<Self, Error> {
        match name {
            "tactile-probe" => Ok(Self::tactile_probe_seed()),
            "axial-wheel" => Ok(Self::axial_wheel_seed()),
            other => Err(Error::Config {
                what: "encoder".into(),
                message: format!(
                    "unknown encoder '{other}': expected tactile-probe or axial-wheel"
                ),
            }),
        }
    }

    /// An encoder whose pinion (`teeth`, `diametral_pitch` teeth per inch of pitch diameter)
    /// drives a rack 1:1: pi x teeth / diametral_pitch inches per revolution.
    pub fn rack_and_pinion(
        name: &str,
        pulses_per_rev: f64,
        teeth: f64,
        diametral_pitch: f64,
    ) -> Self {
        Self {
            name: name.into(),
            pulses_per_rev,
            output_revs_per_encoder_rev: 1.0,
            inches_per_output_rev: std::f64::consts::PI * teeth / diametral_pitch,
        }
    }

    /// An encoder wheel of diameter `encoder_wheel_in` rolling on a wheel of diameter
    /// `driven_wheel_in` whose rolling gives the distance (the dissertation's axial encoder).
    pub fn friction_wheel(
        name: &str,
        pulses_per_rev: f64,
        encoder_wheel_in: f64,
        driven_wheel_in: f64,
    ) -> Self {
        Self {
            name: name.into(),
            pulses_per_rev,
            output_revs_per_encoder_rev: encoder_wheel_in / driven_wheel_in,
            inches_per_output_rev: std::f64::consts::PI * driven_wheel_in,
        }
    }

    /// Checks that every field is finite and positive.
    ///
    /// # Errors
    /// [`Error::Config`] naming the first bad field.
    pub fn validate(&self) -> Result<(), Error> {
        for (field, value) in [
            ("pulses_per_rev", self.pulses_per_rev),
            (
                "output_revs_per_encoder_rev",
                self.output_revs_per_encoder_rev,
            ),
            ("inches_per_output_rev", self.inches_per_output_rev),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(Error::Config {
                    what: format!("encoder '{}'", self.name),
                    message: format!("{field} = {value}: expected a finite positive number"),
                });
            }
        }
        Ok(())
    }

    /// Inches per encoder pulse.
    pub fn inches_per_pulse(&self) -> f64 {
        self.output_revs_per_encoder_rev * self.inches_per_output_rev / self.pulses_per_rev
    }

    /// Encoder pulses per inch.
    pub fn pulses_per_inch(&self) -> f64 {
        1.0 / self.inches_per_pulse()
    }

    /// The length of `pulses` pulses, inches.
    pub fn length_of_pulses(&self, pulses: f64) -> f64 {
        pulses * self.inches_per_pulse()
    }

    /// The length of a decoded stream (4 counts per pulse), inches, signed by direction.
    pub fn length_of(&self, count: &QuadratureCount) -> f64 {
        self.length_of_pulses(count.pulses())
    }
}

/// Cumulative axial distance of each stop from the per-stop increments logged by the axial
/// encoder (dissertation 7.1.1 step 1): `total[k] = start + sum(increments[0..=k])`.
pub fn cumulative_distances(start_in: f64, increments_in: &[f64]) -> Vec<f64> {
    increments_in
        .iter()
        .scan(start_in, |total, inc| {
            *total += inc;
            Some(*total)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A simulated A/B stream: `moves` is a list of +1/-1 edges; each state is held for
    /// 1..=`hold` samples.
    fn stream(moves: &[i8], hold: usize, rng: &mut ChaCha8Rng) -> (Vec<bool>, Vec<bool>) {
        const SEQ: [(bool, bool); 4] = [(false, false), (true, false), (true, true), (false, true)];
        let mut idx: i64 = 0;
        let (mut a, mut b) = (Vec::new(), Vec::new());
        let emit = |i: i64, a: &mut Vec<bool>, b: &mut Vec<bool>, n: usize| {
            let (sa, sb) = SEQ[i.rem_euclid(4) as usize];
            for _ in 0..n {
                a.push(sa);
                b.push(sb);
            }
        };
        emit(idx, &mut a, &mut b, 3);
        for &m in moves {
            idx += i64::from(m);
            let n = rng.random_range(1..=hold);
            emit(idx, &mut a, &mut b, n);
        }
        (a, b)
    }

    #[test]
    fn decoder_counts_a_known_stream_both_ways() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        // 1000 forward edges, 300 back, 50 forward: net 750.
        let moves: Vec<i8> = std::iter::repeat_n(1, 1000)
            .chain(std::iter::repeat_n(-1, 300))
            .chain(std::iter::repeat_n(1, 50))
            .collect();
        let (a, b) = stream(&moves, 5, &mut rng);
        let count = decode_quadrature(&a, &b).unwrap();
        assert_eq!(count.counts, 750);
        assert_eq!(count.forward_edges, 1050);
        assert_eq!(count.reverse_edges, 300);
        assert_eq!(count.illegal_transitions(), 0);
        assert_eq!(count.direction(), Direction::Forward);
        assert_eq!(count.pulses(), 187.5);
        // Swapping the channels reverses the direction.
        let back = decode_quadrature(&b, &a).unwrap();
        assert_eq!(back.counts, -750);
        assert_eq!(back.direction(), Direction::Reverse);
    }

    #[test]
    fn injected_illegal_transitions_are_counted_where_they_happen() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let moves = vec![1i8; 400];
        let (mut a, mut b) = stream(&moves, 4, &mut rng);
        // Drop a sample range so that a state is skipped: find forward edges and flip both
        // channels of one sample to jump two states ahead at chosen places.
        let mut injected = Vec::new();
        let mut i = 50;
        while i < a.len() - 1 && injected.len() < 5 {
            // A jump of two Gray states: both channels change at sample i.
            if a[i] == a[i - 1] && b[i] == b[i - 1] && a[i + 1] == a[i] && b[i + 1] == b[i] {
                a[i] = !a[i - 1];
                b[i] = !b[i - 1];
                a[i + 1] = a[i - 1];
                b[i + 1] = b[i - 1];
                injected.push(i);
                i += 150;
            } else {
                i += 1;
            }
        }
        assert_eq!(injected.len(), 5);
        let count = decode_quadrature(&a, &b).unwrap();
        // Each injection is an illegal jump out and an illegal jump back, and counts nothing.
        assert_eq!(count.illegal_transitions(), 10);
        for &at in &injected {
            assert!(count.illegal_at.contains(&at));
            assert!(count.illegal_at.contains(&(at + 1)));
        }
        assert_eq!(count.counts, 400);
    }

    #[test]
    fn mismatched_channels_are_an_error() {
        let err = decode_quadrature(&[true, false], &[true]).unwrap_err();
        assert!(err.to_string().contains("2 samples"));
    }

    #[test]
    fn seed_gear_trains_match_eq_6_1_and_6_11() {
        let tactile = EncoderTrain::tactile_probe_seed();
        assert!((tactile.pulses_per_inch() - 146.677196).abs() < 1e-6);
        assert!((tactile.inches_per_pulse() - 5.0 * std::f64::consts::PI / 2304.0).abs() < 1e-15);
        let axial = EncoderTrain::axial_wheel_seed();
        assert!((axial.pulses_per_inch() - 179.049311).abs() < 1e-6);
        assert!((axial.inches_per_pulse() - 0.00558505).abs() < 1e-8);
        assert_eq!(EncoderTrain::named("axial-wheel").unwrap(), axial);
        assert!(EncoderTrain::named("belt").is_err());
        // 4x counts: 4 x 179.049311 counts per inch.
        let count = QuadratureCount {
            counts: (4.0f64 * 179.049311 * 10.0).round() as i64,
            ..Default::default()
        };
        assert!((axial.length_of(&count) - 10.0).abs() < 2e-3);
        let mut bad = axial.clone();
        bad.pulses_per_rev = 0.0;
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("pulses_per_rev")
        );
    }

    #[test]
    fn decoded_axial_stream_gives_the_travelled_distance() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let axial = EncoderTrain::axial_wheel_seed();
        // 0.5 in of travel = 89.52 pulses = 358 counts.
        let counts = (0.5 * axial.pulses_per_inch() * 4.0).round() as usize;
        let (a, b) = stream(&vec![1; counts], 3, &mut rng);
        let decoded = decode_quadrature(&a, &b).unwrap();
        let travelled = axial.length_of(&decoded);
        assert!((travelled - 0.5).abs() <= axial.inches_per_pulse() / 4.0);
    }

    #[test]
    fn cumulative_distance_adds_increments() {
        let d = cumulative_distances(0.0, &[0.574, 0.5, 0.51]);
        assert_eq!(d.len(), 3);
        assert!((d[2] - 1.584).abs() < 1e-12);
        assert!(cumulative_distances(1.0, &[]).is_empty());
    }
}
