//! `laserprof-peak series`: every peak of a 1-D series.

use std::io;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use laserprof_cli::{EXIT_OK, EXIT_SOME_FAILED, Output};
use laserprof_peak::cli::{DetectorArgs, SelectionArg};
use laserprof_peak::{Method, detect};
use laserprof_stats::text_table::{
    HeaderRow, InputLimits, TableFormat, TextTable, read_text, read_text_file,
};

/// Every peak of a 1-D series: one number per line, or a column of a CSV (--column).
///
/// Output: index,location,amplitude,second_derivative — `location` a fractional 0-based
/// sample index, second derivatives per sample squared (dt = 1). NI Peak Detector semantics
/// by default. Exit 0 when a peak was found, 1 when none was, 2 on bad input (a line that is
/// not a finite number is named with its line and column; the input is read within the
/// default input limits, strictly: every CSV row as wide as the header).
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:
  laserprof-peak series raster.txt --width 7 --threshold 50
  laserprof-peak series scan.csv --column red --method gauss-fit
  printf '0\\n1\\n4\\n9\\n4\\n1\\n0\\n' | laserprof-peak series --width 3")]
pub struct Args {
    /// The series: a file, or `-` for stdin
    #[arg(default_value = "-", value_name = "FILE")]
    pub input: PathBuf,

    /// Read this column of a CSV with a header row (a header name, or a 1-based index)
    #[arg(long, value_name = "NAME|N")]
    pub column: Option<String>,

    /// The detector's flags.
    #[command(flatten)]
    pub detector: DetectorArgs,

    /// Which peak(s) to keep: all, max-amplitude, first, last
    #[arg(long = "select", default_value = "all", value_parser = clap::value_parser!(SelectionArg))]
    pub selection: SelectionArg,

    /// Write the table here (atomically) instead of stdout
    #[arg(long, short = 'o', value_name = "FILE")]
    pub output: Option<PathBuf>,
}

/// One number per line; blank lines and lines starting with `#` are skipped.
fn parse_lines(text: &str, name: &str) -> anyhow::Result<Vec<f64>> {
    let format = TableFormat::default()
        .with_header(HeaderRow::Absent)
        .with_comments();
    let table = TextTable::parse(text, name, &format)?;
    if let Some(row) = table.rows().first()
        && row.cells.len() > 1
    {
        bail!(table.cell_error(
            row,
            1,
            "expected one number per line (or --column for a CSV)"
        ));
    }
    numbers(&table, 0)
}

/// The column `column` (header name, else 1-based index) of a CSV with a header row.
fn parse_csv_column(text: &str, column: &str, name: &str) -> anyhow::Result<Vec<f64>> {
    let table = TextTable::parse(text, name, &TableFormat::default())?;
    let headers = table.headers();
    let index = match table.column_index(column) {
        Some(i) => i,
        None => match column.parse::<usize>() {
            Ok(n) if n >= 1 && n <= headers.len() => n - 1,
            _ => bail!(table.header_error(format!(
                "no column '{column}': the header has {}",
                headers.join(", ")
            ))),
        },
    };
    numbers(&table, index)
}

/// The finite numbers of column `index`, one per row.
fn numbers(table: &TextTable, index: usize) -> anyhow::Result<Vec<f64>> {
    let values = table
        .rows()
        .iter()
        .map(|row| table.number(row, index))
        .collect::<Result<_, _>>()?;
    Ok(values)
}

/// Runs `series`.
///
/// # Errors
/// Unreadable input, a value that is not a finite number, an unwritable output.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let limits = InputLimits::default();
    let (text, name) = if args.input == Path::new("-") {
        (
            read_text(io::stdin(), "stdin", &limits)?,
            "stdin".to_string(),
        )
    } else {
        let text = read_text_file(&args.input, &limits)?;
        (text, args.input.display().to_string())
    };
    let samples = match &args.column {
        Some(column) => parse_csv_column(&text, column, &name)?,
        None => parse_lines(&text, &name)?,
    };
    let options = args.detector.to_options(args.selection.0);
    let found = detect(&samples, &options).with_context(|| name.clone())?;
    let mut w = csv::Writer::from_writer(Output::open(args.output.as_deref())?);
    w.write_record(["index", "location", "amplitude", "second_derivative"])?;
    for (i, p) in found.peaks.iter().enumerate() {
        w.write_record([
            i.to_string(),
            p.location.to_string(),
            p.amplitude.to_string(),
            p.second_derivative.to_string(),
        ])?;
    }
    w.into_inner().map_err(|e| e.into_error())?.finish()?;
    if let (Method::Ni, Some(used)) = (args.detector.method.0, found.width_used)
        && used != args.detector.width.max(3)
        && !found.peaks.is_empty()
    {
        eprintln!(
            "note: no peak at width {}; the fallback found them at width {used}",
            args.detector.width.max(3)
        );
    }
    Ok(ExitCode::from(if found.peaks.is_empty() {
        EXIT_SOME_FAILED
    } else {
        EXIT_OK
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn error(result: anyhow::Result<Vec<f64>>) -> String {
        result.unwrap_err().to_string()
    }

    #[test]
    fn lines_skip_comments_and_blanks_and_name_a_bad_line() {
        assert_eq!(parse_lines("# r\n1\n\n2.5\n", "s").unwrap(), [1.0, 2.5]);
        assert_eq!(
            error(parse_lines("1\n2\nNaN\n", "stdin")),
            "stdin:3: column 1: 'NaN' is not a finite number"
        );
    }

    #[test]
    fn a_line_with_two_numbers_is_refused() {
        assert_eq!(
            error(parse_lines("1,2\n", "s")),
            "s:1: column 2: expected one number per line (or --column for a CSV)"
        );
    }

    #[test]
    fn a_csv_column_is_read_by_name_or_index() {
        let text = "u,red\n0,5\n1,7\n";
        assert_eq!(parse_csv_column(text, "red", "c").unwrap(), [5.0, 7.0]);
        assert_eq!(parse_csv_column(text, "1", "c").unwrap(), [0.0, 1.0]);
        assert_eq!(
            error(parse_csv_column(text, "green", "c")),
            "c:1: no column 'green': the header has u, red"
        );
    }

    #[test]
    fn a_csv_row_with_an_extra_cell_is_refused() {
        assert_eq!(
            error(parse_csv_column("u,red\n0,5,9\n", "red", "c")),
            "c:2: column 3: extra cell: the row has 3 cells, the table 2 columns"
        );
    }

    #[test]
    fn a_duplicated_csv_column_is_refused() {
        assert_eq!(
            error(parse_csv_column("red,red\n0,5\n", "red", "c")),
            "c:1: column 2 'red': duplicated column name (also column 1)"
        );
    }

    #[test]
    fn an_infinite_csv_cell_names_line_and_column() {
        assert_eq!(
            error(parse_csv_column("u,red\n0,5\n1,-inf\n", "red", "c")),
            "c:3: column 2 'red': '-inf' is not a finite number"
        );
    }
}
