//! Shard files and their merge: for any split of a run, on any number of threads, the merged
//! shards are byte for byte the table of the run that is not split.

#![allow(clippy::unwrap_used)] // Test code: a failed unwrap is a failed test.

use std::path::{Path, PathBuf};

use laserprof_cli::shard::Shard;
use laserprof_peak::table::{
    ShardPart, TableError, TableFormat, TableSummary, merge_shards, write_detect_table,
};
use laserprof_peak::{DetectorOptions, Method, PeakOptions, RowSpec, Selection};
use laserprof_sim::encode::{ImageFormat, encode_raster};
use laserprof_sim::stripes::{StripeLine, StripeStyle, render_stripe};
use proptest::prelude::*;

/// What each input of a generated image set is.
#[derive(Debug, Clone, Copy)]
enum Input {
    /// A stripe image, its line at this column.
    Stripe(f64),
    /// A PNG cut short.
    Truncated,
    /// A path with no file.
    Missing,
}

fn input() -> impl Strategy<Value = Input> {
    prop_oneof![
        6 => (5.0f64..35.0).prop_map(Input::Stripe),
        1 => Just(Input::Truncated),
        1 => Just(Input::Missing),
    ]
}

/// Writes the inputs as 40 x 8 PNGs into `dir`; returns the paths in order.
fn write_inputs(dir: &Path, inputs: &[Input]) -> Vec<PathBuf> {
    const WIDTH: usize = 40;
    const HEIGHT: usize = 8;
    inputs
        .iter()
        .enumerate()
        .map(|(i, input)| {
            let path = dir.join(format!("img{i:02}.png"));
            let png = |x0| {
                let line = StripeLine {
                    x0,
                    slope: 0.1,
                    curvature: 0.0,
                };
                let style = StripeStyle {
                    read_noise: 1.0,
                    ..StripeStyle::default()
                };
                let raster =
                    render_stripe(WIDTH, HEIGHT, &line.centres(HEIGHT), &style, i as u64).unwrap();
                encode_raster(&raster, ImageFormat::Png8).unwrap()
            };
            match *input {
                Input::Stripe(x0) => std::fs::write(&path, png(x0)).unwrap(),
                Input::Truncated => {
                    let bytes = png(20.0);
                    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
                }
                Input::Missing => {}
            }
            path
        })
        .collect()
}

fn options(all_rows: bool, all_peaks: bool) -> PeakOptions {
    PeakOptions {
        detector: DetectorOptions {
            method: Method::Parabolic3,
            threshold: Some(40.0),
            selection: if all_peaks {
                Selection::All
            } else {
                Selection::default()
            },
            ..DetectorOptions::default()
        },
        rows: if all_rows {
            RowSpec::All
        } else {
            RowSpec::default()
        },
        ..PeakOptions::default()
    }
}

fn whole_run(
    paths: &[PathBuf],
    options: &PeakOptions,
    format: TableFormat,
    jobs: usize,
) -> (Vec<u8>, TableSummary) {
    write_detect_table(paths, options, format, jobs, None, Vec::new(), || {}).unwrap()
}

/// Writes shard `index` of `count` into `dir`; returns its path.
#[allow(clippy::too_many_arguments)]
fn write_shard(
    dir: &Path,
    paths: &[PathBuf],
    options: &PeakOptions,
    format: TableFormat,
    jobs: usize,
    index: usize,
    count: usize,
) -> PathBuf {
    let shard = Shard::new(index, count).unwrap();
    let part = ShardPart {
        index,
        count,
        inputs: shard.slice(paths.len()),
    };
    let (bytes, _) =
        write_detect_table(paths, options, format, jobs, Some(&part), Vec::new(), || {}).unwrap();
    let path = dir.join(format!("part{index:02}of{count:02}.shard"));
    std::fs::write(&path, bytes).unwrap();
    path
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(40))]

    #[test]
    fn merged_shards_are_the_whole_runs_bytes_for_any_split_and_thread_count(
        inputs in prop::collection::vec(input(), 1..10),
        count in 1usize..=64,
        jobs in 1usize..=4,
        jsonl in any::<bool>(),
        all_rows in any::<bool>(),
        all_peaks in any::<bool>(),
        rotate in 0usize..64,
    ) {
        let dir = tempfile::tempdir().unwrap();
        let paths = write_inputs(dir.path(), &inputs);
        let options = options(all_rows, all_peaks);
        let format = if jsonl { TableFormat::Jsonl } else { TableFormat::Csv };
        let (whole, whole_summary) = whole_run(&paths, &options, format, 1);
        let mut shards: Vec<PathBuf> = (0..count)
            .map(|index| write_shard(dir.path(), &paths, &options, format, jobs, index, count))
            .collect();
        // The merge takes the shard files in any order.
        let turn = rotate % count;
        shards.rotate_left(turn);
        let (merged, summary) = merge_shards(&shards, Vec::new()).unwrap();
        prop_assert_eq!(String::from_utf8_lossy(&merged), String::from_utf8_lossy(&whole));
        prop_assert_eq!(summary, whole_summary);
        let failing = inputs.iter().filter(|i| !matches!(i, Input::Stripe(_))).count();
        prop_assert!(summary.not_ok as usize >= failing);
    }
}

