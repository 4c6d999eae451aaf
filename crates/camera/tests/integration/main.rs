//! The integration tests of `laserprof-camera`, one test binary with a module per area (one link
//! and one copy of the shared code instead of one per file). Run one area with
//! `cargo test -p laserprof-camera --test integration <module>::`.

mod damaged_inputs;
mod real_photos;
mod ring_head_calibration;
mod ring_head_pipe;
mod truncated_images;
