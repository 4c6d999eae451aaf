//! Every text-table reader of the libraries, fed random bytes and mutated valid files, never
//! panics and either returns data or an error naming the file; valid generated tables read
//! back the values written.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use std::path::Path;

use laserprof_accel::{ReadingUnit, parse_readings_csv};
use laserprof_jig::Unit;
use laserprof_jig::jigset::DistanceTable;
use laserprof_pipe::accel::parse_stop_readings_csv;
use laserprof_pipe::raw_file::{RawHeader, RawRecord, RawScan, parse_raw_scan, write_raw_scan};
use laserprof_pipe::repair::{Defect, PointStatus};
use laserprof_pipe::scan_points::{ScanPoint, read_scan_points, write_scan_points};
use laserprof_pipe::{Head, RadialSample, Source, parse_ring_csv};
use laserprof_scan::bumps::{BumpRun, bump_table_csv, read_bump_table};
use laserprof_stats::CsvTable;
use laserprof_stats::text_table::{InputLimits, read_text};
use proptest::prelude::*;

/// The name every reader is given for its input; every error must carry it.
const NAME: &str = "input-under-test.csv";

/// The message of `result`'s error, if any.
fn message<T, E: std::fmt::Display>(result: Result<T, E>) -> Option<String> {
    result.err().map(|e| e.to_string())
}

/// Runs every reader on `bytes` (through the bounded text reader, as the file readers do)
/// and returns each one's error message, if any.
fn reader_errors(bytes: &[u8]) -> Vec<String> {
    let csv_table = message(CsvTable::from_reader(bytes, NAME));
    let text = match read_text(bytes, NAME, &InputLimits::default()) {
        Ok(text) => text,
        Err(e) => return csv_table.into_iter().chain([e.to_string()]).collect(),
    };
    let path = Path::new(NAME);
    let volts = ReadingUnit::Volts;
    [
        csv_table,
        message(parse_readings_csv(&text, NAME, volts)),
        message(parse_ring_csv(&text, NAME)),
        message(read_scan_points(&text, path)),
        message(parse_raw_scan(&text, path)),
        message(parse_stop_readings_csv(&text, path, volts)),
        message(DistanceTable::from_csv_str(&text, path, None)),
    ]
    .into_iter()
    .flatten()
    .collect()
}

/// The bump-scan reader reads from a file; it gets its own folder per case.
fn bump_error(bytes: &[u8]) -> Option<String> {
    let dir = tempfile::tempdir().ok()?;
    let path = dir.path().join(NAME);
    std::fs::write(&path, bytes).ok()?;
    read_bump_table(&path).err().map(|e| e.to_string())
}

fn assert_errors_name_the_file(bytes: &[u8]) {
    for message in reader_errors(bytes).into_iter().chain(bump_error(bytes)) {
        assert!(
            message.contains(NAME),
            "an error without the file name: {message}"
        );
    }
}

/// Valid files of every reader, to be mutated.
fn valid_files() -> Vec<String> {
    let raw = "C:\\Data\\36in scan raw.csv\n10/26/2006,08:28:,PM\nImage file type:,PNG\n\
Stop #,Front/Rear,Angular Stop,Distance Traveled,Roll Angle,Pitch Angle,Tactile Probe Measurement\n\
1,F,0,5.74E-01,-1.13E+00,-2.54E-01,9.94E-01\n1,R,0,5.74E-01,-1.13E+00,-2.54E-01,9.00E-01\n";
    vec![
        "x,y\n1,2\n3,4.5\n".into(),
        "t,vx,vy,vz\n0,0.1,0.2,0.9\n1,0.1,0.2,1.1\n".into(),
        "angle_deg,radius\n0,6.25\n120,0\n240,5.5\n".into(),
        "stop,head,angular_stop,angle_deg,distance_in,roll_deg,pitch_deg,source,radius_in,status,defect\n\
1,F,0,0,0.574,-1.13,-0.254,tactile,5.994,measured,\n1,R,1,1.8,0.574,-1.13,-0.254,laser,,unrepaired,missing\n"
            .into(),
        raw.into(),
        "# jig\nstop,vx,vy,vz\n1,0,0,1\n2,0,0.1,0.99\n".into(),
        "image,distance_in\na.png,4.5\nb.png,4.75\n".into(),
        "bump_in,measured_pct,uncertainty_pct,run\n0,0.31,0.05,flat\n0.75,0.9,0.05,bump\n".into(),
    ]
}

