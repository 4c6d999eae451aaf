//! laserprof-sim: ground truth by simulation for every laserprof crate.
//!
//! Every generator is seeded (ChaCha8, so a seed gives the same data on every platform and
//! version) and writes its truth beside its data.
//!
//! # Conventions
//!
//! - Image pixel `(0, 0)` is the *centre* of the top-left pixel, `u` right (columns), `v` down
//!   (rows); column `i` covers `u` in `[i - 0.5, i + 0.5]`. Stripe centres are `u` coordinates.
//! - Camera frame as OpenCV: x right, y down, z forward.
//! - Rendered intensities are `f64` digital numbers (DN) of a stated full scale (255 by
//!   default); encoders map full scale to the file format's maximum.
//! - A batch of generated items depends only on `(seed, index)` per item, so parallel and
//!   sequential generation give identical output.
//! - Errors are [`SimError`]; nothing here panics on bad parameters.
//!
//! # Features
//!
//! [`laser_scene`] renders a red laser line across a printed chessboard with its laser-off
//! twin, for channel and background tests.
//!
//! `images` (default): image files, [`encode`] (PNG, JPEG, BMP, OpenEXR), [`chessboard`] views
//! and the stripe truth table; it brings `image`, `exr` and `csv`. Without it the rendering,
//! jig, accelerometer and pipe simulations stay (`default-features = false` for a user that
//! needs no image files).
//!
//! ```
//! use laserprof_sim::stripes::{StripeLine, StripeStyle, render_stripe};
//! // A vertical stripe at u = 40.3 in a 100 x 10 image, sigma 2 px, noise free.
//! let line = StripeLine { x0: 40.3, slope: 0.0, curvature: 0.0 };
//! let raster = render_stripe(100, 10, &line.centres(10), &StripeStyle::default(), 1).unwrap();
//! let red = raster.channel_row(0, 5);
//! // Background 10 DN; the row's light above it sums to amplitude * sqrt(2 pi) * sigma.
//! let light: f64 = red.iter().map(|x| x - 10.0).sum();
//! assert!((light - 200.0 * (2.0 * std::f64::consts::PI).sqrt() * 2.0).abs() < 1e-9);
//! ```

pub mod accel;
pub mod camera;
#[cfg(feature = "images")]
pub mod chessboard;
#[cfg(feature = "images")]
pub mod encode;
pub mod jig;
pub mod laser_scene;
pub mod pipe;
pub mod rings;
pub mod stripes;

mod error;
pub use error::SimError;
