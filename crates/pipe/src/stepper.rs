//! The stepper that turns a head: driver steps to ring angle (dissertation 6.1.7: half-step mode,
//! 200 measurements per revolution of a 1.8 deg motor). Angles are radians.

use serde::{Deserialize, Serialize};

use crate::error::Error;

/// Stepping mode of a stepper driver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepMode {
    /// One pulse is one full step.
    Full,
    /// One pulse is half a step (the dissertation's mode).
    Half,
}

impl StepMode {
    /// Driver pulses per full step.
    pub fn pulses_per_full_step(self) -> u32 {
        match self {
            Self::Full => 1,
            Self::Half => 2,
        }
    }
}

/// The stepper motor that turns a head, and how many measurements it makes per revolution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct StepperConfig {
    /// Full steps per motor revolution (200 for the dissertation's 1.8 deg 57BYG084).
    pub full_steps_per_rev: u32,
    /// Driver stepping mode.
    pub mode: StepMode,
    /// Angular stops per revolution ("ring resolution", 200 in the seed).
    pub stops_per_rev: u32,
}

impl StepperConfig {
    /// The dissertation's setting (6.1.7 step 11): a 200-step motor in half-step mode, 200 angular
    /// stops per revolution, so 2 half-steps (1.8 deg) per angular stop.
    pub fn seed() -> Self {
        Self {
            full_steps_per_rev: 200,
            mode: StepMode::Half,
            stops_per_rev: 200,
        }
    }

    /// Driver pulses per motor revolution.
    pub fn pulses_per_rev(&self) -> u32 {
        self.full_steps_per_rev * self.mode.pulses_per_full_step()
    }

    /// Driver pulses between two angular stops.
    ///
    /// # Errors
    /// [`Error::Config`] when a count is zero or the stops do not divide a revolution's pulses
    /// evenly (the ring would not close).
    pub fn pulses_per_stop(&self) -> Result<u32, Error> {
        let pulses = self.pulses_per_rev();
        if self.stops_per_rev == 0 || pulses == 0 || !pulses.is_multiple_of(self.stops_per_rev) {
            return Err(Error::Config {
                what: "stepper".into(),
                message: format!(
                    "{} stops per revolution do not divide {pulses} driver pulses per revolution",
                    self.stops_per_rev
                ),
            });
        }
        Ok(pulses / self.stops_per_rev)
    }

    /// The head angle after `pulses` driver pulses from the start, radians.
    pub fn angle_of_pulses(&self, pulses: i64) -> f64 {
        pulses as f64 * std::f64::consts::TAU / f64::from(self.pulses_per_rev())
    }

    /// The head angle of angular stop `stop` (0-based), radians, in [0, 2 pi) for stops within
    /// one revolution.
    ///
    /// # Errors
    /// As [`StepperConfig::pulses_per_stop`].
    pub fn angle_of_stop(&self, stop: u32) -> Result<f64, Error> {
        let per_stop = self.pulses_per_stop()?;
        Ok(self.angle_of_pulses(i64::from(stop) * i64::from(per_stop)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn stepper_angles_follow_the_seed_half_step_setting() {
        let s = StepperConfig::seed();
        assert_eq!(s.pulses_per_rev(), 400);
        assert_eq!(s.pulses_per_stop().unwrap(), 2);
        assert!((s.angle_of_stop(1).unwrap().to_degrees() - 1.8).abs() < 1e-12);
        assert!((s.angle_of_stop(100).unwrap().to_degrees() - 180.0).abs() < 1e-12);
        let odd = StepperConfig {
            stops_per_rev: 300,
            ..s
        };
        assert!(odd.pulses_per_stop().is_err());
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let k: u32 = rng.random_range(0..200);
        assert!(
            (s.angle_of_stop(k).unwrap() - f64::from(k) * std::f64::consts::TAU / 200.0).abs()
                < 1e-12
        );
    }
}
