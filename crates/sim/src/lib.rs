//! laserprof-sim: ground truth by simulation for every laserprof crate.
//!
//! Every generator is seeded (ChaCha8, so a seed gives the same data on every platform and
//! version) and writes its truth beside its data.

pub mod accel;
pub mod camera;
pub mod chessboard;
pub mod jig;
pub mod pipe;
pub mod stripes;

mod error;
pub use error::SimError;
