//! The text parsers of laserprof-pipe fed random and mutated input: each gives data or an
//! error naming its file, and never panics. The raw data file also goes on through the scan
//! layout, whose sizes come from the file.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use std::path::Path;

use laserprof_accel::ReadingUnit;
use laserprof_pipe::accel::parse_stop_readings_csv;
use laserprof_pipe::image_name::ImageName;
use laserprof_pipe::output::table::read_ring_table;
use laserprof_pipe::raw_file::parse_raw_scan;
use laserprof_pipe::scan_layout::ScanLayout;
use laserprof_pipe::scan_points::read_scan_points;
use laserprof_pipe::{Error, parse_ring_csv};
use proptest::prelude::*;

// The mutations of laserprof-accel's parser tests, shared rather than copied.
#[path = "../../../accel/tests/integration/support/mutation.rs"]
mod mutation;
use mutation::{mutated, random_text};

const FILE: &str = "fuzzed-input.csv";

/// A valid raw data file of two stops of three angular stops.
const RAW: &str = "\
C:\\Data Collection\\36in scan set2 raw.csv
10/26/2006,08:28:,PM
Image file type:,PNG
Stop #,Front/Rear,Angular Stop,Distance Traveled,Roll Angle,Pitch Angle,Tactile Probe Measurement
1,F,0,5.74E-01,-1.13E+00,-2.54E-01,9.94E-01
1,R,0,5.74E-01,-1.13E+00,-2.54E-01,9.00E-01
1,F,1,5.74E-01,-1.13E+00,-2.54E-01,1.01E+00
1,R,1,5.74E-01,-1.13E+00,-2.54E-01,9.02E-01
1,F,2,5.74E-01,-1.13E+00,-2.54E-01,
1,R,2,5.74E-01,-1.13E+00,-2.54E-01,9.03E-01
2,F,0,5.00E-01,-1.10E+00,-2.50E-01,1.00E+00
2,R,0,5.00E-01,-1.10E+00,-2.50E-01,8.95E-01
2,F,1,5.00E-01,-1.10E+00,-2.50E-01,0
2,R,2,5.00E-01,-1.10E+00,-2.50E-01,9.02E-01
";

const RING: &str = "angle_deg,radius\n0,6.0\n90,6.1\n180,\n270,5.9\n";

const STOP_READINGS: &str = "stop,vx,vy,vz\n1,0.01,0.02,0.99\n1,0.0,0.0,1.0\n2,0.1,0,0.98\n";

/// The error names the file.
fn names_the_file(e: &Error) -> Result<(), TestCaseError> {
    let message = e.to_string();
    prop_assert!(message.contains(FILE), "{message}");
    Ok(())
}

/// Parses a raw data file and lays it out: data within the layout's limits, or an error
/// naming the file.
fn raw_file_gives_data_or_names_the_file(text: &str) -> Result<(), TestCaseError> {
    let file = Path::new(FILE);
    let scan = match parse_raw_scan(text, file) {
        Ok(scan) => scan,
        Err(e) => return names_the_file(&e),
    };
    prop_assert!(!scan.records.is_empty());
    for r in &scan.records {
        prop_assert!(r.line > 4, "record line {}", r.line);
        prop_assert!(r.distance_traveled_in.is_finite());
        prop_assert!(r.roll_deg.is_finite() && r.pitch_deg.is_finite());
        prop_assert!(r.tactile_in.is_none_or(f64::is_finite));
    }
    for stops_per_rev in [None, Some(3), Some(u32::MAX)] {
        match ScanLayout::new(&scan, file, stops_per_rev) {
            Ok(layout) => {
                let slots = 2 * layout.stops.len() * layout.stops_per_rev as usize;
                prop_assert!(
                    slots <= 16 * scan.records.len(),
                    "{slots} slots for {} records",
                    scan.records.len()
                );
                prop_assert!(layout.missing_records() <= slots);
            }
            Err(e) => names_the_file(&e)?,
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn mutated_raw_files_give_data_or_an_error_naming_the_file(text in mutated(RAW)) {
        raw_file_gives_data_or_names_the_file(&text)?;
    }

    #[test]
    fn random_raw_files_give_an_error_naming_the_file(body in random_text()) {
        // After a valid header, and alone.
        let header: String = RAW.lines().take(4).map(|l| format!("{l}\n")).collect();
        raw_file_gives_data_or_names_the_file(&format!("{header}{body}"))?;
        raw_file_gives_data_or_names_the_file(&body)?;
    }

    #[test]
    fn ring_files_give_data_or_an_error_naming_the_file(
        text in prop_oneof![mutated(RING), random_text()]
    ) {
        match parse_ring_csv(&text, FILE) {
            Ok(samples) => {
                for s in samples {
                    prop_assert!(s.angle_rad.is_finite());
                    prop_assert!(!s.radius.is_infinite());
                }
            }
            Err(e) => names_the_file(&e)?,
        }
    }

    #[test]
    fn stop_readings_give_data_or_an_error_naming_the_file(
        text in prop_oneof![mutated(STOP_READINGS), random_text()]
    ) {
        for unit in [ReadingUnit::Volts, ReadingUnit::Counts] {
            match parse_stop_readings_csv(&text, Path::new(FILE), unit) {
                Ok(readings) => {
                    for r in readings {
                        prop_assert!(r.v.iter().all(|x| x.is_finite()));
                    }
                }
                Err(e) => names_the_file(&e)?,
            }
        }
    }

    #[test]
    fn scan_point_and_ring_tables_give_data_or_an_error_naming_the_file(
        text in random_text()
    ) {
        if let Err(e) = read_scan_points(&text, Path::new(FILE)) {
            names_the_file(&e)?;
        }
        if let Err(e) = read_ring_table(&text, Path::new(FILE)) {
            names_the_file(&e)?;
        }
    }

    #[test]
    fn image_names_give_a_name_or_an_error_naming_it(name in "[0-9FRLBfrlb.pngjbm]{0,16}|.{0,20}") {
        match name.parse::<ImageName>() {
            // A name that parses writes back to a name that parses to the same.
            Ok(parsed) => prop_assert_eq!(parsed.to_string().parse::<ImageName>().unwrap(), parsed),
            Err(e) => {
                let message = e.to_string();
                prop_assert!(message.contains(&name), "{message}");
            }
        }
    }
}
