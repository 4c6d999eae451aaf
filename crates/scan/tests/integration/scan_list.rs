//! Many scans: the scan list (its columns, paths and refusals), the tasks and shards of it, and
//! the table over scans read back from the outputs and status records of processed scans.

// Test helpers may panic on failure: that is how a test reports it.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::time::Instant;

use laserprof_pipe::Source;
use laserprof_pipe::raw_file::parse_raw_scan;
use laserprof_pipe::readings::TactileZero;
use laserprof_scan::scan_list::{
    STATUS_FILE, ScanList, ScanOutcome, ScanStatus, scan_table_csv, summarise_scans,
};
use laserprof_scan::{
    OutputOptions, ScanError, ScanInputs, ScanOptions, ScanRecords, ScanResult, process_scan,
    write_outputs,
};

fn list_in(dir: &Path, text: &str) -> PathBuf {
    let path = dir.join("scans.csv");
    std::fs::write(&path, text).unwrap();
    path
}

fn list_error(text: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = list_in(dir.path(), text);
    let message = ScanList::read(&path).unwrap_err().to_string();
    message.replace(&path.display().to_string(), "scans.csv")
}

#[test]
fn a_scan_list_resolves_folders_against_its_own_folder_and_names_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let path = list_in(
        dir.path(),
        "# the March archive\nscan,out\n2026-03/main-st/,main\n\n/abs/elm-ave,\n2026-03/oak-rd,roads/oak\n",
    );
    let list = ScanList::read(&path).unwrap();
    let got: Vec<(usize, u64, PathBuf, PathBuf)> = (list.entries.iter())
        .map(|e| (e.index, e.line, e.scan.clone(), e.out.clone()))
        .collect();
    assert_eq!(
        got,
        vec![
            (0, 3, dir.path().join("2026-03/main-st/"), "main".into()),
            (1, 5, PathBuf::from("/abs/elm-ave"), "elm-ave".into()),
            (2, 6, dir.path().join("2026-03/oak-rd"), "roads/oak".into()),
        ]
    );
    // A list of the scan column alone names each output folder after its scan folder.
    let only = ScanList::read(&list_in(dir.path(), "scan\na/x\nb/y\n")).unwrap();
    let outs: Vec<_> = only.entries.iter().map(|e| e.out.clone()).collect();
    assert_eq!(outs, [PathBuf::from("x"), PathBuf::from("y")]);
    let entry = &list.entries[0];
    assert_eq!(
        entry.expand(Path::new("{scan}/scan_raw.csv")),
        dir.path().join("2026-03/main-st/").join("scan_raw.csv")
    );
    assert_eq!(
        entry.expand(Path::new("heads/front.json")),
        Path::new("heads/front.json")
    );
}

#[test]
fn a_bad_scan_list_is_refused_naming_its_line() {
    assert_eq!(
        list_error("\n\n"),
        "scans.csv: empty file; expected the header `scan` (or `scan,out`) and one scan folder per row"
    );
    assert_eq!(
        list_error("scan,out\n"),
        "scans.csv: no scans; expected the header `scan` (or `scan,out`) and one scan folder per row"
    );
    assert!(
        list_error("folder\na\n").contains("scans.csv:1")
            && list_error("folder\na\n").contains("scan"),
        "{}",
        list_error("folder\na\n")
    );
    assert_eq!(
        list_error("scan,out,note\na,b,c\n"),
        "scans.csv:1: unknown column 'note': expected the header `scan` (or `scan,out`) and one scan folder per row"
    );
    assert_eq!(
        list_error("scan,out\na/x,\nb/x,\n"),
        "scans.csv:3: output folder 'x' is also line 2's: give each scan its own `out`"
    );
    assert_eq!(
        list_error("scan,out\na,../elsewhere\n"),
        "scans.csv:2: column 2 'out': output folder '../elsewhere' must be relative and stay under the output root"
    );
    assert_eq!(
        list_error("scan,out\na,/abs\n"),
        "scans.csv:2: column 2 'out': output folder '/abs' must be relative and stay under the output root"
    );
    assert_eq!(
        list_error("scan,out\n,b\n"),
        "scans.csv:2: column 1 'scan': empty: expected a scan folder"
    );
}

