//! The scan pipeline through the library API on a small simulated scan (raw data file, laser
//! images and head models made by `support::scan_gen`): the truth is recovered, and bad input
//! (a missing image, a corrupt one, a ring without readings) is kept per record and per stop,
//! in input order.

// Test helpers may panic on failure: that is how a test reports it.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

use laserprof_peak::{PeakOptions, RowSpec};
use laserprof_pipe::readings::TactileZero;
use laserprof_pipe::repair::Defect;
use laserprof_pipe::{Head, Source};
use laserprof_scan::{
    ImageOutcome, LaserInputs, OutputOptions, ScanError, ScanInputs, ScanOptions, ScanRecords,
    check_model_rows, peak_options_for, process_scan, read_laser_image, read_laser_images,
    write_outputs,
};

use crate::support;
use support::pinhole_head::{laser_rows, write_pinhole_model};
use support::scan_gen::{GenSpec, Generated, TACTILE_ZERO_IN, copy_with_two_bad_images, generate};

const ANGULAR_STOPS: usize = 16;

fn scan(dir: &Path) -> Generated {
    generate(
        &dir.join("scan"),
        &GenSpec {
            stops: 3,
            angular_stops: ANGULAR_STOPS,
            threads: 2,
            meander_deg: 6.0,
        },
    )
    .unwrap()
}

fn inputs(g: &Generated, images: &Path) -> ScanInputs {
    ScanInputs {
        records: ScanRecords::read(&g.raw, None).unwrap(),
        accelerometer: None,
        laser: Some(LaserInputs::load(images, &g.front_model, &g.rear_model).unwrap()),
    }
}

fn options(g: &Generated) -> ScanOptions {
    ScanOptions {
        tactile_zero: Some(TactileZero {
            front_in: TACTILE_ZERO_IN,
            rear_in: TACTILE_ZERO_IN,
        }),
        jobs: 2,
        ..ScanOptions::new(g.pq)
    }
}

#[test]
fn a_simulated_scan_recovers_the_truth_and_bad_images_stay_with_their_records() {
    let dir = tempfile::tempdir().unwrap();
    let g = scan(dir.path());
    let result = process_scan(&inputs(&g, &g.images), &options(&g), &()).unwrap();
    assert!(!result.has_failures());
    assert_eq!(result.series.len(), 2);
    assert_eq!(result.series[0].source, Source::Laser);
    assert_eq!(result.series[1].source, Source::Tactile);
    assert_eq!(result.images.len(), 3 * 2 * ANGULAR_STOPS);
    assert_eq!(result.image_counts["front"].expected, 48);
    for series in &result.series {
        for stop in &series.stops {
            let truth = &g.truth.stops[stop.info.stop as usize - 1];
            let pose = stop.pose.as_ref().unwrap();
            // 16 points per ring and a cubic head model fitted to 12 jig images: a few
            // hundredths of a degree (the tolerances of the tool's end-to-end test).
            assert!((pose.theta_h - truth.theta_h).to_degrees().abs() < 0.05);
            assert!((pose.theta_v - truth.theta_v).to_degrees().abs() < 0.05);
            for ring in &stop.rings {
                // A 1-D model reads one row; the tactile probe none.
                let rows = (series.source == Source::Laser).then_some(1);
                assert_eq!(ring.rows_used, rows);
                let q = ring.corrected.as_ref().unwrap().ovality.max_based_pct;
                assert!((q - 0.34).abs() < 0.05, "corrected ovality {q}");
                let u = ring.ovality_uncertainty_pct.unwrap();
                assert!(u > 0.01 && u < 0.03, "{u}");
            }
        }
    }
    // The outputs go where they are told.
    let out = dir.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    let written = write_outputs(
        &result,
        &OutputOptions {
            dir: out.clone(),
            bumps: None,
            run_started: std::time::Instant::now(),
        },
        |path, bytes| std::fs::write(path, bytes),
    )
    .unwrap();
    assert!(written.warnings.is_empty());
    assert!(
        written
            .summary
            .iter()
            .any(|(k, v)| k == "front images" && v.starts_with("48 expected, 0 missing"))
    );
    for name in [
        "rings.csv",
        "scan_points.csv",
        "laser_corrected.ply",
        "summary.json",
        "report.html",
    ] {
        assert!(out.join(name).is_file(), "{name}");
    }

    // A missing image and a corrupt one: each stays with its record, repaired from the ring.
    let images = dir.path().join("images_bad");
    copy_with_two_bad_images(&g.images, &images).unwrap();
    let bad = process_scan(&inputs(&g, &images), &options(&g), &()).unwrap();
    assert!(bad.has_failures());
    let records: Vec<usize> = bad.images.iter().map(|i| i.record).collect();
    assert!(records.windows(2).all(|w| w[0] < w[1]), "input order");
    let problems: Vec<_> = bad
        .images
        .iter()
        .filter(|i| !matches!(i.outcome, ImageOutcome::Radius { .. }))
        .collect();
    assert_eq!(problems.len(), 2);
    assert_eq!(
        (problems[0].stop, problems[0].head, problems[0].angular_stop),
        (2, Head::Front, 5)
    );
    assert_eq!(problems[0].outcome, ImageOutcome::Missing);
    assert_eq!(
        (problems[1].stop, problems[1].head, problems[1].angular_stop),
        (3, Head::Rear, 9)
    );
    assert!(
        matches!(&problems[1].outcome, ImageOutcome::Unreadable(m) if m.contains("3RL9.png")),
        "{:?}",
        problems[1].outcome
    );
    let laser = &bad.series[0];
    assert_eq!(laser.repair.missing, 2);
    for (stop, head, k) in [(1, Head::Front, 5), (2, Head::Rear, 9)] {
        let point = &laser.stops[stop].ring(head).points[k];
        assert_eq!(point.defect, Some(Defect::Missing));
        assert!(point.radius.is_some());
    }
    assert_eq!(bad.image_counts["front"].missing, 1);
    assert_eq!(bad.image_counts["rear"].unreadable, 1);
    assert_eq!(bad.problems().count(), 2);

    // No readings at all on the rear head of stop 2: that stop has no pose, the others do.
    let no_rear: Vec<_> = (0..ANGULAR_STOPS).map(|k| format!("2RL{k}.png")).collect();
    for name in &no_rear {
        std::fs::remove_file(images.join(name)).unwrap();
    }
    let holed = process_scan(
        &inputs(&g, &images),
        &ScanOptions {
            tactile_zero: None,
            ..options(&g)
        },
        &(),
    )
    .unwrap();
    assert_eq!(holed.series.len(), 1);
    let poses: Vec<bool> = holed.series[0]
        .stops
        .iter()
        .map(|s| s.pose.is_ok())
        .collect();
    assert_eq!(poses, [true, false, true]);
    assert!(
        holed.series[0].stops[1]
            .pose
            .as_ref()
            .unwrap_err()
            .contains("rejected")
    );
}

