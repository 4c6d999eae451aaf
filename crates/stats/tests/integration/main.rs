//! The integration tests of `laserprof-stats`, one test binary with a module per area (one link
//! and one copy of the shared code instead of one per file). Run one area with
//! `cargo test -p laserprof-stats --test integration <module>::`.

mod gum_annex_h;
mod nist_strd;
mod seed_chapter7;
mod statsmodels_crosscheck;
