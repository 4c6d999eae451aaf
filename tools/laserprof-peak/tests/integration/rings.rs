//! End-to-end tests of `laserprof-peak rings` on laserprof-sim ring frames.

#![allow(clippy::unwrap_used)] // Test code: a failed unwrap is a failed test.

use crate::tool_checks;

use std::path::Path;
use std::process::{Command, Output};

use laserprof_sim::encode::{ImageFormat, encode_raster};
use laserprof_sim::rings::{RingScene, render_ring};

const BIN: &str = env!("CARGO_BIN_EXE_laserprof-peak");
const HEADER: &str = "path,ray,angle_deg,status,u,v,radius_px,amplitude,width_used,message";

fn write_frame(path: &Path, seed: u64) {
    let frame = render_ring(&RingScene::standard(), seed).unwrap();
    std::fs::write(
        path,
        encode_raster(&frame.image, ImageFormat::Png8).unwrap(),
    )
    .unwrap();
}

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

#[test]
fn rings_writes_one_record_per_image_and_ray_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let frame = dir.path().join("f0.png");
    write_frame(&frame, 1);
    let missing = dir.path().join("gone.png");
    let (frame_s, missing_s) = (frame.to_str().unwrap(), missing.to_str().unwrap());
    let out = run(&["rings", "-q", "--rays", "360", frame_s, missing_s, frame_s]);
    // The missing file's records are errors: exit 1.
    tool_checks::assert_exit_code(&out, 1);
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text.lines().next().unwrap(), HEADER);
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    let records: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    assert_eq!(records.len(), 3 * 360);
    for (i, r) in records.iter().enumerate() {
        assert_eq!(r[1].parse::<usize>().unwrap(), i % 360);
        let expected_angle = 360.0 * (i % 360) as f64 / 360.0;
        assert_eq!(r[2].parse::<f64>().unwrap(), expected_angle);
    }
    assert!(records[0][9].starts_with("centre "), "{:?}", &records[0]);
    assert!(
        records[360..720]
            .iter()
            .all(|r| &r[3] == "error" && r[9].contains("gone.png"))
    );
    let ok = records[..360].iter().filter(|r| &r[3] == "ok").count();
    assert!(ok > 340, "{ok}");
    // The same frame twice: the same records, whatever the threads.
    assert_eq!(
        records[..360]
            .iter()
            .map(|r| r.iter().skip(1).collect::<Vec<_>>())
            .collect::<Vec<_>>(),
        records[720..]
            .iter()
            .map(|r| r.iter().skip(1).collect::<Vec<_>>())
            .collect::<Vec<_>>()
    );
    let one = run(&[
        "rings", "-q", "--rays", "360", "-j", "1", frame_s, missing_s, frame_s,
    ]);
    assert_eq!(String::from_utf8(one.stdout).unwrap(), text);
    // Only the good frame, given centre, JSON lines to a file: exit 0.
    let table = dir.path().join("rings.jsonl");
    let out = run(&[
        "rings",
        "-q",
        "--rays",
        "90",
        "--centre",
        "479.5,359.5",
        "--format",
        "jsonl",
        "-o",
        table.to_str().unwrap(),
        frame_s,
    ]);
    tool_checks::assert_exit_code(&out, 0);
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&table)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 90);
    assert_eq!(lines[0]["message"], "centre 479.500,359.500 (given)");
    assert!(
        lines
            .iter()
            .all(|l| l["status"] == "ok" && l["radius_px"].as_f64().unwrap() > 100.0)
    );
}

#[test]
fn rings_refuses_bad_flags_with_their_ranges() {
    tool_checks::assert_out_of_range_exits_2(
        BIN,
        &[
            (&["rings", "--rays", "0", "x.png"], "1..=1000000"),
            (&["rings", "--step", "0", "x.png"], "from 0.1 to 4"),
            (&["rings", "--gate", "1e9", "x.png"], "from 0.1 to 100"),
            (&["rings", "--harmonics", "99", "x.png"], "1..=32"),
            (&["rings", "--centre", "12", "x.png"], "expected U,V"),
            (&["rings", "--centre", "nan,3", "x.png"], "expected U,V"),
            (
                &["rings", "--channel", "r*g", "x.png"],
                "product of two channels",
            ),
        ],
    );
    let help = run(&["rings", "--help"]);
    let help = String::from_utf8(help.stdout).unwrap();
    assert!(help.contains("[default: gauss-fit]"), "{help}");
    assert!(help.contains("Examples:"), "{help}");
}
