//! The integration tests of `laserprof-pipe-tool`, one test binary with a module per area (one link
//! and one copy of the shared code instead of one per file). Run one area with
//! `cargo test -p laserprof-pipe-tool --test integration <module>::`.

// The scan generator of laserprof-scan's own tests, shared rather than copied.
#[path = "../../../../crates/scan/tests/integration/support/scan_gen.rs"]
mod scan_gen;

mod geometry_cli;
mod process;
mod ring_scan;
mod scan_list;
