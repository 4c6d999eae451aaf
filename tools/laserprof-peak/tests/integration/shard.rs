//! End-to-end tests of `detect --shard` and `merge`: a run split over shards merges into the
//! unsharded run's bytes, and every bad set of shard files is refused, naming the file, with
//! exit 2 and no output.

#![allow(clippy::unwrap_used)] // Test code: a failed unwrap is a failed test.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use laserprof_sim::encode::{ImageFormat, encode_raster};
use laserprof_sim::stripes::{StripeLine, StripeStyle, render_stripe};

const BIN: &str = env!("CARGO_BIN_EXE_laserprof-peak");

/// A folder of 7 small stripe PNGs and one cut-short PNG; returns the folder.
fn image_folder(root: &Path) -> PathBuf {
    let dir = root.join("images");
    std::fs::create_dir(&dir).unwrap();
    for i in 0..8u32 {
        let line = StripeLine {
            x0: 12.0 + 3.3 * f64::from(i),
            slope: 0.05,
            curvature: 0.0,
        };
        let style = StripeStyle {
            read_noise: 1.0,
            ..StripeStyle::default()
        };
        let raster = render_stripe(60, 10, &line.centres(10), &style, u64::from(i)).unwrap();
        let png = encode_raster(&raster, ImageFormat::Png8).unwrap();
        let bytes = if i == 5 {
            &png[..png.len() / 2]
        } else {
            &png[..]
        };
        std::fs::write(dir.join(format!("img{i}.png")), bytes).unwrap();
    }
    dir
}

