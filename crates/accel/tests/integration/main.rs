//! The integration tests of `laserprof-accel`, one test binary with a module per area (one link
//! and one copy of the shared code instead of one per file). Run one area with
//! `cargo test -p laserprof-accel --test integration <module>::`.

/// Input mutations, shared with laserprof-pipe's parser tests.
mod support {
    pub mod mutation;
}

mod parser_fuzz;
mod sim_recovery;
