//! The integration tests of `laserprof-peak-tool`, one test binary with a module per area (one link
//! and one copy of the shared code instead of one per file). Run one area with
//! `cargo test -p laserprof-peak-tool --test integration <module>::`.

#[path = "../../../../crates/cli/tests/support/tool_checks.rs"]
mod tool_checks;

mod cli;
mod rings;
mod shard;
