//! End-to-end tests of many scans: `laserprof-pipe process --scan-list --index` (one task per
//! scan, by row, by shard and from a Slurm array's environment) and `laserprof-pipe summary`,
//! and their refusals (a row past the list, an empty list, a missing scan folder, a summary
//! over outputs missing a scan).

// Test helpers may panic on failure: that is how a test reports it.
#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::process::Command;

use crate::scan_gen;
use scan_gen::{GenSpec, Generated, TACTILE_ZERO_IN, generate};

/// Runs the tool with `env` added to (and every scheduler variable removed from) its
/// environment: (exit status, stdout, stderr).
fn run_env(args: &[&str], env: &[(&str, &str)]) -> (i32, String, String) {
    let mut command = Command::new(env!("CARGO_BIN_EXE_laserprof-pipe"));
    for name in [
        "SLURM_JOB_ID",
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_MIN",
        "SLURM_ARRAY_TASK_COUNT",
        "SLURM_ARRAY_TASK_STEP",
        "JOB_COMPLETION_INDEX",
    ] {
        command.env_remove(name);
    }
    let out = command
        .args(args)
        .envs(env.iter().copied())
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn run(args: &[&str]) -> (i32, String, String) {
    run_env(args, &[])
}

/// `laserprof-pipe summary` over the outputs under `results` of the scans of `list`.
fn summary(list: &Path, results: &Path, table: &Path) -> (i32, String, String) {
    run(&[
        "summary",
        "--scan-list",
        s(list),
        "--out",
        s(results),
        "-o",
        s(table),
    ])
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn small_scan(dir: &Path) -> Generated {
    generate(
        dir,
        &GenSpec {
            stops: 2,
            angular_stops: 12,
            threads: 2,
            meander_deg: 4.0,
        },
    )
    .unwrap()
}

/// The flags of `process` for scans laid out as `scan_gen` writes them, heads of `g`.
fn process_flags(g: &Generated) -> Vec<String> {
    let tz = format!("{TACTILE_ZERO_IN}in");
    [
        "--front",
        s(&g.front_model),
        "--rear",
        s(&g.rear_model),
        "--pq",
        &format!("{}in", g.pq),
        "--tactile-zero-front",
        &tz,
        "--tactile-zero-rear",
        &tz,
        "--jobs",
        "1",
        "--quiet",
    ]
    .iter()
    .map(|a| a.to_string())
    .collect()
}

fn list_run(
    list: &Path,
    index: &str,
    out: &Path,
    flags: &[String],
    env: &[(&str, &str)],
) -> (i32, String, String) {
    let mut args: Vec<&str> = vec![
        "process",
        "--scan-list",
        s(list),
        "--index",
        index,
        "--raw",
        "{scan}/scan_raw.csv",
        "--images",
        "{scan}/images",
        "--out",
        s(out),
    ];
    args.extend(flags.iter().map(String::as_str));
    run_env(&args, env)
}

#[test]
fn each_task_processes_its_scan_and_the_summary_lists_every_scan() {
    let dir = tempfile::tempdir().unwrap();
    let archive = dir.path().join("archive");
    let a = small_scan(&archive.join("main-st"));
    small_scan(&archive.join("elm-ave"));
    let list = archive.join("scans.csv");
    std::fs::write(&list, "scan,out\nmain-st,\nelm-ave,elm\nnot-copied,\n").unwrap();
    let flags = process_flags(&a);
    let results = dir.path().join("results");

    // Task 1 of a Slurm array of 3 (ids 10-12), row 0 by number, row 2 as shard 2/3.
    let slurm = [
        ("SLURM_JOB_ID", "99"),
        ("SLURM_ARRAY_TASK_ID", "11"),
        ("SLURM_ARRAY_TASK_MIN", "10"),
        ("SLURM_ARRAY_TASK_COUNT", "3"),
    ];
    let (code, _, stderr) = list_run(&list, "auto", &results, &flags, &slurm);
    assert_eq!(code, 0, "{stderr}");
    assert!(results.join("elm/rings.csv").exists() && !results.join("main-st").exists());
    let (code, _, stderr) = list_run(&list, "0", &results, &flags, &[]);
    assert_eq!(code, 0, "{stderr}");
    let (code, _, stderr) = list_run(&list, "2/3", &results, &flags, &[]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("scans.csv:4 (task 2, ")
            && stderr.contains(&format!(
                "scan folder {} does not exist",
                archive.join("not-copied").display()
            )),
        "{stderr}"
    );
    let status = std::fs::read_to_string(results.join("not-copied/status.json")).unwrap();
    assert!(
        status.contains("\"status\": \"failed\"") && status.contains("does not exist"),
        "{status}"
    );

    // A task's outputs are those of processing the scan on its own.
    let mut single: Vec<String> = [
        "process",
        "--raw",
        s(&a.raw),
        "--images",
        s(&a.images),
        "--out",
    ]
    .iter()
    .map(|x| x.to_string())
    .collect();
    let alone = dir.path().join("alone");
    single.push(s(&alone).to_string());
    single.extend(flags.iter().cloned());
    let (code, _, stderr) = run(&single.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(
        std::fs::read(alone.join("rings.csv")).unwrap(),
        std::fs::read(results.join("main-st/rings.csv")).unwrap()
    );

    let table = dir.path().join("table.csv");
    let (code, _, stderr) = summary(&list, &results, &table);
    assert_eq!(code, 1, "a failed scan makes the summary exit 1: {stderr}");
    assert!(
        stderr.contains("failed ") && stderr.contains("not-copied does not exist"),
        "{stderr}"
    );
    let mut reader = csv::Reader::from_path(&table).unwrap();
    let headers = reader.headers().unwrap().clone();
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    let col = |name: &str| headers.iter().position(|h| h == name).unwrap();
    let got: Vec<(&str, &str, &str)> = rows
        .iter()
        .map(|r| (&r[col("out")], &r[col("status")], &r[col("rings")]))
        .collect();
    assert_eq!(
        got,
        [
            ("main-st", "ok", "4"),
            ("elm", "ok", "4"),
            ("not-copied", "failed", "0")
        ]
    );
    // 12 in pipe of 0.34 % ovality (scan_gen's): the figures say so.
    let radius: f64 = rows[0][col("mean_radius_in")].parse().unwrap();
    assert!((radius - 6.0).abs() < 0.05, "{radius}");
    let ovality: f64 = rows[0][col("max_ovality_pct")].parse().unwrap();
    assert!(ovality > 0.1 && ovality < 1.0, "{ovality}");
    assert_eq!(&rows[0][col("images_missing")], "0");
}

#[test]
fn a_bad_index_or_list_is_a_usage_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let list = dir.path().join("scans.csv");
    std::fs::write(&list, "scan\na\nb\n").unwrap();
    let out = dir.path().join("results");
    let base = |index: &str, list: &Path| {
        run(&[
            "process",
            "--scan-list",
            s(list),
            "--index",
            index,
            "--raw",
            "{scan}/scan_raw.csv",
            "--pq",
            "32.358in",
            "--out",
            s(&out),
        ])
    };
    let usage_errors = [
        (
            "2",
            format!(
                "{}: no scan for task 2: the list has 2 scans (tasks 0 to 1)",
                list.display()
            ),
        ),
        ("3/4", "no scan for shard 3/4".to_string()),
        (
            "4/4",
            "shard index 4 is not below the shard count 4".to_string(),
        ),
        ("auto", "neither SLURM_ARRAY_TASK_ID".to_string()),
        ("x", "'x': expected K/N".to_string()),
    ];
    for (index, needle) in &usage_errors {
        let (code, _, stderr) = base(index, &list);
        assert_eq!(code, 2, "--index {index}");
        assert!(
            stderr.contains(needle.as_str()),
            "--index {index}: {stderr}"
        );
    }
    assert!(!out.exists(), "nothing is written on a usage error");

    let empty = dir.path().join("empty.csv");
    std::fs::write(&empty, "scan,out\n").unwrap();
    let (code, _, stderr) = base("0", &empty);
    assert_eq!(code, 2);
    assert!(
        stderr.contains(&format!(
            "{}: no scans; expected the header `scan`",
            empty.display()
        )),
        "{stderr}"
    );

    // Every scan reading one raw file is a mistake: --raw must name the task's scan folder.
    let (code, _, stderr) = run(&[
        "process",
        "--scan-list",
        s(&list),
        "--index",
        "0",
        "--raw",
        "scan_raw.csv",
        "--pq",
        "32.358in",
        "--out",
        s(&out),
    ]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("--raw scan_raw.csv: with --scan-list it must hold {scan}"),
        "{stderr}"
    );
    let (code, _, stderr) = run(&[
        "process",
        "--index",
        "0",
        "--raw",
        "r.csv",
        "--pq",
        "1in",
        "--out",
        s(&out),
    ]);
    assert_eq!(code, 2);
    assert!(stderr.contains("--scan-list"), "{stderr}");
}

#[test]
fn a_summary_over_outputs_missing_a_scan_names_it_and_writes_no_table() {
    let dir = tempfile::tempdir().unwrap();
    let list = dir.path().join("scans.csv");
    std::fs::write(&list, "scan,out\nmain-st,\nelm-ave,elm\n").unwrap();
    let results = dir.path().join("results");
    std::fs::create_dir_all(results.join("main-st")).unwrap();
    std::fs::write(
        results.join("main-st/status.json"),
        r#"{"format":"laserprof/pipe-scan-status","version":1,"scan":"main-st","status":"failed","reasons":["bad raw file"]}"#,
    )
    .unwrap();
    let table = dir.path().join("table.csv");
    let (code, stdout, stderr) = summary(&list, &results, &table);
    assert_eq!(code, 2, "{stdout}{stderr}");
    assert!(
        stderr.contains("1 scans without outputs")
            && stderr.contains("scans.csv:3 (task 1, ")
            && stderr.contains(&format!(
                "no status.json in {}",
                results.join("elm").display()
            )),
        "{stderr}"
    );
    assert!(!table.exists());
}