#[test]
fn the_parallel_batch_gives_what_one_image_at_a_time_gives() {
    let dir = tempfile::tempdir().unwrap();
    let g = generate(
        &dir.path().join("scan"),
        &GenSpec {
            stops: 2,
            angular_stops: 6,
            threads: 2,
            meander_deg: 3.0,
        },
    )
    .unwrap();
    let laser = LaserInputs::load(&g.images, &g.front_model, &g.rear_model).unwrap();
    std::fs::write(g.images.join("1FL2.png"), b"corrupt").unwrap();
    std::fs::remove_file(g.images.join("2FL4.png")).unwrap();
    let mut paths: Vec<_> = std::fs::read_dir(&g.images)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().contains("FL"))
        .collect();
    paths.push(g.images.join("2FL4.png"));
    paths.sort();
    let options = peak_options_for(&laser.front, &laserprof_peak::PeakOptions::default(), true);
    let one_by_one: Vec<_> = paths
        .iter()
        .map(|p| read_laser_image(p, &options, &laser.front))
        .collect();
    assert!(
        one_by_one
            .iter()
            .any(|o| matches!(o, ImageOutcome::Radius { .. }))
    );
    assert!(
        one_by_one
            .iter()
            .filter(|o| matches!(o, ImageOutcome::Unreadable(_)))
            .count()
            == 2
    );
    for jobs in [1, 3] {
        let batch = read_laser_images(&paths, &options, &laser.front, jobs, &()).unwrap();
        assert_eq!(batch, one_by_one, "{jobs} threads");
    }
}

#[test]
fn nothing_to_process_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("raw.csv");
    std::fs::write(
        &raw,
        "C:\\scan.csv\n10/26/2006,08:28:,PM\nImage file type:,PNG\n\
         Stop #,Front/Rear,Angular Stop,Distance Traveled,Roll Angle,Pitch Angle,Tactile Probe Measurement\n\
         1,F,0,5.0E-01,0.0E+00,0.0E+00,\n1,R,0,5.0E-01,0.0E+00,0.0E+00,\n",
    )
    .unwrap();
    let inputs = ScanInputs {
        records: ScanRecords::read(&raw, None).unwrap(),
        accelerometer: None,
        laser: None,
    };
    let e = process_scan(&inputs, &ScanOptions::new(32.358), &()).unwrap_err();
    assert!(e.to_string().contains("nothing to process"), "{e}");
    assert!(e.to_string().contains("raw.csv"), "{e}");
}

