//! End-to-end test of `laserprof-sim rings`.

// Test helpers may unwrap: a failure is a test failure.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

fn run(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_laserprof-sim"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn a_ring_scan_writes_frames_truth_and_distances() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("scan");
    let o = run(&[
        "rings",
        "--out",
        out.to_str().unwrap(),
        "--size",
        "320x240",
        "--focal",
        "170,170",
        "--frames",
        "3",
        "--speed",
        "50",
        "--fps",
        "10",
        "--azimuths",
        "72",
        "--occlude",
        "250:290",
        "--grey",
        "--bit-depth",
        "16",
        "--noise",
        "0",
        "--laser-off",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let frames = std::fs::read_to_string(out.join("frames.csv")).unwrap();
    assert_eq!(frames, "frame,distance\n0,0\n1,5\n2,10\n");
    let truth = std::fs::read_to_string(out.join("truth.csv")).unwrap();
    let mut lines = truth.lines();
    assert_eq!(
        lines.next(),
        Some("frame,azimuth_deg,visible,x,y,z,u,v,radius")
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 3 * 72);
    let image = image::open(out.join("ring_0002.png")).unwrap().to_luma16();
    let off = image::open(out.join("ring_0002_off.png"))
        .unwrap()
        .to_luma16();
    assert_eq!(image.dimensions(), (320, 240));
    for row in rows.iter().filter(|r| r[0] == "2") {
        let azimuth: f64 = row[1].parse().unwrap();
        let hidden = (250.0..=290.0).contains(&azimuth);
        assert_eq!(row[2], if hidden { "0" } else { "1" }, "{row:?}");
        let radius: f64 = row[8].parse().unwrap();
        assert!((radius - 150.0).abs() < 1e-6, "{row:?}");
        let (u, v): (f64, f64) = (row[6].parse().unwrap(), row[7].parse().unwrap());
        let (x, y) = (u.round() as u32, v.round() as u32);
        let (lit, dark) = (image.get_pixel(x, y).0[0], off.get_pixel(x, y).0[0]);
        // At the sector's ends the nearest pixel still holds light of the seen side.
        if (255.0..=285.0).contains(&azimuth) {
            assert_eq!(lit, dark, "{row:?}");
        } else if hidden {
            continue;
        } else {
            assert!(lit > dark + 5000, "{row:?}: {lit} vs {dark}");
        }
    }
    let scene: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("scene.json")).unwrap()).unwrap();
    assert_eq!(scene["format"], "laserprof/sim-rings");
    assert_eq!(scene["scene"]["camera"]["width"], 320);
}

#[test]
fn bad_ring_flags_are_usage_errors_that_name_the_flag() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("bad");
    let out = out.to_str().unwrap();
    for (args, expected) in [
        (vec!["--occlude", "250"], "--occlude '250'"),
        (vec!["--semi-axes", "0,0"], "semi-axis = 0"),
        (vec!["--offset", "400,0"], "outside the pipe"),
        (vec!["--bit-depth", "12"], "--bit-depth 12"),
        (vec!["--joint", "1:2:3"], "POSITION:GAP:GAP_DEPTH:STEP"),
        (
            vec!["--reflection", "0.8:0.5"],
            "--reflection '0.8:0.5': expected SCALE:GAIN",
        ),
        (
            vec!["--reflection", "0.8:2:3"],
            "reflection gain = 2: expected 0..=1",
        ),
        (
            vec!["--cable", "1:2:3:4:5:6:7"],
            "U0:V0:UC:VC:U1:V1:WIDTH_PX:LEVEL",
        ),
        (
            vec!["--cable", "0:0:1:1:2:2:4:1.5"],
            "cable level = 1.5: expected 0..=1",
        ),
    ] {
        let o = run(&[&["rings", "--out", out][..], &args[..]].concat());
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
    }
    let help = run(&["rings", "--help"]);
    let text = String::from_utf8_lossy(&help.stdout);
    assert!(text.contains("laserprof-sim rings --out scan"), "{text}");
}

#[test]
fn reflections_and_cables_reach_the_frames_truth_and_scene_json() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("hard");
    let o = run(&[
        "rings",
        "--out",
        out.to_str().unwrap(),
        "--size",
        "320x240",
        "--focal",
        "170,170",
        "--azimuths",
        "360",
        "--noise",
        "0",
        "--brightness-ratio",
        "1",
        "--reflection",
        "0.8:0.5:2.5:0:180",
        "--cable",
        "190:90:235:50:280:10:8:0",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let scene: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("scene.json")).unwrap()).unwrap();
    let reflection = &scene["scene"]["reflections"][0];
    assert_eq!(reflection["scale"], 0.8);
    assert_eq!(reflection["sector"]["end_deg"], 180.0);
    assert_eq!(scene["scene"]["cables"][0]["path"][2][0], 280.0);
    let truth = std::fs::read_to_string(out.join("truth.csv")).unwrap();
    let rows: Vec<Vec<&str>> = truth
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let hidden: Vec<f64> = rows
        .iter()
        .filter(|r| r[2] == "0")
        .map(|r| r[1].parse().unwrap())
        .collect();
    // Only the cable across the upper right hides the ring.
    assert!(!hidden.is_empty() && hidden.len() < 60, "{hidden:?}");
    assert!(hidden.iter().all(|a| (0.0..90.0).contains(a)), "{hidden:?}");
    // The copy 0.8 times as far from the principal point is lit above it, dark below.
    let image = image::open(out.join("ring_0000.png")).unwrap().to_rgb8();
    let (cx, cy) = (159.5, 119.5);
    let at = |azimuth: f64| {
        let row = rows
            .iter()
            .find(|r| r[1].parse::<f64>().unwrap() == azimuth)
            .unwrap();
        let (u, v): (f64, f64) = (row[6].parse().unwrap(), row[7].parse().unwrap());
        let (x, y) = (cx + 0.8 * (u - cx), cy + 0.8 * (v - cy));
        image.get_pixel(x.round() as u32, y.round() as u32).0[0]
    };
    assert!(at(135.0) > 60, "{}", at(135.0));
    assert!(at(270.0) < 20, "{}", at(270.0));
}
