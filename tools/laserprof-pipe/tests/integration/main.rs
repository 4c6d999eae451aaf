//! The integration tests of `laserprof-pipe-tool`, one test binary with a module per area (one link
//! and one copy of the shared code instead of one per file). Run one area with
//! `cargo test -p laserprof-pipe-tool --test integration <module>::`.

mod geometry_cli;
mod process;
mod ring_scan;
mod scan_list;
