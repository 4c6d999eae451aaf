//! laserprof-peak: 1-D sub-pixel peak detectors, raster sources, laser-line extraction and the parallel batch engine.
