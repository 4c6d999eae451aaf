//! Seeded sets of stripe images, rendered in parallel, and their truth table.

use std::ops::Range;

use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::check_finite;
use super::profile::StripeLine;
use super::raster::{RgbRaster, check_size};
use super::render::render_stripe;
use super::style::StripeStyle;
use crate::SimError;

/// A seeded family of stripe images: image `index` gets a line with `x0`, `slope` and
/// `curvature` drawn uniformly from the ranges, from a random stream that depends only on
/// `(seed, index)` (ChaCha8 seeded with `seed`, stream `index`).
#[derive(Debug, Clone, PartialEq)]
pub struct StripeSet {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Range of the centre column at the middle row (px); an empty range (`a..a`) fixes it.
    pub x0_px: Range<f64>,
    /// Range of the slope (px per row).
    pub slope: Range<f64>,
    /// Range of the curvature (px per row^2).
    pub curvature: Range<f64>,
    /// The look of every image.
    pub style: StripeStyle,
    /// The set's seed.
    pub seed: u64,
}

/// One rendered image of a [`StripeSet`] with its truth.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderedStripe {
    /// The image's index in the set.
    pub index: usize,
    /// The line drawn for it.
    pub line: StripeLine,
    /// The true centre of every row.
    pub centres: Vec<Option<f64>>,
    /// The image.
    pub raster: RgbRaster,
}

impl RenderedStripe {
    /// The truth rows `(row, centre)`: rows whose stripe centre lies inside the image
    /// (`-0.5 <= centre <= width - 0.5`).
    pub fn truth(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        let right = self.raster.width() as f64 - 0.5;
        self.centres.iter().enumerate().filter_map(move |(row, c)| {
            c.filter(|&c| (-0.5..=right).contains(&c)).map(|c| (row, c))
        })
    }
}

fn draw(rng: &mut ChaCha8Rng, range: &Range<f64>) -> f64 {
    if range.is_empty() {
        range.start
    } else {
        rng.random_range(range.clone())
    }
}

impl StripeSet {
    /// Checks the size, ranges and style.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] naming what is out of range.
    pub fn validate(&self) -> Result<(), SimError> {
        check_size(self.width, self.height)?;
        for (name, range) in [
            ("x0_px", &self.x0_px),
            ("slope", &self.slope),
            ("curvature", &self.curvature),
        ] {
            check_finite(name, range.start)?;
            check_finite(name, range.end)?;
            if range.end < range.start {
                return Err(SimError::InvalidParameter(format!(
                    "{name} range {}..{}: expected start <= end",
                    range.start, range.end
                )));
            }
        }
        self.style.validate()
    }

    /// The line of image `index` and the seed of its noise.
    pub fn line(&self, index: usize) -> (StripeLine, u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(index as u64);
        let line = StripeLine {
            x0: draw(&mut rng, &self.x0_px),
            slope: draw(&mut rng, &self.slope),
            curvature: draw(&mut rng, &self.curvature),
        };
        (line, rng.next_u64())
    }

    /// Renders image `index` (the sequential building block of [`par_render_set`]).
    ///
    /// # Errors
    /// As [`StripeSet::validate`].
    pub fn render(&self, index: usize) -> Result<RenderedStripe, SimError> {
        self.validate()?;
        let (line, noise_seed) = self.line(index);
        let centres = line.centres(self.height);
        let raster = render_stripe(self.width, self.height, &centres, &self.style, noise_seed)?;
        Ok(RenderedStripe {
            index,
            line,
            centres,
            raster,
        })
    }
}

/// Renders images `indices` of `set` in parallel (rayon) and maps each through `each` (encode,
/// write, keep the truth ...), returning the results in index order. Each image depends only on
/// `(set, index)`, so the output is the same for any thread count; at most one raster per rayon
/// thread is alive at a time when `each` drops it.
pub fn par_render_set<T, F>(set: &StripeSet, indices: Range<usize>, each: F) -> Vec<T>
where
    T: Send,
    F: Fn(usize, Result<RenderedStripe, SimError>) -> T + Sync + Send,
{
    indices
        .into_par_iter()
        .map(|index| each(index, set.render(index)))
        .collect()
}

/// Writes a truth table `file,row,centre` (header row first), centres in the shortest decimal
/// form that reads back to the same `f64`.
///
/// # Errors
/// [`SimError::Io`] (with an empty path: the caller knows the file) when writing fails.
#[cfg(feature = "images")]
pub fn write_truth_csv<'a, W: std::io::Write>(
    writer: W,
    rows: impl IntoIterator<Item = (&'a str, usize, f64)>,
) -> Result<(), SimError> {
    let io_error = |source: std::io::Error| SimError::Io {
        path: std::path::PathBuf::new(),
        source,
    };
    let mut csv = csv::Writer::from_writer(writer);
    csv.write_record(["file", "row", "centre"])
        .map_err(|e| io_error(e.into()))?;
    for (file, row, centre) in rows {
        csv.write_record([file, &row.to_string(), &centre.to_string()])
            .map_err(|e| io_error(e.into()))?;
    }
    csv.flush().map_err(io_error)
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::small_set;
    use super::*;

    #[test]
    fn renders_are_reproducible_from_the_seed() {
        let set = small_set(11);
        let a = set.render(3).unwrap();
        let b = set.render(3).unwrap();
        assert_eq!(a, b);
        let other_index = set.render(4).unwrap();
        assert_ne!(a.line, other_index.line);
        let other_seed = small_set(12).render(3).unwrap();
        assert_ne!(a.raster, other_seed.raster);
        // The truth does not depend on the noise: only on (seed, index).
        let mut clean = small_set(11);
        clean.style = StripeStyle::default();
        assert_eq!(clean.render(3).unwrap().centres, a.centres);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(8))]
        #[test]
        fn parallel_render_equals_sequential(seed in proptest::prelude::any::<u64>(), n in 1usize..10) {
            let set = small_set(seed);
            let sequential: Vec<_> = (0..n).map(|i| set.render(i).unwrap()).collect();
            let parallel = par_render_set(&set, 0..n, |_, r| r.unwrap());
            proptest::prop_assert_eq!(sequential, parallel);
            // And on a pool of one thread.
            let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
            let single = pool.install(|| par_render_set(&set, 0..n, |_, r| r.unwrap()));
            let again = par_render_set(&set, 0..n, |_, r| r.unwrap());
            proptest::prop_assert_eq!(single, again);
        }
    }

    #[cfg(feature = "images")]
    #[test]
    fn truth_keeps_rows_whose_centre_is_inside_the_image() {
        let set = StripeSet {
            width: 50,
            height: 20,
            x0_px: 49.0..49.0,
            slope: 0.1..0.1,
            curvature: 0.0..0.0,
            style: StripeStyle::default(),
            seed: 0,
        };
        let r = set.render(0).unwrap();
        let rows: Vec<usize> = r.truth().map(|(row, _)| row).collect();
        // centre = 49 + 0.1 (row - 10) <= 49.5 for row <= 15.
        assert_eq!(rows, (0..=15).collect::<Vec<_>>());
        let mut out = Vec::new();
        write_truth_csv(&mut out, r.truth().map(|(row, c)| ("a,b.png", row, c))).unwrap();
        let text = String::from_utf8(out).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("file,row,centre"));
        assert_eq!(lines.next(), Some("\"a,b.png\",0,48"));
        assert_eq!(lines.nth(14), Some("\"a,b.png\",15,49.5"));
    }
}
