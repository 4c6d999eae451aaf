//! The length unit of a model's distances.

use std::fmt;

use serde::{Deserialize, Serialize};

/// The length unit of a model's distances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Unit {
    /// Inches (the default, as in the dissertation).
    #[default]
    #[serde(rename = "in")]
    In,
    /// Millimetres.
    #[serde(rename = "mm")]
    Mm,
}

impl Unit {
    /// The unit as written in files (`in`, `mm`).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::In => "in",
            Self::Mm => "mm",
        }
    }

    /// How many of this unit make one inch.
    pub fn per_inch(self) -> f64 {
        match self {
            Self::In => 1.0,
            Self::Mm => 25.4,
        }
    }
}

impl fmt::Display for Unit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}