#[test]
fn a_shard_with_one_changed_byte_is_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let paths = write_inputs(dir.path(), &[Input::Stripe(12.0), Input::Stripe(22.0)]);
    let options = options(false, false);
    let first = write_shard(dir.path(), &paths, &options, TableFormat::Csv, 1, 0, 2);
    let second = write_shard(dir.path(), &paths, &options, TableFormat::Csv, 1, 1, 2);
    let mut bytes = std::fs::read(&second).unwrap();
    let header_end = bytes.iter().position(|&b| b == b'\n').unwrap();
    // A digit of the body (the row number) becomes another digit: same length, other content.
    let digit = header_end
        + 1
        + bytes[header_end + 1..]
            .iter()
            .position(u8::is_ascii_digit)
            .unwrap();
    bytes[digit] = if bytes[digit] == b'9' { b'8' } else { b'9' };
    std::fs::write(&second, bytes).unwrap();
    let err = merge_shards(&[first, second.clone()], Vec::new()).unwrap_err();
    assert!(
        matches!(err, TableError::BadShard { ref path, .. } if *path == second),
        "{err}"
    );
    assert!(err.to_string().contains("checksum"), "{err}");
}

#[test]
fn a_whole_run_that_is_one_shard_merges_to_itself() {
    let dir = tempfile::tempdir().unwrap();
    let paths = write_inputs(dir.path(), &[Input::Stripe(12.0), Input::Missing]);
    let options = options(true, true);
    let (whole, summary) = whole_run(&paths, &options, TableFormat::Csv, 2);
    assert!(summary.not_ok >= 1 && summary.records > 2, "{summary:?}");
    let shard = write_shard(dir.path(), &paths, &options, TableFormat::Csv, 2, 0, 1);
    let text = std::fs::read_to_string(&shard).unwrap();
    assert!(text.starts_with("#laserprof-peak-shard {\"format\":\"laserprof/peak-shard\""));
    assert!(
        text.lines()
            .last()
            .unwrap()
            .starts_with("#laserprof-peak-shard-end {\"records\":")
    );
    assert_eq!(
        merge_shards(&[shard], Vec::new()).unwrap(),
        (whole, summary)
    );
}

/// The Parquet table read back with the parquet crate's reader holds the CSV's columns and
/// values, nulls where the CSV cells are empty; a sharded Parquet run merges to its bytes.
#[cfg(feature = "parquet")]
#[test]
fn parquet_reads_back_as_the_csv_and_merges_byte_for_byte() {
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;

    for all_peaks in [false, true] {
        let dir = tempfile::tempdir().unwrap();
        let inputs = [
            Input::Stripe(12.0),
            Input::Missing,
            Input::Stripe(30.0),
            Input::Truncated,
        ];
        let paths = write_inputs(dir.path(), &inputs);
        let options = options(true, all_peaks);
        let (csv, _) = whole_run(&paths, &options, TableFormat::Csv, 2);
        let (parquet, summary) = whole_run(&paths, &options, TableFormat::Parquet, 2);
        let file = dir.path().join("whole.parquet");
        std::fs::write(&file, &parquet).unwrap();

        let mut reader = csv::Reader::from_reader(csv.as_slice());
        let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
        let expected: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
        assert_eq!(summary.records as usize, expected.len());
        let table = SerializedFileReader::new(std::fs::File::open(&file).unwrap()).unwrap();
        let schema = table.metadata().file_metadata().schema_descr_ptr();
        let names: Vec<&str> = schema.columns().iter().map(|c| c.name()).collect();
        assert_eq!(names, header);
        let rows: Vec<_> = table
            .get_row_iter(None)
            .unwrap()
            .map(Result::unwrap)
            .collect();
        assert_eq!(rows.len(), expected.len());
        let mut nulls = 0;
        for (row, cells) in rows.iter().zip(&expected) {
            let fields: Vec<&Field> = row.get_column_iter().map(|(_, f)| f).collect();
            assert_eq!(fields.len(), cells.len());
            for (field, cell) in fields.into_iter().zip(cells.iter()) {
                let text = match field {
                    Field::Null => {
                        nulls += 1;
                        String::new()
                    }
                    Field::Str(s) => s.clone(),
                    Field::Long(v) => v.to_string(),
                    Field::Double(v) => v.to_string(),
                    other => panic!("a field of another type: {other:?}"),
                };
                assert_eq!(text, cell);
            }
            if !all_peaks && &cells[2] == "ok" {
                assert!(matches!(
                    row.get_column_iter().nth(4),
                    Some((_, Field::Double(_)))
                ));
            }
        }
        assert!(nulls > 0, "the error records have null cells");

        let shards: Vec<PathBuf> = (0..3)
            .map(|k| write_shard(dir.path(), &paths, &options, TableFormat::Parquet, 1, k, 3))
            .collect();
        let (merged, merged_summary) = merge_shards(&shards, Vec::new()).unwrap();
        assert_eq!(merged, parquet);
        assert_eq!(merged_summary, summary);
    }
}
