//! `laserprof-peak`: command-line tool over laserprof-peak.

fn main() {}
