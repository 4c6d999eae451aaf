//! The integration tests of `laserprof-peak`, one test binary with a module per area (one link
//! and one copy of the shared code instead of one per file). Run one area with
//! `cargo test -p laserprof-peak --test integration <module>::`.

/// Helpers of more than one module.
mod support {
    use laserprof_peak::{Background, Channel, DetectorOptions, Method, PeakOptions, RowSpec};

    /// Every row with `method` on `channel`, less `background` when given; defaults otherwise.
    pub fn options(
        method: Method,
        channel: Channel,
        background: Option<Background>,
    ) -> PeakOptions {
        PeakOptions {
            detector: DetectorOptions {
                method,
                ..DetectorOptions::default()
            },
            channel,
            rows: RowSpec::All,
            background,
            ..PeakOptions::default()
        }
    }
}

mod accuracy;
mod backgrounds;
mod default_threshold;
mod images;
mod real_stripes;
mod red_line_scene;
mod rings;
#[cfg(feature = "table")]
mod shard_merge;
mod truncated_images;
mod varying_background;
