//! `laserprof-accel`: command-line tool over laserprof-accel.

fn main() {}
