//! Value parsers for numeric flags, shared by every tool: each refuses a value outside its
//! range with a message that states the range, so that no flag reaches a library as NaN, a
//! negative count or a number large enough to wrap or run for hours.
//!
//! ```
//! use clap::Parser;
//!
//! #[derive(Debug, Parser)]
//! struct Cli {
//!     #[arg(long, value_parser = laserprof_cli::args::finite)]
//!     threshold: f64,
//!     #[arg(long, value_parser = laserprof_cli::args::usize_in(1..=100))]
//!     count: usize,
//! }
//! assert!(Cli::try_parse_from(["t", "--threshold", "2.5", "--count", "7"]).is_ok());
//! let err = Cli::try_parse_from(["t", "--threshold", "NaN", "--count", "7"]).unwrap_err();
//! assert!(err.to_string().contains("finite"));
//! let err = Cli::try_parse_from(["t", "--threshold", "1", "--count", "0"]).unwrap_err();
//! assert!(err.to_string().contains("1..=100"));
//! ```

use std::ops::RangeInclusive;

use clap::builder::RangedU64ValueParser;

/// The largest `--jobs` accepted at all; above 4 x the cores it is capped with a warning.
pub const MAX_JOBS: usize = 4096;

/// How many worker threads per core `--jobs` may ask for before it is capped.
const JOBS_PER_CORE_CAP: usize = 4;

/// An integer flag in `range` (clap's message names the range: `0 is not in 1..=100`).
pub fn usize_in(range: RangeInclusive<usize>) -> RangedU64ValueParser<usize> {
    RangedU64ValueParser::<usize>::new().range(*range.start() as u64..=*range.end() as u64)
}

fn number(s: &str) -> Result<f64, String> {
    s.trim()
        .parse::<f64>()
        .map_err(|_| format!("'{s}' is not a number"))
}

/// A finite number (not NaN or an infinity).
///
/// # Errors
/// A message naming the value, for clap to show.
pub fn finite(s: &str) -> Result<f64, String> {
    let x = number(s)?;
    if x.is_finite() {
        Ok(x)
    } else {
        Err(format!("'{s}': expected a finite number"))
    }
}

/// A finite number >= 0.
///
/// # Errors
/// A message naming the value and the range.
pub fn non_negative(s: &str) -> Result<f64, String> {
    finite(s)
        .ok()
        .filter(|&x| x >= 0.0)
        .ok_or_else(|| format!("'{s}': expected a finite number >= 0"))
}

/// A finite number > 0.
///
/// # Errors
/// A message naming the value and the range.
pub fn positive(s: &str) -> Result<f64, String> {
    finite(s)
        .ok()
        .filter(|&x| x > 0.0)
        .ok_or_else(|| format!("'{s}': expected a finite number > 0"))
}

/// A probability strictly between 0 and 1 (a confidence level or a coverage).
///
/// # Errors
/// A message naming the value and the range.
pub fn open_unit(s: &str) -> Result<f64, String> {
    finite(s)
        .ok()
        .filter(|&x| x > 0.0 && x < 1.0)
        .ok_or_else(|| format!("'{s}': expected a number in the open range (0, 1), like 0.95"))
}

/// A finite number in `range` (inclusive), for a flag whose meaningful values are bounded.
pub fn f64_in(
    range: RangeInclusive<f64>,
) -> impl Fn(&str) -> Result<f64, String> + Clone + Send + Sync + 'static {
    move |s: &str| {
        finite(s).ok().filter(|x| range.contains(x)).ok_or_else(|| {
            format!(
                "'{s}': expected a number from {} to {}",
                range.start(),
                range.end()
            )
        })
    }
}

/// `--jobs N`: 0 (one worker per core) up to [`MAX_JOBS`]; more than 4 workers per core is
/// capped there, with a warning on stderr, since extra threads only add overhead.
///
/// # Errors
/// A message naming the value and the range.
pub fn jobs(s: &str) -> Result<usize, String> {
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    let n: usize = s
        .trim()
        .parse()
        .ok()
        .filter(|&n| n <= MAX_JOBS)
        .ok_or_else(|| {
            format!(
                "'{s}': expected a number of worker threads from 0 (one per core) to {MAX_JOBS}"
            )
        })?;
    Ok(capped_jobs(n, cores))
}

/// `n` workers, at most [`JOBS_PER_CORE_CAP`] per core (0 stays 0: one per core).
fn capped_jobs(n: usize, cores: usize) -> usize {
    let cap = JOBS_PER_CORE_CAP * cores;
    if n > cap {
        eprintln!(
            "warning: --jobs {n} capped at {cap} ({JOBS_PER_CORE_CAP} per core, {cores} cores)"
        );
        cap
    } else {
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_outside_their_range_are_refused_with_it() {
        assert_eq!(finite(" -2.5 "), Ok(-2.5));
        for bad in ["NaN", "inf", "-inf", "x", ""] {
            assert!(finite(bad).is_err(), "{bad}");
        }
        assert!(non_negative("-1").unwrap_err().contains(">= 0"));
        assert_eq!(non_negative("0"), Ok(0.0));
        assert!(positive("0").unwrap_err().contains("> 0"));
        assert!(open_unit("1").unwrap_err().contains("(0, 1)"));
        assert_eq!(open_unit("0.95"), Ok(0.95));
        let angle = f64_in(-90.0..=90.0);
        assert_eq!(angle("90"), Ok(90.0));
        assert!(angle("90.5").unwrap_err().contains("-90 to 90"));
    }

    #[test]
    fn jobs_are_bounded_and_capped_per_core() {
        assert!(jobs("-1").is_err());
        assert!(
            jobs(&(MAX_JOBS + 1).to_string())
                .unwrap_err()
                .contains("0 (one per core) to 4096")
        );
        assert!(jobs("18446744073709551615").is_err());
        assert_eq!(jobs("0"), Ok(0));
        assert_eq!(capped_jobs(10, 2), 8);
        assert_eq!(capped_jobs(8, 2), 8);
        assert_eq!(capped_jobs(0, 2), 0);
    }

    #[test]
    fn integers_outside_their_range_name_it() {
        use clap::Parser;
        #[derive(Parser)]
        struct Cli {
            #[arg(long, value_parser = usize_in(0..=100_000))]
            band: usize,
        }
        let err = Cli::try_parse_from(["t", "--band", "18446744073709551615"])
            .err()
            .unwrap();
        assert!(err.to_string().contains("0..=100000"), "{err}");
        assert_eq!(Cli::try_parse_from(["t", "--band", "3"]).unwrap().band, 3);
    }
}