fn peak(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Runs `detect FLAGS --shard k/count FOLDER -o ROOT/partK` for each k; returns the files.
fn shards(root: &Path, folder: &Path, count: usize, flags: &[&str]) -> Vec<PathBuf> {
    (0..count)
        .map(|k| {
            let path = root.join(format!("part{k}-{}.shard", flags.join("")));
            let shard = format!("{k}/{count}");
            let mut args = vec!["detect", "-q", "--shard", &shard];
            args.extend(flags);
            args.extend([folder.to_str().unwrap(), "-o", path.to_str().unwrap()]);
            let out = peak(&args);
            assert!(matches!(out.status.code(), Some(0 | 1)), "{}", stderr(&out));
            path
        })
        .collect()
}

fn merge(shards: &[PathBuf], output: &Path) -> Output {
    let mut args = vec!["merge".to_string()];
    args.extend(shards.iter().map(|p| p.to_str().unwrap().to_string()));
    args.extend(["-o".to_string(), output.to_str().unwrap().to_string()]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    peak(&args)
}

#[test]
fn merged_shards_are_the_unsharded_output_with_its_exit_status() {
    let root = tempfile::tempdir().unwrap();
    let folder = image_folder(root.path());
    for flags in [
        &["--all-rows"][..],
        &["--format", "jsonl", "--select", "all"][..],
    ] {
        let mut args = vec!["detect", "-q"];
        args.extend(flags);
        args.push(folder.to_str().unwrap());
        let whole = peak(&args);
        assert_eq!(whole.status.code(), Some(1), "the cut-short image fails");
        for count in [1, 3, 11] {
            let mut parts = shards(root.path(), &folder, count, flags);
            parts.reverse();
            let merged = root.path().join("merged.out");
            let out = merge(&parts, &merged);
            assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
            assert_eq!(
                String::from_utf8(std::fs::read(&merged).unwrap()).unwrap(),
                String::from_utf8(whole.stdout.clone()).unwrap(),
                "{flags:?} in {count} shards"
            );
        }
    }
}

#[test]
fn merge_to_stdout_exits_0_when_every_record_is_ok() {
    let root = tempfile::tempdir().unwrap();
    let folder = image_folder(root.path());
    std::fs::remove_file(folder.join("img5.png")).unwrap();
    let parts = shards(root.path(), &folder, 2, &[]);
    let whole = peak(&["detect", "-q", folder.to_str().unwrap()]);
    assert_eq!(whole.status.code(), Some(0), "{}", stderr(&whole));
    let out = merge(&parts, Path::new("-"));
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert_eq!(out.stdout, whole.stdout);
}

/// Runs a merge that must fail: exit 2, `expected` and the file on stderr, and the output
/// file keeps its old content.
fn assert_refused(root: &Path, parts: &[PathBuf], expected: &[&str]) {
    let merged = root.join("kept.csv");
    std::fs::write(&merged, "old content\n").unwrap();
    let out = merge(parts, &merged);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    for text in expected {
        assert!(err.contains(text), "{text:?} not in: {err}");
    }
    assert_eq!(std::fs::read_to_string(&merged).unwrap(), "old content\n");
    let names: Vec<_> = std::fs::read_dir(root)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.starts_with(".laserprof-"))
        .collect();
    assert!(names.is_empty(), "temporaries left: {names:?}");
}

#[test]
fn missing_duplicated_truncated_and_foreign_shards_are_refused_naming_the_file() {
    let root = tempfile::tempdir().unwrap();
    let folder = image_folder(root.path());
    let parts = shards(root.path(), &folder, 3, &[]);
    let name = |p: &PathBuf| p.to_str().unwrap().to_string();

    assert_refused(root.path(), &parts[..2], &["missing", ": 2"]);
    let twice = [parts[0].clone(), parts[1].clone(), parts[1].clone()];
    assert_refused(root.path(), &twice, &["given twice", &name(&parts[1])]);

    let cut = root.path().join("cut.shard");
    let bytes = std::fs::read(&parts[1]).unwrap();
    std::fs::write(&cut, &bytes[..bytes.len() - 20]).unwrap();
    let with_cut = [parts[0].clone(), cut.clone(), parts[2].clone()];
    assert_refused(root.path(), &with_cut, &["truncated", &name(&cut)]);
    // Cut at a line boundary inside the body: the end line is gone.
    let text = String::from_utf8(bytes).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    std::fs::write(&cut, lines[..lines.len() - 1].join("\n") + "\n").unwrap();
    assert_refused(root.path(), &with_cut, &["truncated", &name(&cut)]);

    let other_flags = shards(root.path(), &folder, 3, &["--threshold", "30"]);
    let mixed = [parts[0].clone(), other_flags[1].clone(), parts[2].clone()];
    assert_refused(
        root.path(),
        &mixed,
        &["another run", "options hash", &name(&other_flags[1])],
    );

    std::fs::remove_file(folder.join("img7.png")).unwrap();
    let other_list = shards(root.path(), &folder, 3, &["-j", "1"]);
    let mixed = [parts[0].clone(), parts[1].clone(), other_list[2].clone()];
    assert_refused(
        root.path(),
        &mixed,
        &["another run", "input list", &name(&other_list[2])],
    );

    let other_count = shards(root.path(), &folder, 4, &["-j", "2"]);
    let mixed = [parts[0].clone(), parts[1].clone(), other_count[2].clone()];
    assert_refused(
        root.path(),
        &mixed,
        &["another run", &name(&other_count[2])],
    );

    let plain = root.path().join("plain.csv");
    let whole = peak(&[
        "detect",
        "-q",
        folder.to_str().unwrap(),
        "-o",
        plain.to_str().unwrap(),
    ]);
    assert_eq!(whole.status.code(), Some(1), "{}", stderr(&whole));
    assert_refused(
        root.path(),
        std::slice::from_ref(&plain),
        &["not a laserprof-peak shard", &name(&plain)],
    );
    let absent = root.path().join("absent.shard");
    assert_refused(
        root.path(),
        std::slice::from_ref(&absent),
        &["cannot read", &name(&absent)],
    );
}

#[test]
fn shard_flags_out_of_range_and_schedulers_without_a_shard_exit_2() {
    let root = tempfile::tempdir().unwrap();
    let folder = image_folder(root.path());
    let folder = folder.to_str().unwrap();
    for (shard, expected) in [
        ("3/3", "0..=2"),
        ("0/0", "at least 1"),
        ("x", "K/N"),
        ("auto", "neither SLURM_ARRAY_TASK_ID"),
    ] {
        let out = Command::new(BIN)
            .args(["detect", "--shard", shard, folder])
            .env_remove("SLURM_JOB_ID")
            .env_remove("SLURM_ARRAY_TASK_ID")
            .env_remove("JOB_COMPLETION_INDEX")
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{shard}");
        assert!(stderr(&out).contains(expected), "{shard}: {}", stderr(&out));
        assert!(out.stdout.is_empty());
    }
    let out = Command::new(BIN)
        .args(["detect", "--shard", "auto", folder])
        .env("SLURM_JOB_ID", "12")
        .env_remove("SLURM_ARRAY_TASK_ID")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("not an array job"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn shard_auto_reads_a_slurm_array_that_starts_at_1() {
    let root = tempfile::tempdir().unwrap();
    let folder = image_folder(root.path());
    let explicit = shards(root.path(), &folder, 2, &[]);
    // Shard 1 holds the cut-short image (inputs 4..8): only it exits 1.
    for (task, part, status) in [("1", &explicit[0], 0), ("2", &explicit[1], 1)] {
        let out = Command::new(BIN)
            .args(["detect", "-q", "--shard", "auto", folder.to_str().unwrap()])
            .env("SLURM_JOB_ID", "12")
            .env("SLURM_ARRAY_TASK_ID", task)
            .env("SLURM_ARRAY_TASK_MIN", "1")
            .env("SLURM_ARRAY_TASK_COUNT", "2")
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(status), "{}", stderr(&out));
        assert_eq!(out.stdout, std::fs::read(part).unwrap(), "task {task}");
    }
}

#[cfg(feature = "parquet")]
#[test]
fn parquet_shards_merge_byte_for_byte_and_parquet_never_goes_to_stdout() {
    let root = tempfile::tempdir().unwrap();
    let folder = image_folder(root.path());
    let folder_text = folder.to_str().unwrap();
    let whole = root.path().join("whole.parquet");
    let out = peak(&[
        "detect",
        "-q",
        "--format",
        "parquet",
        "--all-rows",
        folder_text,
        "-o",
        whole.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(std::fs::read(&whole).unwrap().starts_with(b"PAR1"));
    let parts = shards(
        root.path(),
        &folder,
        3,
        &["--format", "parquet", "--all-rows"],
    );
    let merged = root.path().join("merged.parquet");
    let out = merge(&parts, &merged);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert_eq!(
        std::fs::read(&merged).unwrap(),
        std::fs::read(&whole).unwrap()
    );

    let to_stdout = peak(&["detect", "--format", "parquet", folder_text]);
    assert_eq!(to_stdout.status.code(), Some(2));
    assert!(
        stderr(&to_stdout).contains("-o FILE"),
        "{}",
        stderr(&to_stdout)
    );
    let out = merge(&parts, Path::new("-"));
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stdout.is_empty());
}
