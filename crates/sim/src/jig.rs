//! Jig image sets from a known camera-laser geometry.
