//! Accelerometer readings at known orientations.
