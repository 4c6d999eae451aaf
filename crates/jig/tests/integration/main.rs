//! The integration tests of `laserprof-jig`, one test binary with a module per area (one link
//! and one copy of the shared code instead of one per file). Run one area with
//! `cargo test -p laserprof-jig --test integration <module>::`.

mod model_file_checks;
mod models;
mod truncated_jig_images;
