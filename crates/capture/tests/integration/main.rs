//! The integration tests of `laserprof-capture`, one test binary with a module per area (one link
//! and one copy of the shared code instead of one per file). Run one area with
//! `cargo test -p laserprof-capture --test integration <module>::`.

mod averaging_noise;
mod hardware_backends;
