//! laserprof-jig: Camera-laser head models: polynomial, 1-D pinhole, full pinhole + laser plane; model files.
