//! The integration tests of `laserprof-sim-tool`, one test binary with a module per area (one link
//! and one copy of the shared code instead of one per file). Run one area with
//! `cargo test -p laserprof-sim-tool --test integration <module>::`.

mod chessboard;
mod rings;
mod stripes;