/// One change to a file's bytes; the indices are taken modulo what they index.
#[derive(Debug, Clone)]
enum Mutation {
    DeleteCell { line: usize, cell: usize },
    DuplicateCell { line: usize, cell: usize },
    ChangeHeader { cell: usize, text: String },
    FlipByte { at: usize, mask: u8 },
    Truncate { at: usize },
    DuplicateLine { line: usize },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), any::<usize>())
            .prop_map(|(line, cell)| Mutation::DeleteCell { line, cell }),
        (any::<usize>(), any::<usize>())
            .prop_map(|(line, cell)| Mutation::DuplicateCell { line, cell }),
        (any::<usize>(), "[a-zA-Z_#\" ,]{0,8}")
            .prop_map(|(cell, text)| Mutation::ChangeHeader { cell, text }),
        (any::<usize>(), 1u8..=255).prop_map(|(at, mask)| Mutation::FlipByte { at, mask }),
        any::<usize>().prop_map(|at| Mutation::Truncate { at }),
        any::<usize>().prop_map(|line| Mutation::DuplicateLine { line }),
    ]
}

fn edit_cells(bytes: &[u8], line: usize, edit: impl FnOnce(&mut Vec<Vec<u8>>, usize)) -> Vec<u8> {
    let mut lines: Vec<Vec<u8>> = bytes.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect();
    let line = line % lines.len();
    let mut cells: Vec<Vec<u8>> = lines[line]
        .split(|&b| b == b',')
        .map(<[u8]>::to_vec)
        .collect();
    let n = cells.len();
    edit(&mut cells, n);
    lines[line] = cells.join(&b',');
    lines.join(&b'\n')
}

fn apply(bytes: &[u8], m: &Mutation) -> Vec<u8> {
    if bytes.is_empty() {
        return Vec::new();
    }
    match m {
        Mutation::DeleteCell { line, cell } => edit_cells(bytes, *line, |cells, n| {
            cells.remove(cell % n);
        }),
        Mutation::DuplicateCell { line, cell } => edit_cells(bytes, *line, |cells, n| {
            let c = cells[cell % n].clone();
            cells.insert(cell % n, c);
        }),
        Mutation::ChangeHeader { cell, text } => edit_cells(bytes, 0, |cells, n| {
            cells[cell % n] = text.clone().into_bytes();
        }),
        Mutation::FlipByte { at, mask } => {
            let mut out = bytes.to_vec();
            out[at % bytes.len()] ^= mask;
            out
        }
        Mutation::Truncate { at } => bytes[..at % bytes.len()].to_vec(),
        Mutation::DuplicateLine { line } => {
            let mut lines: Vec<&[u8]> = bytes.split(|&b| b == b'\n').collect();
            let i = line % lines.len();
            lines.insert(i, lines[i]);
            lines.join(&b'\n')
        }
    }
}

fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        -1e6..1e6f64,
        any::<f64>().prop_filter("finite", |v| v.is_finite())
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic_and_errors_name_the_file(
        bytes in proptest::collection::vec(any::<u8>(), 0..300)
    ) {
        assert_errors_name_the_file(&bytes);
    }

    #[test]
    fn random_text_never_panics_and_errors_name_the_file(text in "[0-9a-z_,.\"#\\- \n\r]{0,200}") {
        assert_errors_name_the_file(text.as_bytes());
    }

    #[test]
    fn mutated_valid_files_never_panic_and_errors_name_the_file(
        file in 0..8usize,
        mutations in proptest::collection::vec(mutation(), 1..4)
    ) {
        let mut bytes = valid_files()[file].clone().into_bytes();
        for m in &mutations {
            bytes = apply(&bytes, m);
        }
        assert_errors_name_the_file(&bytes);
    }

    #[test]
    fn numeric_tables_round_trip(
        names in proptest::collection::hash_set("[a-z]{1,6}", 1..5),
        values in proptest::collection::vec(finite(), 1..40)
    ) {
        let names: Vec<String> = names.into_iter().collect();
        let width = names.len();
        let rows = values.len().div_ceil(width);
        let cell = |r: usize, c: usize| values[(r * width + c) % values.len()];
        let mut text = names.join(",") + "\n";
        for r in 0..rows {
            let cells: Vec<String> = (0..width).map(|c| cell(r, c).to_string()).collect();
            text.push_str(&cells.join(","));
            text.push('\n');
        }
        let table = CsvTable::from_reader(text.as_bytes(), NAME).unwrap();
        for (c, name) in names.iter().enumerate() {
            let want: Vec<f64> = (0..rows).map(|r| cell(r, c)).collect();
            prop_assert_eq!(table.column(name).unwrap(), want);
        }
    }

    #[test]
    fn readings_round_trip(rows in proptest::collection::vec((finite(), proptest::array::uniform3(-30.0..30.0f64), 0..50u32), 1..30)) {
        let mut plain = String::from("t,vx,vy,vz\n");
        let mut stops = String::from("stop,vx,vy,vz\n");
        for (t, v, stop) in &rows {
            plain.push_str(&format!("{t},{},{},{}\n", v[0], v[1], v[2]));
            stops.push_str(&format!("{stop},{},{},{}\n", v[0], v[1], v[2]));
        }
        let samples = parse_readings_csv(&plain, NAME, ReadingUnit::Volts).unwrap();
        let by_stop = parse_stop_readings_csv(&stops, Path::new(NAME), ReadingUnit::Volts).unwrap();
        for (((t, v, stop), s), r) in rows.iter().zip(&samples).zip(&by_stop) {
            prop_assert_eq!((s.t, [s.v.x, s.v.y, s.v.z]), (*t, *v));
            prop_assert_eq!((r.stop, [r.v.x, r.v.y, r.v.z]), (*stop, *v));
        }
        prop_assert_eq!((samples.len(), by_stop.len()), (rows.len(), rows.len()));
    }

    #[test]
    fn rings_round_trip(samples in proptest::collection::vec((-720.0..720.0f64, prop_oneof![Just(0.0), 0.0..100.0f64]), 1..40)) {
        let mut text = String::from("angle_deg,radius\n");
        for (a, r) in &samples {
            text.push_str(&format!("{a},{r}\n"));
        }
        let back = parse_ring_csv(&text, NAME).unwrap();
        let want: Vec<RadialSample> =
            samples.iter().map(|&(a, r)| RadialSample::from_degrees(a, r)).collect();
        prop_assert_eq!(back, want);
    }

    #[test]
    fn distance_tables_round_trip(rows in proptest::collection::btree_map("[a-z0-9_]{1,8}\\.png", 0.0..100.0f64, 1..20)) {
        let mut text = String::from("image,distance_mm\n");
        for (image, d) in &rows {
            text.push_str(&format!("{image},{d}\n"));
        }
        let table = DistanceTable::from_csv_str(&text, Path::new(NAME), None).unwrap();
        prop_assert_eq!(table.unit, Unit::Mm);
        let back: Vec<(String, f64)> = table.rows.into_iter().map(|r| (r.image, r.distance)).collect();
        prop_assert_eq!(back, rows.into_iter().collect::<Vec<_>>());
    }

    #[test]
    fn raw_files_round_trip(records in proptest::collection::vec(
        (0..1000u32, any::<bool>(), 0..400u32, finite(), -90.0..90.0f64, -90.0..90.0f64, proptest::option::of(finite())),
        1..30,
    )) {
        let scan = RawScan {
            header: RawHeader {
                path: "C:\\Data\\scan raw.csv".into(),
                date_time: "10/26/2006 08:28: PM".into(),
                image_type: laserprof_pipe::image_name::ImageType::Png,
            },
            records: records
                .iter()
                .enumerate()
                .map(|(i, &(stop, front, angular_stop, d, roll, pitch, tactile))| RawRecord {
                    line: 5 + i,
                    stop,
                    head: if front { Head::Front } else { Head::Rear },
                    angular_stop,
                    distance_traveled_in: d,
                    roll_deg: roll,
                    pitch_deg: pitch,
                    tactile_in: tactile,
                })
                .collect(),
        };
        let back = parse_raw_scan(&write_raw_scan(&scan), Path::new(NAME)).unwrap();
        prop_assert_eq!(back, scan);
    }

    #[test]
    fn scan_points_round_trip(points in proptest::collection::vec(
        (0..100u32, any::<bool>(), 0..400u32, proptest::array::uniform4(finite()), any::<bool>(), proptest::option::of(finite()), 0..4usize),
        1..20,
    )) {
        let statuses = [PointStatus::Measured, PointStatus::RepairedRing, PointStatus::RepairedAdjacent, PointStatus::Unrepaired];
        let defects = [None, Some(Defect::Missing), Some(Defect::Zero), Some(Defect::Outlier)];
        let points: Vec<ScanPoint> = points
            .into_iter()
            .map(|(stop, front, angular_stop, v, laser, radius_in, k)| ScanPoint {
                stop,
                head: if front { Head::Front } else { Head::Rear },
                angular_stop,
                angle_deg: v[0],
                distance_in: v[1],
                roll_deg: v[2],
                pitch_deg: v[3],
                source: if laser { Source::Laser } else { Source::Tactile },
                radius_in,
                status: statuses[k],
                defect: defects[k],
            })
            .collect();
        let text = write_scan_points(&points).unwrap();
        prop_assert_eq!(read_scan_points(&text, Path::new(NAME)).unwrap(), points);
    }

    #[test]
    fn bump_tables_round_trip(runs in proptest::collection::vec((0.0..2.0f64, finite(), 0.0..10.0f64, "[a-z ,/]{0,12}"), 1..10)) {
        let runs: Vec<BumpRun> = runs
            .into_iter()
            .map(|(bump_in, measured_pct, uncertainty_pct, run)| BumpRun { bump_in, measured_pct, uncertainty_pct, run })
            .collect();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bumps.csv");
        std::fs::write(&path, bump_table_csv(&runs).unwrap()).unwrap();
        let back: Vec<(f64, f64, f64)> = read_bump_table(&path)
            .unwrap()
            .iter()
            .map(|p| (p.bump_in, p.measured_pct, p.uncertainty_pct))
            .collect();
        let want: Vec<(f64, f64, f64)> =
            runs.iter().map(|r| (r.bump_in, r.measured_pct, r.uncertainty_pct)).collect();
        prop_assert_eq!(back, want);
    }
}
