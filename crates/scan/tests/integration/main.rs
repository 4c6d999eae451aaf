//! The integration tests of `laserprof-scan`, one test binary with a module per area (one link
//! and one copy of the shared code instead of one per file). Run one area with
//! `cargo test -p laserprof-scan --test integration <module>::`.

/// Generators of scans and head models, shared with laserprof-pipe-tool's tests.
mod support {
    pub mod pinhole_head;
    pub mod scan_gen;
}

mod input_readers;
mod process_scan;
mod ring_scan;
mod scan_list;
