//! laserprof-accel: Tri-axis accelerometer normalisation, mounting alignment, calibration and tilt.
