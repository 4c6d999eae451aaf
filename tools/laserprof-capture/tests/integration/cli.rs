//! The `laserprof-capture` tool end to end: sources, grab, guided sessions, resume, bad states.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Test helpers: a failed unwrap is a failed test.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

#[path = "../../../../crates/cli/tests/support/tool_checks.rs"]
mod tool_checks;
use tool_checks::assert_exit_code;

fn tool(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_laserprof-capture"))
        .args(args)
        .output()
        .unwrap()
}

fn tool_with_stdin(args: &[&str], stdin: &str) -> Output {
    use std::io::Write;
    let mut child = Command::new(env!("CARGO_BIN_EXE_laserprof-capture"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(stdin.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

/// The arguments of a `jig` session of `head` over `plan` into `out`.
fn jig_args<'a>(
    source: &'a str,
    head: &'a str,
    plan: &'a Path,
    frames: &'a str,
    out: &'a Path,
) -> Vec<&'a str> {
    vec![
        "jig",
        "--source",
        source,
        "--head",
        head,
        "--plan",
        plan.to_str().unwrap(),
        "--frames",
        frames,
        "--out",
        out.to_str().unwrap(),
    ]
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

fn write_plan(dir: &Path, distances: &[f64]) -> PathBuf {
    let mut text = String::from("distance_in\n");
    for d in distances {
        text.push_str(&format!("{d}\n"));
    }
    let path = dir.join("plan.csv");
    std::fs::write(&path, text).unwrap();
    path
}

fn session(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("session.json")).unwrap()).unwrap()
}

#[test]
fn list_without_a_camera_says_so_and_exits_1() {
    let output = tool(&["list"]);
    assert_exit_code(&output, 1);
    assert!(
        stderr(&output).starts_with("no camera found"),
        "{}",
        stderr(&output)
    );
}

#[test]
fn help_shows_examples_and_flags_show_their_range() {
    let exe = env!("CARGO_BIN_EXE_laserprof-capture");
    tool_checks::assert_help_is_for_users(exe, "laserprof-capture");
    let output = tool(&["jig", "--help"]);
    assert!(String::from_utf8_lossy(&output.stdout).contains("s skips it; q stops"));
    tool_checks::assert_out_of_range_exits_2(
        exe,
        &[
            (
                &["grab", "--source", "sim", "--frames", "0", "-o", "x.png"],
                "1..=10000",
            ),
            (
                &[
                    "jig",
                    "--source",
                    "sim",
                    "--head",
                    "h",
                    "--plan",
                    "p",
                    "--out",
                    "o",
                    "--retries",
                    "101",
                ],
                "0..=100",
            ),
        ],
    );
}

#[test]
fn grab_writes_the_mean_as_16_bit_png_with_a_sidecar() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("frame.png");
    let output = tool(&[
        "grab",
        "--source",
        "sim:distance=6",
        "--frames",
        "3",
        "-o",
        png.to_str().unwrap(),
    ]);
    assert_exit_code(&output, 0);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        stdout.contains("mean of 3 frame(s), 1024x768 RGB3; row 384: laser at"),
        "{stdout}"
    );
    let image = image::open(&png).unwrap();
    assert_eq!(image.color(), image::ColorType::Rgb16);
    assert_eq!((image.width(), image.height()), (1024, 768));
    let sidecar: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("frame.json")).unwrap())
            .unwrap();
    assert_eq!(sidecar["frames"], 3);
    assert_eq!(sidecar["source"], "sim:distance=6");
    assert_eq!(sidecar["sequences"], serde_json::json!([0, 1, 2]));
    assert!(
        sidecar["software"]
            .as_str()
            .unwrap()
            .starts_with("laserprof-capture ")
    );
}

#[test]
fn bad_sources_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("f.png");
    let out = out.to_str().unwrap();
    // CI's build has the hardware backends, on a machine without a camera.
    let built = laserprof_capture::built_backends();
    let (v4l_needle, kamera_needle) = (
        if built.contains(&"v4l") {
            "/dev/video0: no camera at this path"
        } else {
            "rebuild with --features laserprof-capture/v4l"
        },
        if built.contains(&"kamera") {
            "no camera found"
        } else {
            "rebuild with --features laserprof-capture/kamera"
        },
    );
    for (source, needle) in [
        ("v4l:/dev/video0", v4l_needle),
        ("kamera", kamera_needle),
        ("replay:/nonexistent/folder", "/nonexistent/folder"),
        ("sim:colour=red", "unknown key `colour`"),
        ("webcam", "unknown source kind `webcam`"),
    ] {
        let output = tool(&["grab", "--source", source, "-o", out]);
        assert_exit_code(&output, 2);
        assert!(
            stderr(&output).contains(needle),
            "{source}: {}",
            stderr(&output)
        );
        assert!(!stderr(&output).contains("panicked"), "{}", stderr(&output));
    }
    assert!(!Path::new(out).exists());
}