#[test]
fn a_one_dimensional_model_refuses_rows_other_than_its_own() {
    let dir = tempfile::tempdir().unwrap();
    let g = generate(
        &dir.path().join("scan"),
        &GenSpec {
            stops: 1,
            angular_stops: 4,
            threads: 2,
            meander_deg: 0.0,
        },
    )
    .unwrap();
    let asking = |rows: RowSpec| ScanOptions {
        peak: PeakOptions {
            rows,
            ..PeakOptions::default()
        },
        rows_from_model: false,
        ..options(&g)
    };
    let e = process_scan(
        &inputs(&g, &g.images),
        &asking(RowSpec::Range {
            first: 300,
            last: 400,
        }),
        &(),
    )
    .unwrap_err();
    assert!(matches!(e, ScanError::RowsOutsideModel { .. }), "{e:?}");
    assert_eq!(
        e.to_string(),
        "the front model is 1-D (poly:3), valid on row 384 only; --rows 300-400 asks for \
         others: use a pinhole model for several rows"
    );
    let laser = LaserInputs::load(&g.images, &g.front_model, &g.rear_model).unwrap();
    let check = |rows: RowSpec| {
        let options = PeakOptions {
            rows,
            ..PeakOptions::default()
        };
        check_model_rows(&laser.rear, Head::Rear, &options).map_err(|e| e.to_string())
    };
    assert!(check(RowSpec::List(vec![384])).is_ok());
    assert!(
        check(RowSpec::Range {
            first: 384,
            last: 384
        })
        .is_ok()
    );
    let e = check(RowSpec::All).unwrap_err();
    assert!(e.contains("rear model") && e.contains("--all-rows"), "{e}");
    let e = check(RowSpec::List(vec![200])).unwrap_err();
    assert!(e.contains("--row 200 asks for others"), "{e}");
    // Its own row, asked for explicitly, is what the model's default gives.
    let own = process_scan(
        &inputs(&g, &g.images),
        &asking(RowSpec::List(vec![384])),
        &(),
    );
    assert!(!own.unwrap().has_failures());
}

#[test]
fn a_pinhole_model_combines_the_peaks_of_every_row() {
    let dir = tempfile::tempdir().unwrap();
    let g = scan(dir.path());
    let heads = laserprof_sim::jig::seed_like_heads().unwrap();
    let model_of = |name: &str| {
        let head = heads.iter().find(|h| h.name == name).unwrap();
        write_pinhole_model(head, &dir.path().join("scan")).unwrap()
    };
    let (front, rear) = (model_of("front"), model_of("rear"));
    let pinhole_inputs = |rows: RowSpec| {
        let inputs = ScanInputs {
            laser: Some(LaserInputs::load(&g.images, &front, &rear).unwrap()),
            ..inputs(&g, &g.images)
        };
        let options = ScanOptions {
            peak: PeakOptions {
                rows,
                ..PeakOptions::default()
            },
            rows_from_model: false,
            ..options(&g)
        };
        process_scan(&inputs, &options, &()).unwrap()
    };
    // The 17 laser rows of every image, and a wider range whose outer rows see no laser.
    let laser_row_count = 17;
    for rows in [
        laser_rows(),
        RowSpec::Range {
            first: 360,
            last: 410,
        },
    ] {
        let result = pinhole_inputs(rows.clone());
        assert!(!result.has_failures(), "{rows:?}");
        let mut worst: f64 = 0.0;
        for image in &result.images {
            let truth = &g.truth.stops[image.stop as usize - 1];
            let samples = match image.head {
                Head::Front => &truth.front,
                Head::Rear => &truth.rear,
            };
            // The hole: no wall, no laser line.
            let Some(true_radius) = samples[image.angular_stop as usize].radius else {
                assert_eq!(image.outcome, ImageOutcome::NoPeak);
                continue;
            };
            let ImageOutcome::Radius {
                radius_in,
                rows_used,
                ..
            } = image.outcome
            else {
                panic!("{image:?}");
            };
            assert_eq!(rows_used, laser_row_count, "{}", image.path.display());
            worst = worst.max((radius_in - true_radius).abs());
        }
        // The poly:3 model on its one row does as well (a few thousandths of an inch): the
        // head frame fitted on 17 rows carries the detector's bias no worse.
        assert!(worst < 0.004, "worst radius error {worst} in");
        let laser = &result.series[0];
        assert_eq!(laser.source, Source::Laser);
        for stop in &laser.stops {
            let truth = &g.truth.stops[stop.info.stop as usize - 1];
            let pose = stop.pose.as_ref().unwrap();
            assert!((pose.theta_h - truth.theta_h).to_degrees().abs() < 0.05);
            assert!((pose.theta_v - truth.theta_v).to_degrees().abs() < 0.05);
            for ring in &stop.rings {
                assert_eq!(ring.rows_used, Some(laser_row_count));
                let q = ring.corrected.as_ref().unwrap().ovality.max_based_pct;
                assert!((q - 0.34).abs() < 0.05, "corrected ovality {q}");
            }
        }
        // The ring table carries the count in its last column, empty for tactile rings.
        let table = laserprof_pipe::output::table::ring_table_csv(
            &result.series.iter().collect::<Vec<_>>(),
        )
        .unwrap();
        let header = table.lines().next().unwrap();
        assert!(header.ends_with(",status,rows_used"), "{header}");
        for line in table.lines().skip(1) {
            let last = line.rsplit(',').next().unwrap();
            let expected = if line.starts_with("laser") { "17" } else { "" };
            assert_eq!(last, expected, "{line}");
        }
    }
}
