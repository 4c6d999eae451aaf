//! `laserprof-stats`: command-line tool over laserprof-stats.

fn main() {}
