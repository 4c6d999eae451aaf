//! `laserprof-jig apply`: map pixels to distances through a model file.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::bail;
use laserprof_cli::Output;
use laserprof_jig::JigModel;
use laserprof_stats::text_table::{TableFormat, TextTable};

/// Map pixels to distances through a model file.
///
/// Pixels come from `--pixel` or from a CSV file with a `pixel` column (or the `location` column
/// of `laserprof-peak detect`). One output record per input, in input order: `pixel, distance,
/// u (standard uncertainty), extrapolated` and an `error` for a row that has no pixel.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  laserprof-jig apply --model out/front.json --pixel 412.7 --pixel 530.1\n  \
laserprof-peak detect scans/ --method gauss-fit > peaks.csv && laserprof-jig apply --model out/front.json peaks.csv -o radii.csv\n\n\
Exit status: 0 every row mapped, 1 some rows had no pixel or could not be mapped, 2 fatal."
)]
pub struct Args {
    /// The model file
    #[arg(long)]
    pub model: PathBuf,
    /// A pixel to map (repeatable)
    #[arg(long, allow_negative_numbers = true, value_parser = laserprof_cli::args::finite)]
    pub pixel: Vec<f64>,
    /// CSV file with a `pixel` (or `location`) column
    #[arg(conflicts_with = "pixel", required_unless_present = "pixel")]
    pub file: Option<PathBuf>,
    /// Output format: csv or json
    #[arg(long, default_value = "csv", value_parser = ["csv", "json"])]
    pub format: String,
    /// Output file (default stdout)
    #[arg(short = 'o', long)]
    pub output: Option<PathBuf>,
}

/// One input pixel per data row: its value or why there is none (naming file, line and
/// column). The file is read within the default input limits and strictly (distinct column
/// names, every row as wide as the header).
fn read_pixels(path: &Path) -> anyhow::Result<Vec<Result<f64, String>>> {
    let table = TextTable::read(path, &TableFormat::default())?;
    let col = table
        .column_index("pixel")
        .or_else(|| table.column_index("location"))
        .ok_or_else(|| {
            table.header_error(format!(
                "no 'pixel' or 'location' column (header: {})",
                table.headers().join(",")
            ))
        })?;
    Ok(table
        .rows()
        .iter()
        .map(|row| table.number(row, col).map_err(|e| format!("no pixel: {e}")))
        .collect())
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let model = JigModel::from_json_file(&args.model)?;
    let pixels: Vec<Result<f64, String>> = match &args.file {
        Some(f) => read_pixels(f)?,
        None => args.pixel.iter().map(|&p| Ok(p)).collect(),
    };
    if pixels.is_empty() {
        bail!("no pixels to map");
    }
    let mut failed = false;
    let mut out = Output::open(args.output.as_deref())?;
    let mut json_rows = Vec::new();
    if args.format == "csv" {
        writeln!(
            out,
            "pixel,distance_{},u_{},extrapolated,error",
            model.unit, model.unit
        )?;
    }
    for p in &pixels {
        let est = p
            .clone()
            .and_then(|v| model.distance_at(v).map_err(|e| e.to_string()));
        match (&est, args.format.as_str()) {
            (Ok(e), "csv") => writeln!(
                out,
                "{},{},{},{},",
                e.pixel, e.distance, e.u, e.extrapolated
            )?,
            (Err(msg), "csv") => {
                let pixel = p.as_ref().map_or(String::new(), |v| v.to_string());
                writeln!(out, "{pixel},,,,\"{}\"", msg.replace('"', "'"))?;
            }
            (Ok(e), _) => json_rows.push(serde_json::to_value(e)?),
            (Err(msg), _) => {
                json_rows.push(serde_json::json!({ "pixel": p.as_ref().ok(), "error": msg }))
            }
        }
        failed |= est.is_err();
    }
    if args.format == "json" {
        let doc = serde_json::json!({ "head": model.head, "unit": model.unit, "model": model.model.label(), "results": json_rows });
        writeln!(out, "{}", serde_json::to_string_pretty(&doc)?)?;
    }
    out.finish()?;
    Ok(if failed {
        ExitCode::from(laserprof_cli::EXIT_SOME_FAILED)
    } else {
        ExitCode::SUCCESS
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pixels(text: &[u8]) -> (anyhow::Result<Vec<Result<f64, String>>>, String) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("peaks.csv");
        std::fs::write(&path, text).unwrap();
        (read_pixels(&path), path.display().to_string())
    }

    #[test]
    fn a_bad_pixel_is_a_row_error_naming_line_and_column() {
        let (read, name) = pixels(b"pixel\n412.5\ninf\n\n");
        let read = read.unwrap();
        assert_eq!(read[0], Ok(412.5));
        assert_eq!(
            read[1],
            Err(format!(
                "no pixel: {name}:3: column 1 'pixel': 'inf' is not a finite number"
            ))
        );
    }

    #[test]
    fn a_duplicated_pixel_column_is_refused() {
        let (read, name) = pixels(b"pixel,pixel\n1,2\n");
        assert_eq!(
            read.unwrap_err().to_string(),
            format!("{name}:1: column 2 'pixel': duplicated column name (also column 1)")
        );
    }

    #[test]
    fn a_pixel_row_with_an_extra_cell_is_refused() {
        let (read, name) = pixels(b"pixel\n1\n2,3\n");
        assert_eq!(
            read.unwrap_err().to_string(),
            format!("{name}:3: column 2: extra cell: the row has 2 cells, the table 1 columns")
        );
    }

    #[test]
    fn a_pixel_file_without_the_column_names_both_names() {
        let (read, name) = pixels(b"x\n1\n");
        assert_eq!(
            read.unwrap_err().to_string(),
            format!("{name}:1: no 'pixel' or 'location' column (header: x)")
        );
    }

    #[test]
    fn an_empty_or_binary_pixel_file_is_refused() {
        let (read, name) = pixels(b"");
        assert_eq!(
            read.unwrap_err().to_string(),
            format!("{name}: empty file; expected a header row naming the columns")
        );
        let (read, name) = pixels(b"pixel\n\x00");
        assert_eq!(
            read.unwrap_err().to_string(),
            format!("{name}: not a text/CSV file (it holds NUL bytes)")
        );
    }
}
