//! Checks every tool's end-to-end tests share: each tool's test modules include this file with
//! `#[path = "../../../../crates/cli/tests/support/tool_checks.rs"] mod tool_checks;` (from
//! `tests/integration/`; Cargo gives an integration test only its own package's binaries, so
//! the checks cannot live in one test).

// Each tool's tests use the checks they need; a failed unwrap is a failed check.
#![allow(dead_code, clippy::unwrap_used)]

use std::process::{Command, Output};

/// The tool exited with `code`; on a mismatch the message is its stderr.
#[track_caller]
pub fn assert_exit_code(output: &Output, code: i32) {
    assert_eq!(
        output.status.code(),
        Some(code),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
}

/// The tool's top-level `--help` says what it is for, shows examples and the exit statuses, and
/// is not the generic crate description.
pub fn assert_help_is_for_users(exe: &str, tool: &str) {
    let o = Command::new(exe).arg("--help").output().unwrap();
    let help = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0));
    assert!(
        help.contains("Examples:") && help.contains(&format!("{tool} ")),
        "{help}"
    );
    assert!(help.contains("Exit status"), "{help}");
    assert!(!help.contains("Command-line tool over"), "{help}");
}

/// Each command line exits 2 with its flag's allowed range (the second item) on stderr.
pub fn assert_out_of_range_exits_2(exe: &str, cases: &[(&[&str], &str)]) {
    for (args, range) in cases {
        let o = Command::new(exe).args(*args).output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains(range),
            "{args:?}: expected '{range}' in: {stderr}"
        );
    }
}
