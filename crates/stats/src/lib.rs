//! laserprof-stats: Least squares by QR, regression tables, distributions, intervals and uncertainty propagation.