#[test]
fn a_replay_folder_that_runs_out_mid_session_keeps_what_was_saved() {
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    for (i, d) in [5.0, 6.0].iter().enumerate() {
        let png = frames.join(format!("f{i}.png"));
        let output = tool(&[
            "grab",
            "--source",
            &format!("sim:distance={d}"),
            "-o",
            png.to_str().unwrap(),
        ]);
        assert_exit_code(&output, 0);
    }
    // The sidecars are not images: the folder replays two frames.
    let plan = write_plan(dir.path(), &[5.0, 6.0, 7.0]);
    let out = dir.path().join("session");
    let source = format!("replay:{}", frames.display());
    let mut args = jig_args(&source, "front", &plan, "1", &out);
    args.push("--yes");
    let output = tool(&args);
    assert_exit_code(&output, 2);
    assert!(
        stderr(&output).contains("end of the replay folder after 2 image(s)"),
        "{}",
        stderr(&output)
    );
    assert_eq!(session(&out)["positions"].as_array().unwrap().len(), 2);
    assert!(out.join("front_00.png").is_file() && out.join("front_01.png").is_file());
}

#[test]
fn a_session_stopped_by_an_unplugged_camera_resumes_where_it_stopped() {
    let dir = tempfile::tempdir().unwrap();
    let plan = write_plan(dir.path(), &[4.5, 5.0, 5.5, 6.0, 6.5]);
    let out = dir.path().join("session");
    let run = |source: &str| {
        let mut args = jig_args(source, "front", &plan, "2", &out);
        args.push("--yes");
        tool(&args)
    };
    let cut = run("sim:fail_after=7");
    assert_exit_code(&cut, 2);
    assert!(
        stderr(&cut).contains("the device was disconnected"),
        "{}",
        stderr(&cut)
    );
    assert_eq!(session(&out)["positions"].as_array().unwrap().len(), 3);
    let kept: Vec<Vec<u8>> = (0..3)
        .map(|i| std::fs::read(out.join(format!("front_{i:02}.png"))).unwrap())
        .collect();

    let resumed = run("sim");
    assert_exit_code(&resumed, 0);
    let stdout = String::from_utf8_lossy(&resumed.stdout);
    assert!(
        stdout.contains("5 captured, 0 skipped, 0 left of 5 planned (3 done before this run)"),
        "{stdout}"
    );
    for (i, bytes) in kept.iter().enumerate() {
        assert_eq!(
            &std::fs::read(out.join(format!("front_{i:02}.png"))).unwrap(),
            bytes,
            "frame {i} was rewritten"
        );
    }
    let table = std::fs::read_to_string(out.join("distances.csv")).unwrap();
    assert_eq!(table.lines().count(), 6, "{table}");
}

#[test]
fn the_operator_takes_skips_types_a_reading_and_quits() {
    let dir = tempfile::tempdir().unwrap();
    let plan = write_plan(dir.path(), &[5.0, 5.5, 6.0, 6.5]);
    let out = dir.path().join("session");
    let output = tool_with_stdin(
        &jig_args("sim", "rear", &plan, "1", &out),
        "\ns\nfive\n6.0012\nq\n",
    );
    assert_exit_code(&output, 1);
    assert!(
        stderr(&output).contains("`five` is not a positive length"),
        "{}",
        stderr(&output)
    );
    let table = std::fs::read_to_string(out.join("distances.csv")).unwrap();
    assert_eq!(
        table,
        "image,distance_in\nrear_00.png,5\nrear_02.png,6.0012\n"
    );
    let positions = session(&out)["positions"].as_array().unwrap().clone();
    assert_eq!(positions[1]["status"], "skipped");
    assert_eq!(positions.len(), 3);

    // A closed stdin is an error, not a hang or a panic; nothing is lost.
    let output = tool_with_stdin(&jig_args("sim", "rear", &plan, "1", &out), "");
    assert_exit_code(&output, 2);
    assert!(
        stderr(&output).contains("use --yes for an unattended session"),
        "{}",
        stderr(&output)
    );
    assert_eq!(session(&out)["positions"].as_array().unwrap().len(), 3);
}
