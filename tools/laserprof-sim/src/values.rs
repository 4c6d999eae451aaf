//! Values of the `stripes` flags: intervals, image sizes, row bands and checked numbers.

use laserprof_cli::args::finite;

/// A closed interval `LO:HI`, or a single value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl std::str::FromStr for Interval {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let number = |t: &str| {
            finite(t).map_err(|_| format!("'{s}': expected a number or LO:HI, like -0.05:0.05"))
        };
        let (lo, hi) = match s.split_once(':') {
            Some((a, b)) => (number(a)?, number(b)?),
            None => {
                let x = number(s)?;
                (x, x)
            }
        };
        if hi < lo {
            return Err(format!("'{s}': LO must not exceed HI"));
        }
        Ok(Self { lo, hi })
    }
}

/// The largest image side accepted, in pixels.
pub const MAX_IMAGE_SIDE: usize = 100_000;

/// An image size `WIDTHxHEIGHT`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Size {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
}

impl std::str::FromStr for Size {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let parsed = s
            .split_once(['x', 'X'])
            .and_then(|(w, h)| Some((w.trim().parse().ok()?, h.trim().parse().ok()?)));
        match parsed {
            Some((width, height))
                if (1..=MAX_IMAGE_SIDE).contains(&width)
                    && (1..=MAX_IMAGE_SIDE).contains(&height) =>
            {
                Ok(Self { width, height })
            }
            _ => Err(format!(
                "'{s}': expected WIDTHxHEIGHT in pixels, each 1 to {MAX_IMAGE_SIDE}, like 1024x768"
            )),
        }
    }
}

/// Row band `A:B` (rows A to B-1).
pub fn parse_rows(s: &str) -> Result<(usize, usize), String> {
    let parsed = s
        .split_once(':')
        .and_then(|(a, b)| Some((a.trim().parse().ok()?, b.trim().parse().ok()?)));
    match parsed {
        Some((a, b)) if a <= b => Ok((a, b)),
        _ => Err(format!("'{s}': expected FIRST:END rows, like 256:512")),
    }
}
