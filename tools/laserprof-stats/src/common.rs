//! What the subcommands share: argument lists, number formatting, and writing the output.

use std::io::Write;
use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use laserprof_cli::Output;

/// Output format of a table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// Human-readable table.
    Text,
    /// JSON (non-finite numbers as "inf", "-inf", "nan").
    Json,
}

/// Splits `a,b,c` into trimmed non-empty names.
pub fn split_list(text: &str) -> Vec<String> {
    text.split(',')
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect()
}

/// Parses a list of numbers `1,2.5,3`.
pub fn parse_numbers(text: &str, what: &str) -> Result<Vec<f64>> {
    split_list(text)
        .iter()
        .map(|s| match s.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => bail!("{what}: '{s}' is not a finite number"),
        })
        .collect()
}

/// A number in about `digits` significant digits, fixed or scientific by magnitude;
/// non-finite values as `inf`, `-inf`, `nan`.
pub fn num(v: f64, digits: usize) -> String {
    if v.is_nan() {
        return "nan".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "inf".into() } else { "-inf".into() };
    }
    let a = v.abs();
    if a != 0.0 && !(1e-4..1e7).contains(&a) {
        format!("{:.*e}", digits.saturating_sub(1), v)
    } else {
        let int_digits = if a >= 1.0 {
            a.log10().floor() as usize + 1
        } else {
            1
        };
        let decimals = digits
            .saturating_sub(int_digits)
            .max(if a < 1.0 && a != 0.0 {
                digits + (-a.log10()).floor() as usize
            } else {
                0
            });
        format!("{v:.decimals$}")
    }
}

/// Writes `text` to `-o FILE` (atomically) or stdout, and returns success.
pub fn emit(output: Option<&Path>, text: &str) -> Result<ExitCode> {
    let mut out = Output::open(output).context("cannot open the output")?;
    out.write_all(text.as_bytes())
        .context("writing the output")?;
    out.finish().context("writing the output")?;
    Ok(ExitCode::SUCCESS)
}

/// Pretty JSON of `value` with a trailing newline.
pub fn to_json<T: serde::Serialize>(value: &T) -> Result<String> {
    let mut s = serde_json::to_string_pretty(value).context("serialising JSON")?;
    s.push('\n');
    Ok(s)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_formatted_readably() {
        assert_eq!(num(3.096, 6), "3.09600");
        assert_eq!(num(0.007513, 4), "0.007513");
        assert_eq!(num(1.696e-8, 4), "1.696e-8");
        assert_eq!(num(146442.0, 6), "146442");
        assert_eq!(num(f64::INFINITY, 6), "inf");
        assert_eq!(num(0.0, 3), "0.00");
    }
}
