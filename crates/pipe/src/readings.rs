//! The readings of a scan, per source and head: one [`Reading`] per (stop, angular stop), a
//! radius from the head's point of measurement in inches or a defect. Tactile readings come
//! from the raw data file ([`tactile_readings`]); laser readings from the images through a head
//! model (laserprof-scan does that).

use serde::{Deserialize, Serialize};

use crate::raw_file::RawScan;
use crate::repair::{Reading, reading_of_logged};
use crate::ring::{Head, Source};
use crate::scan_layout::ScanLayout;

/// Where each tactile probe's rack travel starts: radius = `zero_radius + reading`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TactileZero {
    /// Front probe radius at zero rack travel, inches.
    pub front_in: f64,
    /// Rear probe radius at zero rack travel, inches.
    pub rear_in: f64,
}

impl TactileZero {
    fn of(&self, head: Head) -> f64 {
        match head {
            Head::Front => self.front_in,
            Head::Rear => self.rear_in,
        }
    }
}

/// The readings of both heads of one source: `front[stop][angular stop]`, `rear[..][..]`.
#[derive(Debug, Clone, PartialEq)]
pub struct HeadReadings {
    /// Laser or tactile.
    pub source: Source,
    /// Front head readings per stop.
    pub front: Vec<Vec<Reading>>,
    /// Rear head readings per stop.
    pub rear: Vec<Vec<Reading>>,
}

impl HeadReadings {
    /// The readings of one head.
    pub fn of(&self, head: Head) -> &[Vec<Reading>] {
        match head {
            Head::Front => &self.front,
            Head::Rear => &self.rear,
        }
    }
}

/// The tactile readings of a raw scan as radii: a missing record or an empty cell is
/// [`crate::repair::Defect::Missing`], a logged zero [`crate::repair::Defect::Zero`].
pub fn tactile_readings(scan: &RawScan, layout: &ScanLayout, zero: &TactileZero) -> HeadReadings {
    let per_head = |head: Head| -> Vec<Vec<Reading>> {
        (0..layout.stops.len())
            .map(|s| {
                (0..layout.stops_per_rev as usize)
                    .map(|k| {
                        let logged = layout
                            .record(s, head, k)
                            .and_then(|i| scan.records.get(i))
                            .and_then(|r| r.tactile_in);
                        reading_of_logged(logged).map(|v| zero.of(head) + v)
                    })
                    .collect()
            })
            .collect()
    };
    HeadReadings {
        source: Source::Tactile,
        front: per_head(Head::Front),
        rear: per_head(Head::Rear),
    }
}