#[test]
fn tasks_and_shards_past_the_list_are_errors_naming_its_range() {
    let dir = tempfile::tempdir().unwrap();
    let list = ScanList::read(&list_in(dir.path(), "scan\na\nb\nc\n")).unwrap();
    assert_eq!(list.task(2).unwrap().scan, dir.path().join("c"));
    let shard: Vec<_> = (list.tasks(1..3, "shard 1/2").unwrap().iter())
        .map(|e| e.index)
        .collect();
    assert_eq!(shard, [1, 2]);
    let message = list.task(3).unwrap_err().to_string();
    assert!(
        message.ends_with("no scan for task 3: the list has 3 scans (tasks 0 to 2)"),
        "{message}"
    );
    let message = list.tasks(3..3, "shard 3/4").unwrap_err().to_string();
    assert!(message.ends_with("no scan for shard 3/4: the list has 3 scans (tasks 0 to 2)"));
    assert!(list.tasks(2..5, "shard").is_err());
}

/// A tactile-only scan of `stops` stops of 24 readings, both probes 0.2 in above the axis of
/// a pipe whose section at stop `s` is an ellipse of semi-axes 6 +/- `0.02 s` in.
fn elliptical_scan(dir: &Path, stops: u32) -> ScanResult {
    let mut text = String::from(
        "C:\\scan.csv\n10/26/2006,08:28:,PM\nImage file type:,PNG\nStop #,Front/Rear,\
         Angular Stop,Distance Traveled,Roll Angle,Pitch Angle,Tactile Probe Measurement\n",
    );
    for stop in 1..=stops {
        let (a, b) = (6.0 + 0.02 * f64::from(stop), 6.0 - 0.02 * f64::from(stop));
        for k in 0..24 {
            let t = f64::from(k) * std::f64::consts::TAU / 24.0;
            // The wall along direction t from a point 0.2 in above the ellipse's centre.
            let (c, s) = (t.cos(), t.sin());
            let (qa, qb) = (c * c / (a * a) + s * s / (b * b), 2.0 * 0.2 * s / (b * b));
            let qc = 0.04 / (b * b) - 1.0;
            let r = (-qb + (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
            for head in ["F", "R"] {
                text.push_str(&format!("{stop},{head},{k},{},0,0,{}\n", stop, r - 5.0));
            }
        }
    }
    let path = dir.join("scan_raw.csv");
    std::fs::write(&path, &text).unwrap();
    let records = ScanRecords::new(&path, parse_raw_scan(&text, &path).unwrap(), None).unwrap();
    let inputs = ScanInputs {
        records,
        accelerometer: None,
        laser: None,
    };
    let options = ScanOptions {
        tactile_zero: Some(TactileZero {
            front_in: 5.0,
            rear_in: 5.0,
        }),
        ..ScanOptions::new(32.358)
    };
    process_scan(&inputs, &options, &()).unwrap()
}

fn write_scan(result: &ScanResult, out: &Path) {
    std::fs::create_dir_all(out).unwrap();
    let options = OutputOptions {
        dir: out.to_path_buf(),
        bumps: None,
        run_started: Instant::now(),
    };
    write_outputs(result, &options, |p, b| std::fs::write(p, b)).unwrap();
}

#[test]
fn the_table_over_scans_has_every_scan_with_its_figures_or_its_reason() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("results");
    let list = ScanList::read(&list_in(
        dir.path(),
        "scan,out\nmain-st,\nelm-ave,\nlost,\n",
    ))
    .unwrap();
    let result = elliptical_scan(dir.path(), 3);
    write_scan(&result, &root.join("main-st"));
    let ok = ScanStatus::new(&list.entries[0], ScanOutcome::Ok, vec![]);
    std::fs::write(
        root.join("main-st").join(STATUS_FILE),
        ok.to_json().unwrap(),
    )
    .unwrap();
    std::fs::create_dir_all(root.join("elm-ave")).unwrap();
    let failed = ScanStatus::new(
        &list.entries[1],
        ScanOutcome::Failed,
        vec!["elm-ave/scan_raw.csv:7: column 3: not a number".into()],
    );
    std::fs::write(
        root.join("elm-ave").join(STATUS_FILE),
        failed.to_json().unwrap(),
    )
    .unwrap();

    // `lost` never ran: an error naming it, its line and where its outputs should be.
    let Err(ScanError::MissingScans { missing, .. }) =
        summarise_scans(&list, &root, Source::Tactile)
    else {
        panic!("a scan without outputs must be an error");
    };
    assert_eq!(missing.len(), 1);
    assert!(
        missing[0].contains("scans.csv:4 (task 2, ")
            && missing[0].contains(&root.join("lost").display().to_string()),
        "{missing:?}"
    );

    std::fs::create_dir_all(root.join("lost")).unwrap();
    let partial = ScanStatus::new(
        &list.entries[2],
        ScanOutcome::Partial,
        vec!["3 images missing".into()],
    );
    write_scan(&result, &root.join("lost"));
    std::fs::write(
        root.join("lost").join(STATUS_FILE),
        partial.to_json().unwrap(),
    )
    .unwrap();
    let rows = summarise_scans(&list, &root, Source::Tactile).unwrap();
    let status: Vec<(&str, &str)> = rows.iter().map(|r| (r.status, r.reason.as_str())).collect();
    assert_eq!(
        status,
        [
            ("ok", ""),
            ("failed", "elm-ave/scan_raw.csv:7: column 3: not a number"),
            ("partial", "3 images missing")
        ]
    );

    // The figures are those of the processed rings themselves.
    let rings: Vec<_> = (result.series[0].stops.iter())
        .flat_map(|s| s.rings.iter().map(move |r| (s.info.stop, r)))
        .filter_map(|(stop, r)| Some((stop, r.head, r.corrected.as_ref().ok()?)))
        .collect();
    assert_eq!(rings.len(), 6);
    let (worst_stop, worst_head, worst) = rings
        .iter()
        .max_by(|a, b| {
            a.2.ovality
                .max_based_pct
                .total_cmp(&b.2.ovality.max_based_pct)
        })
        .unwrap();
    let row = &rows[0];
    assert_eq!((row.stops, row.rings, row.rings_ok), (Some(3), 6, 6));
    assert_eq!(row.max_ovality_pct, Some(worst.ovality.max_based_pct));
    let head = if *worst_head == laserprof_pipe::Head::Front {
        'F'
    } else {
        'R'
    };
    assert_eq!(row.max_ovality_at, Some(format!("{worst_stop}{head}")));
    // The third stop's ellipse, 6.06 x 5.94 in: ovality 100 (D_max - D_mean) / D_mean = 1 %.
    assert_eq!(*worst_stop, 3);
    assert!(
        (worst.ovality.max_based_pct - 1.0).abs() < 0.05,
        "{}",
        worst.ovality.max_based_pct
    );
    let mean_radius = rings.iter().map(|r| r.2.diameters.mean / 2.0).sum::<f64>() / 6.0;
    assert!((row.mean_radius_in.unwrap() - mean_radius).abs() < 1e-9);
    assert!((row.mean_radius_in.unwrap() - 6.0).abs() < 0.01);
    let smallest = rings
        .iter()
        .map(|r| r.2.diameters.min)
        .fold(f64::INFINITY, f64::min);
    assert!((row.min_diameter_in.unwrap() - smallest).abs() < 1e-9);
    let mean_ovality = result.series[0].mean_ovality(true).unwrap().mean_pct;
    assert!((row.mean_ovality_pct.unwrap() - mean_ovality).abs() < 1e-9);
    assert_eq!(
        row.images_missing, None,
        "a tactile-only scan has no images"
    );
    assert_eq!(row.stops_without_pose, Some(0));

    // The laser rings of a tactile-only scan: no figures, and the reason says so.
    let laser = summarise_scans(&list, &root, Source::Laser).unwrap();
    assert_eq!(
        (laser[0].rings, laser[0].reason.as_str()),
        (0, "no laser rings")
    );

    let csv = String::from_utf8(scan_table_csv(&rows).unwrap()).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "scan,out,status,stops,rings,rings_ok,mean_radius_in,min_diameter_in,max_diameter_in,\
         mean_ovality_pct,max_ovality_pct,max_ovality_at,max_ovality_uncertainty_pct,\
         min_flow_area_in2,repaired,unrepaired,stops_without_pose,images_missing,\
         images_unreadable,reason"
    );
    assert_eq!(lines.count(), 3);
}

#[test]
fn unreadable_outputs_make_a_failed_row_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("results");
    let list = ScanList::read(&list_in(dir.path(), "scan\nmain-st\n")).unwrap();
    std::fs::create_dir_all(root.join("main-st")).unwrap();
    let ok = ScanStatus::new(&list.entries[0], ScanOutcome::Ok, vec![]);
    std::fs::write(
        root.join("main-st").join(STATUS_FILE),
        ok.to_json().unwrap(),
    )
    .unwrap();
    let rows = summarise_scans(&list, &root, Source::Laser).unwrap();
    assert_eq!(rows[0].status, "failed");
    assert!(
        rows[0].reason.starts_with("reading its outputs: ")
            && rows[0]
                .reason
                .contains(&root.join("main-st/rings.csv").display().to_string()),
        "{}",
        rows[0].reason
    );
}
