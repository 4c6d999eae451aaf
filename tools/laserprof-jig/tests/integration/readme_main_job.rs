//! The README's main job, exactly as "The two commands" prints it, on the shipped calib-data:
//! the command is read from README.md (so the two cannot drift apart) and only its output
//! folder is moved into a temporary one.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use laserprof_jig::JigModel;

/// The model `--model auto` chooses for both shipped heads, as the README says.
const CHOSEN: &str = "pinhole1d:1";

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The arguments after `cargo run -p laserprof-jig-tool --` of the first `sh` block under the
/// README's "## The two commands".
fn readme_main_job() -> Vec<String> {
    let readme = std::fs::read_to_string(workspace().join("README.md")).unwrap();
    let section = &readme[readme.find("## The two commands").expect("the section")..];
    let block = &section[section.find("```sh\n").expect("its sh block") + 6..];
    let block = &block[..block.find("```").unwrap()];
    let command = block.replace("\\\n", " ");
    let words: Vec<String> = command.split_whitespace().map(String::from).collect();
    let prefix = ["cargo", "run", "-p", "laserprof-jig-tool", "--"];
    assert_eq!(words[..prefix.len()], prefix, "{command}");
    words[prefix.len()..].to_vec()
}

/// Runs the main job with `out/` replaced by `out` and `extra` flags appended.
fn run(out: &Path, extra: &[&str]) -> Output {
    let out = format!("{}/", out.display());
    let args: Vec<String> = readme_main_job()
        .into_iter()
        .map(|a| {
            a.strip_prefix("out/")
                .map_or(a.clone(), |rest| format!("{out}{rest}"))
        })
        .collect();
    assert!(args.iter().any(|a| a.starts_with(&out)), "{args:?}");
    Command::new(env!("CARGO_BIN_EXE_laserprof-jig"))
        .current_dir(workspace())
        .args(&args)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn the_readme_main_job_passes_both_heads_and_exits_0() {
    let tmp = tempfile::tempdir().unwrap();
    let o = run(tmp.path(), &[]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{stdout}\n{stderr}");
    assert!(
        stderr.contains("front_14.jpg") && stderr.contains("skipped"),
        "the corrupt image is reported: {stderr}"
    );
    assert!(stderr.contains("truncated"), "{stderr}");
    assert_eq!(stdout.matches("PASS at tolerance").count(), 2, "{stdout}");
    assert!(!stdout.contains("FAIL"), "{stdout}");
    for (head, n) in [("front", 26), ("rear", 27)] {
        let model = JigModel::from_json_file(&tmp.path().join(format!("{head}.json"))).unwrap();
        assert_eq!(model.model.label(), CHOSEN, "{head}");
        assert_eq!(model.selection.unwrap().chosen, CHOSEN, "{head}");
        assert_eq!(model.statistics.n, n, "{head}");
    }
    assert!(tmp.path().join("jig-report.html").is_file());
    let readme = std::fs::read_to_string(workspace().join("README.md")).unwrap();
    let readme = readme.split_whitespace().collect::<Vec<_>>().join(" ");
    assert!(
        readme.contains(&format!(
            "`auto` picks `{CHOSEN}` for both heads, and both PASS"
        )) && readme.contains("exits with status 0"),
        "the README names the chosen model"
    );
}

#[test]
fn the_readme_main_job_with_strict_exits_1_on_the_corrupt_image() {
    let tmp = tempfile::tempdir().unwrap();
    let o = run(tmp.path(), &["--strict"]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("--strict: 1 image(s)"), "{stderr}");
    assert!(stderr.contains("front_14.jpg"), "{stderr}");
}
