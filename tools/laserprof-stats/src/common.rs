//! What the subcommands share: reading numeric CSV columns with errors that name the line
//! and column, number formatting, and writing the output.

use std::io::Write;
use std::path::{Path, PathBuf};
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

/// A CSV file with a header row, held as text cells.
pub struct CsvTable {
    path: PathBuf,
    headers: Vec<String>,
    /// (line number, cells) per data row.
    rows: Vec<(u64, Vec<String>)>,
}

impl CsvTable {
    /// Reads `path`.
    pub fn read(path: &Path) -> Result<Self> {
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .flexible(true)
            .trim(csv::Trim::All)
            .from_path(path)
            .with_context(|| format!("cannot open {}", path.display()))?;
        let headers: Vec<String> = reader
            .headers()
            .with_context(|| format!("{}: cannot read the header row", path.display()))?
            .iter()
            .map(str::to_string)
            .collect();
        if headers.iter().all(String::is_empty) {
            bail!(
                "{}: empty file; expected a header row naming the columns",
                path.display()
            );
        }
        let mut rows = Vec::new();
        for record in reader.records() {
            let record = record.with_context(|| format!("{}: malformed CSV", path.display()))?;
            let line = record.position().map_or(0, |p| p.line());
            if record.iter().all(str::is_empty) {
                continue;
            }
            rows.push((line, record.iter().map(str::to_string).collect()));
        }
        if rows.is_empty() {
            bail!("{}: no data rows after the header", path.display());
        }
        Ok(Self {
            path: path.to_path_buf(),
            headers,
            rows,
        })
    }

    /// The numbers of column `name`, or an error naming the line and column of a bad cell.
    pub fn column(&self, name: &str) -> Result<Vec<f64>> {
        let Some(index) = self.headers.iter().position(|h| h == name) else {
            bail!(
                "{}: no column '{name}' (columns: {})",
                self.path.display(),
                self.headers.join(", ")
            );
        };
        self.rows
            .iter()
            .map(|(line, cells)| {
                let Some(cell) = cells.get(index) else {
                    bail!(
                        "{} line {line}, column '{name}': missing cell (the row has {} of {} cells)",
                        self.path.display(),
                        cells.len(),
                        self.headers.len()
                    );
                };
                if cell.is_empty() {
                    bail!(
                        "{} line {line}, column '{name}': empty cell; expected a number",
                        self.path.display()
                    );
                }
                match cell.parse::<f64>() {
                    Ok(v) if v.is_finite() => Ok(v),
                    _ => bail!(
                        "{} line {line}, column '{name}': '{cell}' is not a finite number",
                        self.path.display()
                    ),
                }
            })
            .collect()
    }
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
