//! The integration tests of `laserprof-jig-tool`, one test binary with a module per area (one link
//! and one copy of the shared code instead of one per file). Run one area with
//! `cargo test -p laserprof-jig-tool --test integration <module>::`.

mod calib_data;
mod camera_tools;
mod cli;
mod pinhole_head;
mod readme_main_job;
mod ring_head;
