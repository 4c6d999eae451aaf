//! Which model to fit, as given on a command line: `poly:N`, `pinhole1d`, `pinhole1d:N`, `auto`.

use std::fmt;
use std::ops::RangeInclusive;
use std::str::FromStr;

use crate::JigError;

/// The polynomial degrees `poly:N` may have (on a command line and in a model file).
pub(crate) const POLY_DEGREES: RangeInclusive<usize> = 1..=9;
/// The numbers of distortion terms `pinhole1d:N` may have.
pub(crate) const PINHOLE1D_TERMS: RangeInclusive<usize> = 0..=3;

/// Which model to fit, as given on a command line: `poly:N`, `pinhole1d`, `pinhole1d:N`, `auto`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelSpec {
    /// Polynomial of this degree in the pixel (1..=9); the dissertation used 3.
    Poly(usize),
    /// The 1-D pinhole model with this many distortion terms (0..=3).
    Pinhole1d(usize),
    /// Choose among `poly:1..=5` and `pinhole1d:0..=2` by leave-one-out RMSE and BIC.
    Auto,
}

impl ModelSpec {
    /// The candidates [`ModelSpec::Auto`] chooses among.
    pub fn auto_candidates() -> Vec<ModelSpec> {
        let mut v: Vec<ModelSpec> = (1..=5).map(ModelSpec::Poly).collect();
        v.extend((0..=2).map(ModelSpec::Pinhole1d));
        v
    }
}

impl fmt::Display for ModelSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Poly(n) => write!(f, "poly:{n}"),
            Self::Pinhole1d(0) => write!(f, "pinhole1d"),
            Self::Pinhole1d(n) => write!(f, "pinhole1d:{n}"),
            Self::Auto => write!(f, "auto"),
        }
    }
}

impl FromStr for ModelSpec {
    type Err = JigError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim().to_ascii_lowercase();
        let bad = || JigError::ModelSpec(s.to_string());
        match t.as_str() {
            "auto" => Ok(Self::Auto),
            "pinhole1d" => Ok(Self::Pinhole1d(0)),
            "poly" | "cubic" => Ok(Self::Poly(3)),
            _ => {
                let (kind, n) = t.split_once(':').ok_or_else(bad)?;
                let n: usize = n.parse().map_err(|_| bad())?;
                match kind {
                    "poly" if POLY_DEGREES.contains(&n) => Ok(Self::Poly(n)),
                    "pinhole1d" if PINHOLE1D_TERMS.contains(&n) => Ok(Self::Pinhole1d(n)),
                    _ => Err(bad()),
                }
            }
        }
    }
}
