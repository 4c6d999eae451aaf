//! The integration tests of `laserprof-pipe`, one test binary with a module per area (one link
//! and one copy of the shared code instead of one per file). Run one area with
//! `cargo test -p laserprof-pipe --test integration <module>::`.

mod accel_attitude;
mod batch_and_uncertainty;
mod parser_fuzz;
mod simulated_pose_correction;
