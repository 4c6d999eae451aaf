//! The integration tests of `laserprof-capture-tool`, one test binary with a module per area (one link
//! and one copy of the shared code instead of one per file). Run one area with
//! `cargo test -p laserprof-capture-tool --test integration <module>::`.

mod cli;
mod e2e_calibrate;
