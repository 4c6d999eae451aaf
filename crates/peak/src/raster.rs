//! Raster sources: decode an image file's rows of one channel into 1-D profiles.
//!
//! PNG (non-interlaced) is decoded row by row and decoding stops after the last row needed;
//! uncompressed 24/32-bit BMP is read by seeking straight to the rows needed. Other PNG and
//! BMP files, JPEG and TIFF are decoded whole through `image`; OpenEXR through `exr`. Every
//! PNG, JPEG, BMP and TIFF file is first checked complete ([`image_truncation`]): decoders pad
//! a file that ends early, and a PNG read only to its last needed row is never read to its end.

use std::fmt;
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;
use std::str::FromStr;

use crate::PeakError;
use crate::channel_expr::parse_weighted_sum;
use crate::completeness::{Format, image_truncation};
use crate::red_line::red_line_row;

/// Which channel of the image makes the profile.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Channel {
    /// Red (the dissertation's); the grey value of a grey image; EXR channel `R` (else `Y`).
    #[default]
    Red,
    /// Green; the grey value of a grey image; EXR channel `G` (else `Y`).
    Green,
    /// Blue; the grey value of a grey image; EXR channel `B` (else `Y`).
    Blue,
    /// Rec. 601 luma `0.299 R + 0.587 G + 0.114 B`; the grey value of a grey image; EXR `Y`
    /// when present.
    Luma,
    /// The channel of this index in grey(, alpha) or R, G, B(, A) order, whatever the file
    /// stores (BMP: B, G, R); EXR: alphabetical, as stored.
    Index(usize),
    /// A weighted sum of red, green and blue (weights in that order), such as `r-g` or
    /// `r-(g+b)/2` for a red laser on a white or grey scene: the scene's colour largely
    /// cancels and the laser's red stands out. Negative values are kept. Colour images only
    /// (EXR: channels `R`, `G` and `B`). A sample is clipped when the brightest channel of
    /// positive weight, averaged over the band like the profile, is at or above the saturation
    /// level (see [`ImageRows::clip_probes`]).
    Weighted([f64; 3]),
    /// `red-line`: a red laser line on a bright scene without a laser-off frame. The
    /// candidates come from where red dominates (`r-(g+b)/2` at the chroma's resolution,
    /// against a threshold from the row's median and MAD and its strongest redness), the
    /// location from the intensity `r+g+b` less its local level (a top-hat), scaled far down
    /// elsewhere. No sample counts as clipped. Colour images only (EXR: `R`, `G` and `B`).
    /// The rules are in the `red_line` module's source.
    RedLine,
}

impl fmt::Display for Channel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Channel::Red => f.write_str("red"),
            Channel::Green => f.write_str("green"),
            Channel::Blue => f.write_str("blue"),
            Channel::Luma => f.write_str("luma"),
            Channel::Index(i) => write!(f, "{i}"),
            Channel::RedLine => f.write_str("red-line"),
            Channel::Weighted(weights) => {
                // As parsed back by `FromStr`: `r-0.5*g-0.5*b`.
                let mut first = true;
                for (w, name) in weights.iter().zip(["r", "g", "b"]) {
                    if *w == 0.0 {
                        continue;
                    }
                    let sign = match (w.is_sign_negative(), first) {
                        (true, _) => "-",
                        (false, true) => "",
                        (false, false) => "+",
                    };
                    let size = w.abs();
                    if size == 1.0 {
                        write!(f, "{sign}{name}")?;
                    } else {
                        write!(f, "{sign}{size}*{name}")?;
                    }
                    first = false;
                }
                Ok(())
            }
        }
    }
}

impl FromStr for Channel {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "red" | "r" => Ok(Channel::Red),
            "green" | "g" => Ok(Channel::Green),
            "blue" | "b" => Ok(Channel::Blue),
            "luma" | "y" => Ok(Channel::Luma),
            "red-line" => Ok(Channel::RedLine),
            "" => Err(
                "empty channel: expected red, green, blue, luma, an index or a \
                       weighted sum of r, g, b such as r-g or r-(g+b)/2"
                    .to_string(),
            ),
            _ if s.bytes().all(|b| b.is_ascii_digit()) => s
                .parse()
                .map(Channel::Index)
                .map_err(|_| format!("channel index '{s}' is too large")),
            _ => match parse_weighted_sum(s)? {
                // A lone colour of weight 1 is that colour (grey images keep working).
                [1.0, 0.0, 0.0] => Ok(Channel::Red),
                [0.0, 1.0, 0.0] => Ok(Channel::Green),
                [0.0, 0.0, 1.0] => Ok(Channel::Blue),
                weights => Ok(Channel::Weighted(weights)),
            },
        }
    }
}

/// Which rows of an image to analyse.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default)]
pub enum RowSpec {
    /// Row `height / 2` (row 384 of a 768-row image: the dissertation's centre raster).
    #[default]
    Centre,
    /// These rows, in this order.
    List(Vec<usize>),
    /// Rows `first..=last`.
    Range {
        /// First row.
        first: usize,
        /// Last row, included.
        last: usize,
    },
    /// Every row, top to bottom.
    All,
}

impl RowSpec {
    /// The rows requested of an image of `height` rows, in output order; rows of a list or
    /// range may lie outside the image (they become error records).
    pub fn rows(&self, height: usize) -> Vec<usize> {
        match self {
            RowSpec::Centre => vec![height / 2],
            RowSpec::List(rows) => rows.clone(),
            RowSpec::Range { first, last } => (*first..=*last).collect(),
            RowSpec::All => (0..height).collect(),
        }
    }

    /// The rows requested when the height is unknown (the file cannot be read): `Some` for a
    /// list or a range, `None` for the centre row and all rows.
    pub fn known_rows(&self) -> Option<Vec<usize>> {
        match self {
            RowSpec::List(_) | RowSpec::Range { .. } => Some(self.rows(0)),
            RowSpec::Centre | RowSpec::All => None,
        }
    }
}

/// The profiles read from one image.
#[derive(Debug)]
pub struct ImageRows {
    /// Image width in pixels (the length of every profile).
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// Full scale of an integer image (255 or 65535); `None` for floating point.
    pub full_scale: Option<f64>,
    /// How many channels the file stores per pixel (grey 1, grey + alpha 2, RGB 3, RGBA 4;
    /// EXR: its channel count).
    pub channels: usize,
    /// One entry per requested row, in request order: the row and its profile (averaged over
    /// the band), or the row's error (out of range).
    pub rows: Vec<(usize, Result<Vec<f64>, PeakError>)>,
    /// For a [`Channel::Weighted`] profile, one entry per requested row (empty for a row in
    /// error): at each sample the brightest of the channels of positive weight, averaged over
    /// the band like the profile. A sample is clipped when its probe is at or above the
    /// saturation level: the profile's own value cannot say so, since `r - g` of a clipped red
    /// is below full scale. `None` for the other channels, whose own value is compared with
    /// the level.
    pub clip_probes: Option<Vec<Vec<f64>>>,
}

/// How a decoded row's bytes are laid out.
#[derive(Debug, Clone, Copy)]
enum SampleKind {
    U8,
    U16Be,
    U16Ne,
    F32Ne,
}

#[derive(Debug, Clone, Copy)]
struct Layout {
    channels: usize,
    kind: SampleKind,
    /// BMP stores blue, green, red.
    bgr: bool,
}

impl Layout {
    fn full_scale(&self) -> Option<f64> {
        match self.kind {
            SampleKind::U8 => Some(255.0),
            SampleKind::U16Be | SampleKind::U16Ne => Some(65535.0),
            SampleKind::F32Ne => None,
        }
    }

    /// The shape of an image of `width x height` pixels stored in this layout.
    fn shape(&self, width: usize, height: usize) -> ImageShape {
        ImageShape {
            width,
            height,
            full_scale: self.full_scale(),
            channels: self.channels,
        }
    }

    fn sample(&self, bytes: &[u8], index: usize) -> f64 {
        match self.kind {
            SampleKind::U8 => f64::from(bytes[index]),
            SampleKind::U16Be => {
                f64::from(u16::from_be_bytes([bytes[2 * index], bytes[2 * index + 1]]))
            }
            SampleKind::U16Ne => {
                f64::from(u16::from_ne_bytes([bytes[2 * index], bytes[2 * index + 1]]))
            }
            SampleKind::F32Ne => f64::from(f32::from_ne_bytes([
                bytes[4 * index],
                bytes[4 * index + 1],
                bytes[4 * index + 2],
                bytes[4 * index + 3],
            ])),
        }
    }

    /// Which stored channels make `channel`, with weights.
    fn weights(&self, channel: Channel, path: &Path) -> Result<Vec<(usize, f64)>, PeakError> {
        // Colour channels exist only in images of 3 or more channels; grey (+alpha) images
        // give their grey value for every colour.
        let colour = self.channels >= 3;
        let rgb = |k: usize| if self.bgr { 2 - k } else { k };
        Ok(match channel {
            // A difference of colours on a grey image would be a multiple of the grey value:
            // refused rather than silently meaningless.
            Channel::Weighted(_) | Channel::RedLine if !colour => {
                return Err(PeakError::ChannelMissing {
                    path: path.to_path_buf(),
                    channel: channel.to_string(),
                    channels: self.channels,
                });
            }
            Channel::Weighted(w) => colour_terms(w, rgb),
            // Red, green and blue in that order (see `BandAccumulator::add`).
            Channel::RedLine => colour_terms([1.0; 3], rgb),
            Channel::Red if colour => vec![(rgb(0), 1.0)],
            Channel::Green if colour => vec![(rgb(1), 1.0)],
            Channel::Blue if colour => vec![(rgb(2), 1.0)],
            Channel::Luma if colour => vec![(rgb(0), 0.299), (rgb(1), 0.587), (rgb(2), 0.114)],
            Channel::Red | Channel::Green | Channel::Blue | Channel::Luma => vec![(0, 1.0)],
            Channel::Index(k) if k < 3 && colour => vec![(rgb(k), 1.0)],
            Channel::Index(k) if k < self.channels => vec![(k, 1.0)],
            Channel::Index(_) => {
                return Err(PeakError::ChannelMissing {
                    path: path.to_path_buf(),
                    channel: channel.to_string(),
                    channels: self.channels,
                });
            }
        })
    }
}

/// The non-zero terms of red, green and blue weights, at the stored channel `index(colour)`.
fn colour_terms(weights: [f64; 3], index: impl Fn(usize) -> usize) -> Vec<(usize, f64)> {
    (0..3)
        .filter(|&k| weights[k] != 0.0)
        .map(|k| (index(k), weights[k]))
        .collect()
}

/// The stored channels whose clipping clips a sample of `channel`: those of positive weight
/// of a [`Channel::Weighted`]; `None` for the other channels (their value is compared with the
/// level itself).
fn probe_channels(channel: Channel, weights: &[(usize, f64)]) -> Option<Vec<usize>> {
    matches!(channel, Channel::Weighted(_) | Channel::RedLine)
        .then(|| weights.iter().filter(|t| t.1 > 0.0).map(|t| t.0).collect())
}

/// The size and sample format of an image, known once its header is read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ImageShape {
    pub(crate) width: usize,
    pub(crate) height: usize,
    /// 255 or 65535 for integer samples, `None` for floating point.
    pub(crate) full_scale: Option<f64>,
    /// Channels stored per pixel.
    pub(crate) channels: usize,
}

impl ImageRows {
    /// The image's size and sample format.
    pub(crate) fn shape(&self) -> ImageShape {
        ImageShape {
            width: self.width,
            height: self.height,
            full_scale: self.full_scale,
            channels: self.channels,
        }
    }
}

/// Receives each requested row as soon as the decoded rows of its band have streamed past,
/// so that a reader holds one decoded row (and the sums of the bands still open), never the
/// whole image.
pub(crate) trait RowVisitor {
    /// Called once, after the header and before any row: the image's shape, how many rows
    /// were requested, and whether each row comes with a clip probe
    /// ([`ImageRows::clip_probes`]).
    fn begin(&mut self, shape: ImageShape, requested: usize, probed: bool);

    /// Requested row `index` (in request order; rows arrive in image order) is image row
    /// `row`: its profile averaged over the band, or the row's error, and its clip probe
    /// when the channel has one (`None` for a row in error). The profile is the visitor's
    /// to change (it is overwritten afterwards).
    fn row(
        &mut self,
        index: usize,
        row: usize,
        profile: Result<&mut [f64], PeakError>,
        probe: Option<&[f64]>,
    );
}

/// One requested row's running sums.
struct BandTarget {
    row: usize,
    /// Decoded rows in its band (clipped to the image); 0 for a row outside the image.
    expected: usize,
    count: usize,
    sum: Vec<f64>,
    /// Running sum of the clip probe (see [`ImageRows::clip_probes`]); empty without one.
    probe: Vec<f64>,
    /// Handed to the visitor already.
    visited: bool,
}

/// Accumulates the band sums of the requested rows as decoded rows stream past, and hands
/// each to a [`RowVisitor`] when its band is complete.
struct BandAccumulator {
    width: usize,
    /// The requested rows' sums, in request order.
    targets: Vec<BandTarget>,
    /// The stored channels of the clip probe, if the profile has one.
    probe_channels: Option<Vec<usize>>,
    /// The channel, for the one made per row by its own rule ([`Channel::RedLine`]).
    channel: Channel,
    /// For each image row, the targets whose band holds it.
    by_row: Vec<Vec<usize>>,
    /// Last decoded row any target needs; decoding can stop after it.
    last_needed: Option<usize>,
    /// One decoded row of the channel, reused from row to row.
    values: Vec<f64>,
    /// One decoded row of the clip probe (empty without one), reused from row to row.
    probe: Vec<f64>,
    /// Buffers of finished band sums, reused by the next bands.
    spare: Vec<Vec<f64>>,
}

impl BandAccumulator {
    /// The sums of `rows` of an image of `shape` for `channel`, made of the stored channels
    /// `weights`; tells `visitor` the shape.
    fn new(
        shape: ImageShape,
        rows: &RowSpec,
        band: usize,
        channel: Channel,
        weights: &[(usize, f64)],
        visitor: &mut dyn RowVisitor,
    ) -> Self {
        let height = shape.height;
        let rows = rows.rows(height);
        let probe_channels = probe_channels(channel, weights);
        visitor.begin(shape, rows.len(), probe_channels.is_some());
        let mut by_row = vec![Vec::new(); height];
        let targets = rows
            .iter()
            .enumerate()
            .map(|(t, &row)| {
                let mut expected = 0;
                if row < height {
                    let band_rows = row.saturating_sub(band)..=(row + band).min(height - 1);
                    expected = band_rows.clone().count();
                    for contributors in &mut by_row[band_rows] {
                        contributors.push(t);
                    }
                }
                BandTarget {
                    row,
                    expected,
                    count: 0,
                    sum: Vec::new(),
                    probe: Vec::new(),
                    visited: false,
                }
            })
            .collect();
        let last_needed = by_row.iter().rposition(|t| !t.is_empty());
        Self {
            width: shape.width,
            targets,
            probe_channels,
            channel,
            by_row,
            last_needed,
            values: Vec::new(),
            probe: Vec::new(),
            spare: Vec::new(),
        }
    }

    fn needs(&self, row: usize) -> bool {
        self.by_row.get(row).is_some_and(|t| !t.is_empty())
    }

    fn add(
        &mut self,
        row: usize,
        bytes: &[u8],
        layout: &Layout,
        weights: &[(usize, f64)],
        visitor: &mut dyn RowVisitor,
    ) {
        let Some(targets) = self.by_row.get(row).filter(|t| !t.is_empty()) else {
            return;
        };
        let width = self.width;
        let values = &mut self.values;
        values.clear();
        if let ([(c, w)], SampleKind::U8) = (weights, layout.kind) {
            // One 8-bit channel (the common case): a strided copy, the same values as the
            // general sum below (which adds one product to -0.0).
            let (c, w) = (*c, *w);
            match layout.channels {
                3 => strided_channel::<3>(bytes, c, w, width, values),
                4 => strided_channel::<4>(bytes, c, w, width, values),
                channels => {
                    let pixels = bytes.chunks_exact(channels).take(width);
                    values.extend(pixels.map(|pixel| w * f64::from(pixel[c])));
                }
            }
        } else {
            values.extend((0..width).map(|x| {
                weights
                    .iter()
                    .map(|&(c, w)| w * layout.sample(bytes, x * layout.channels + c))
                    .sum::<f64>()
            }));
        }
        let probe = &mut self.probe;
        if let Some(channels) = &self.probe_channels {
            probe.clear();
            probe.extend((0..width).map(|x| {
                channels
                    .iter()
                    .map(|&c| layout.sample(bytes, x * layout.channels + c))
                    .fold(f64::NEG_INFINITY, f64::max)
            }));
        }
        if self.channel == Channel::RedLine {
            let colour =
                |u: usize, k: usize| layout.sample(bytes, u * layout.channels + weights[k].0);
            red_line_row(width, colour, values, probe);
        }
        let probed = self.probe_channels.is_some();
        if let [t] = targets[..]
            && self.targets[t].expected == 1
        {
            // A band of one row (the common case): the decoded row is the profile, handed
            // over without a copy (the average of one row, `v * 1.0`, is `v`).
            let target = &mut self.targets[t];
            target.visited = true;
            visitor.row(t, target.row, Ok(values), probed.then_some(&probe[..]));
            return;
        }
        for &t in targets {
            let target = &mut self.targets[t];
            if target.count == 0 {
                target.sum = self.spare.pop().unwrap_or_default();
                target.sum.clear();
                target.probe = self.spare.pop().unwrap_or_default();
                target.probe.clear();
            }
            add_into(&mut target.sum, values);
            if probed {
                add_into(&mut target.probe, probe);
            }
            target.count += 1;
            if target.count == target.expected {
                let scale = 1.0 / target.count as f64;
                for v in target.sum.iter_mut().chain(target.probe.iter_mut()) {
                    *v *= scale;
                }
                target.visited = true;
                visitor.row(
                    t,
                    target.row,
                    Ok(&mut target.sum),
                    probed.then_some(&target.probe[..]),
                );
                self.spare.push(std::mem::take(&mut target.sum));
                self.spare.push(std::mem::take(&mut target.probe));
            }
        }
    }

    /// Hands the rows not yet visited (outside the image, or not decoded) to `visitor` as
    /// errors.
    fn finish(self, path: &Path, visitor: &mut dyn RowVisitor) {
        let height = self.by_row.len();
        for (t, target) in self.targets.iter().enumerate() {
            if target.visited {
                continue;
            }
            let r = target.row;
            let err = if r >= height {
                PeakError::RowOutOfRange {
                    path: path.to_path_buf(),
                    row: r,
                    height,
                }
            } else {
                // Only when a decoder ended early; the decoders report that as an error.
                PeakError::Decode {
                    path: path.to_path_buf(),
                    detail: format!("row {r} was not decoded"),
                }
            };
            visitor.row(t, r, Err(err), None);
        }
    }
}

/// One entry of [`ImageRows::rows`]: the row and its profile, or its error.
type RowProfile = (usize, Result<Vec<f64>, PeakError>);

/// Collects the visited rows into [`ImageRows`].
#[derive(Default)]
struct CollectRows {
    shape: Option<ImageShape>,
    /// By request index; `None` until visited.
    rows: Vec<Option<RowProfile>>,
    probes: Option<Vec<Vec<f64>>>,
}

impl RowVisitor for CollectRows {
    fn begin(&mut self, shape: ImageShape, requested: usize, probed: bool) {
        self.shape = Some(shape);
        self.rows = (0..requested).map(|_| None).collect();
        self.probes = probed.then(|| vec![Vec::new(); requested]);
    }

    fn row(
        &mut self,
        index: usize,
        row: usize,
        profile: Result<&mut [f64], PeakError>,
        probe: Option<&[f64]>,
    ) {
        self.rows[index] = Some((row, profile.map(|p| p.to_vec())));
        if let (Some(probes), Some(probe)) = (&mut self.probes, probe) {
            probes[index] = probe.to_vec();
        }
    }
}

impl CollectRows {
    fn into_rows(self) -> ImageRows {
        let shape = self.shape.unwrap_or(ImageShape {
            width: 0,
            height: 0,
            full_scale: None,
            channels: 0,
        });
        ImageRows {
            width: shape.width,
            height: shape.height,
            full_scale: shape.full_scale,
            channels: shape.channels,
            // Every requested row is visited once, by `add` or by `finish`.
            rows: self.rows.into_iter().flatten().collect(),
            clip_probes: self.probes,
        }
    }
}

/// Adds `values` into the running `sum` (which starts empty).
fn add_into(sum: &mut Vec<f64>, values: &[f64]) {
    if sum.is_empty() {
        sum.extend_from_slice(values);
    } else {
        for (s, v) in sum.iter_mut().zip(values) {
            *s += v;
        }
    }
}

/// Largest image accepted, in pixels (16384 x 16384): a corrupt header cannot make the reader
/// allocate without bound.
const MAX_PIXELS: usize = 1 << 28;

fn check_size(path: &Path, width: usize, height: usize) -> Result<(), PeakError> {
    match width.checked_mul(height) {
        Some(pixels) if pixels <= MAX_PIXELS => Ok(()),
        _ => Err(PeakError::Decode {
            path: path.to_path_buf(),
            detail: format!(
                "image of {width} x {height} pixels is larger than the {MAX_PIXELS}-pixel limit"
            ),
        }),
    }
}

fn sniff(path: &Path) -> Result<Format, PeakError> {
    let io = |source| PeakError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut file = File::open(path).map_err(io)?;
    let mut head = [0u8; 8];
    let mut got = 0;
    while got < head.len() {
        let n = file.read(&mut head[got..]).map_err(io)?;
        if n == 0 {
            break;
        }
        got += n;
    }
    if got == 0 {
        return Err(PeakError::Empty {
            path: path.to_path_buf(),
        });
    }
    let head = &head[..got];
    Format::from_magic(head).ok_or_else(|| PeakError::UnsupportedFormat {
        path: path.to_path_buf(),
        detail: format!(
            "not a PNG, JPEG, BMP, TIFF or OpenEXR file (first bytes {})",
            head.iter().map(|b| format!("{b:02x}")).collect::<String>()
        ),
    })
}

/// An error naming `path` when the image in it is truncated ([`image_truncation`]).
fn check_complete(path: &Path) -> Result<(), PeakError> {
    let io = |source| PeakError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut file = BufReader::new(File::open(path).map_err(io)?);
    match image_truncation(&mut file).map_err(io)? {
        Some(detail) => Err(PeakError::Decode {
            path: path.to_path_buf(),
            detail,
        }),
        None => Ok(()),
    }
}

/// Reads the profiles of `rows` (each averaged over rows `row - band ..= row + band`, clipped
/// to the image) of `channel` from the image at `path`.
///
/// # Errors
/// A [`PeakError`] naming the file when it cannot be opened, is empty, is not an image of a
/// supported format, cannot be decoded (corrupt or truncated), or lacks the channel. Rows
/// outside the image are per-row errors inside the result.
pub fn read_rows(
    path: &Path,
    channel: Channel,
    rows: &RowSpec,
    band: usize,
) -> Result<ImageRows, PeakError> {
    let mut collected = CollectRows::default();
    visit_rows(path, channel, rows, band, &mut collected)?;
    Ok(collected.into_rows())
}

/// [`read_rows`], handing each row to `visitor` as soon as it is decoded instead of
/// collecting them: decode once, detect many rows, with one decoded row in memory.
///
/// # Errors
/// As [`read_rows`]; rows visited before an error that stops the read are to be discarded.
pub(crate) fn visit_rows(
    path: &Path,
    channel: Channel,
    rows: &RowSpec,
    band: usize,
    visitor: &mut dyn RowVisitor,
) -> Result<(), PeakError> {
    let format = sniff(path)?;
    // A decoder pads an image that ends early, and the row-by-row readers stop before the end.
    check_complete(path)?;
    match format {
        Format::Png => read_png_streaming(path, channel, rows, band, visitor),
        Format::Bmp => {
            if read_bmp_seeking(path, channel, rows, band, visitor)? {
                Ok(())
            } else {
                decode_whole(path, channel, rows, band, visitor)
            }
        }
        Format::Jpeg | Format::Tiff => decode_whole(path, channel, rows, band, visitor),
        Format::Exr => read_exr(path, channel, rows, band, visitor),
    }
}

/// Reads rows through `image`, decoding the whole file (the fallback for every format).
///
/// # Errors
/// As [`read_rows`].
pub fn read_decoded(
    path: &Path,
    channel: Channel,
    rows: &RowSpec,
    band: usize,
) -> Result<ImageRows, PeakError> {
    check_complete(path)?;
    let mut collected = CollectRows::default();
    decode_whole(path, channel, rows, band, &mut collected)?;
    Ok(collected.into_rows())
}

/// [`read_decoded`] on a file already checked complete.
fn decode_whole(
    path: &Path,
    channel: Channel,
    rows: &RowSpec,
    band: usize,
    visitor: &mut dyn RowVisitor,
) -> Result<(), PeakError> {
    let reader = image::ImageReader::open(path)
        .map_err(|source| PeakError::Io {
            path: path.to_path_buf(),
            source,
        })?
        .with_guessed_format()
        .map_err(|source| PeakError::Io {
            path: path.to_path_buf(),
            source,
        })?;
    let img = reader.decode().map_err(|e| match e {
        image::ImageError::Unsupported(u) => PeakError::UnsupportedFormat {
            path: path.to_path_buf(),
            detail: u.to_string(),
        },
        other => PeakError::Decode {
            path: path.to_path_buf(),
            detail: other.to_string(),
        },
    })?;
    let color = img.color();
    let channels = usize::from(color.channel_count());
    let kind = match color.bytes_per_pixel() / color.channel_count() {
        1 => SampleKind::U8,
        2 => SampleKind::U16Ne,
        _ => SampleKind::F32Ne,
    };
    let layout = Layout {
        channels,
        kind,
        bgr: false,
    };
    let (width, height) = (img.width() as usize, img.height() as usize);
    let weights = layout.weights(channel, path)?;
    check_size(path, width, height)?;
    let shape = layout.shape(width, height);
    let mut acc = BandAccumulator::new(shape, rows, band, channel, &weights, visitor);
    let bytes = img.as_bytes();
    let stride = width * usize::from(color.bytes_per_pixel());
    for r in 0..height {
        if acc.needs(r) {
            acc.add(
                r,
                &bytes[r * stride..(r + 1) * stride],
                &layout,
                &weights,
                visitor,
            );
        }
    }
    acc.finish(path, visitor);
    Ok(())
}

/// An I/O error while reading `path`: running out of data is a truncated (undecodable) file,
/// anything else an I/O error.
fn read_error(path: &Path, source: std::io::Error) -> PeakError {
    if source.kind() == std::io::ErrorKind::UnexpectedEof {
        PeakError::Decode {
            path: path.to_path_buf(),
            detail: format!("file is truncated ({source})"),
        }
    } else {
        PeakError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

fn png_error(path: &Path, e: png::DecodingError) -> PeakError {
    match e {
        png::DecodingError::IoError(source) => read_error(path, source),
        other => PeakError::Decode {
            path: path.to_path_buf(),
            detail: other.to_string(),
        },
    }
}

/// Reads rows of a PNG row by row, stopping after the last row needed.
fn read_png_streaming(
    path: &Path,
    channel: Channel,
    rows: &RowSpec,
    band: usize,
    visitor: &mut dyn RowVisitor,
) -> Result<(), PeakError> {
    let file = File::open(path).map_err(|source| PeakError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut decoder = png::Decoder::new(BufReader::new(file));
    decoder.set_transformations(png::Transformations::EXPAND);
    decoder.set_ignore_text_chunk(true);
    let mut reader = decoder.read_info().map_err(|e| png_error(path, e))?;
    if reader.info().interlaced {
        // Adam7 rows arrive out of order: decode the whole image.
        return decode_whole(path, channel, rows, band, visitor);
    }
    let (color, depth) = reader.output_color_type();
    let layout = Layout {
        channels: color.samples(),
        kind: if depth == png::BitDepth::Sixteen {
            SampleKind::U16Be
        } else {
            SampleKind::U8
        },
        bgr: false,
    };
    let info = reader.info();
    let (width, height) = (info.width as usize, info.height as usize);
    let weights = layout.weights(channel, path)?;
    check_size(path, width, height)?;
    let shape = layout.shape(width, height);
    let mut acc = BandAccumulator::new(shape, rows, band, channel, &weights, visitor);
    if let Some(last) = acc.last_needed {
        for r in 0..=last {
            let row = reader.next_row().map_err(|e| png_error(path, e))?;
            let Some(row) = row else {
                return Err(PeakError::Decode {
                    path: path.to_path_buf(),
                    detail: format!("image data ends before row {r}"),
                });
            };
            if acc.needs(r) {
                acc.add(r, row.data(), &layout, &weights, visitor);
            }
        }
    }
    acc.finish(path, visitor);
    Ok(())
}

fn le_u16(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}

fn le_u32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// Reads rows of an uncompressed 24- or 32-bit BMP by seeking to them; `Ok(false)` for any
/// other kind of BMP (to be decoded whole instead).
fn read_bmp_seeking(
    path: &Path,
    channel: Channel,
    rows: &RowSpec,
    band: usize,
    visitor: &mut dyn RowVisitor,
) -> Result<bool, PeakError> {
    let io = |source| PeakError::Io {
        path: path.to_path_buf(),
        source,
    };
    let corrupt = |detail: String| PeakError::Decode {
        path: path.to_path_buf(),
        detail,
    };
    let mut file = File::open(path).map_err(io)?;
    let file_len = file.metadata().map_err(io)?.len();
    let mut header = [0u8; 54];
    file.read_exact(&mut header)
        .map_err(|_| corrupt("BMP header is truncated".to_string()))?;
    let data_offset = u64::from(le_u32(&header, 10));
    let dib_size = le_u32(&header, 14);
    let width = le_u32(&header, 18) as i32;
    let raw_height = le_u32(&header, 22) as i32;
    let bpp = le_u16(&header, 28);
    let compression = le_u32(&header, 30);
    // BI_RGB, or BI_BITFIELDS with a 32-bit BITMAPV4/V5 header (masks assumed standard BGRA
    // only when the decoder would agree: otherwise decode whole).
    if dib_size < 40
        || compression != 0
        || !(bpp == 24 || bpp == 32)
        || width <= 0
        || raw_height == 0
    {
        return Ok(false);
    }
    let width = width as usize;
    let height = raw_height.unsigned_abs() as usize;
    let bottom_up = raw_height > 0;
    let bytes_pp = usize::from(bpp / 8);
    check_size(path, width, height)?;
    let stride = (width * bytes_pp).div_ceil(4) * 4;
    let needed = data_offset + (stride * height) as u64;
    if file_len < needed {
        return Err(corrupt(format!(
            "BMP is truncated: {file_len} bytes, its header needs {needed}"
        )));
    }
    let layout = Layout {
        channels: bytes_pp,
        kind: SampleKind::U8,
        bgr: true,
    };
    let weights = layout.weights(channel, path)?;
    let shape = layout.shape(width, height);
    let mut acc = BandAccumulator::new(shape, rows, band, channel, &weights, visitor);
    let mut buf = vec![0u8; stride];
    if let Some(last) = acc.last_needed {
        for r in 0..=last {
            if !acc.needs(r) {
                continue;
            }
            let stored = if bottom_up { height - 1 - r } else { r };
            file.seek(SeekFrom::Start(data_offset + (stored * stride) as u64))
                .map_err(io)?;
            file.read_exact(&mut buf).map_err(io)?;
            acc.add(r, &buf, &layout, &weights, visitor);
        }
    }
    acc.finish(path, visitor);
    Ok(true)
}

/// Reads rows of the first layer of an OpenEXR file (every sample converted to f64).
fn read_exr(
    path: &Path,
    channel: Channel,
    rows: &RowSpec,
    band: usize,
    visitor: &mut dyn RowVisitor,
) -> Result<(), PeakError> {
    use exr::prelude::*;
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .map_err(|e| match e {
            exr::error::Error::NotSupported(what) => PeakError::UnsupportedFormat {
                path: path.to_path_buf(),
                detail: format!("OpenEXR feature not supported: {what}"),
            },
            exr::error::Error::Io(source) => read_error(path, source),
            other => PeakError::Decode {
                path: path.to_path_buf(),
                detail: other.to_string(),
            },
        })?;
    let layer = &image.layer_data;
    let (width, height) = (layer.size.width(), layer.size.height());
    let list = &layer.channel_data.list;
    let find = |names: &[&str]| {
        names.iter().find_map(|want| {
            list.iter().position(|c| {
                let name = c.name.to_string();
                name == *want || name.ends_with(&format!(".{want}"))
            })
        })
    };
    let missing = || PeakError::ChannelMissing {
        path: path.to_path_buf(),
        channel: channel.to_string(),
        channels: list.len(),
    };
    let weights: Vec<(usize, f64)> = match channel {
        Channel::Red => vec![(find(&["R", "Y"]).ok_or_else(missing)?, 1.0)],
        Channel::Green => vec![(find(&["G", "Y"]).ok_or_else(missing)?, 1.0)],
        Channel::Blue => vec![(find(&["B", "Y"]).ok_or_else(missing)?, 1.0)],
        Channel::Luma => match find(&["Y"]) {
            Some(y) => vec![(y, 1.0)],
            None => vec![
                (find(&["R"]).ok_or_else(missing)?, 0.299),
                (find(&["G"]).ok_or_else(missing)?, 0.587),
                (find(&["B"]).ok_or_else(missing)?, 0.114),
            ],
        },
        Channel::Weighted(_) | Channel::RedLine => {
            let w = match channel {
                Channel::Weighted(w) => w,
                _ => [1.0; 3],
            };
            let rgb = [find(&["R"]), find(&["G"]), find(&["B"])];
            let mut terms = Vec::new();
            for (k, stored) in rgb.into_iter().enumerate() {
                if w[k] != 0.0 {
                    terms.push((stored.ok_or_else(missing)?, w[k]));
                }
            }
            terms
        }
        Channel::Index(k) if k < list.len() => vec![(k, 1.0)],
        Channel::Index(_) => return Err(missing()),
    };
    // Re-pack the chosen channels of each needed row as interleaved native f32.
    let layout = Layout {
        channels: weights.len(),
        kind: SampleKind::F32Ne,
        bgr: false,
    };
    let packed_weights: Vec<(usize, f64)> = weights
        .iter()
        .enumerate()
        .map(|(k, &(_, w))| (k, w))
        .collect();
    check_size(path, width, height)?;
    let shape = ImageShape {
        width,
        height,
        full_scale: None,
        channels: list.len(),
    };
    let mut acc = BandAccumulator::new(shape, rows, band, channel, &packed_weights, visitor);
    let mut buf = Vec::with_capacity(width * weights.len() * 4);
    for r in 0..height {
        if !acc.needs(r) {
            continue;
        }
        buf.clear();
        for x in 0..width {
            for &(c, _) in &weights {
                let v = list[c]
                    .sample_data
                    .value_by_flat_index(r * width + x)
                    .to_f32();
                buf.extend_from_slice(&v.to_ne_bytes());
            }
        }
        acc.add(r, &buf, &layout, &packed_weights, visitor);
    }
    acc.finish(path, visitor);
    Ok(())
}

/// Appends `w * pixel[c]` of the first `width` pixels of `N` 8-bit channels in `bytes`: with the
/// stride a constant the compiler vectorises the copy (with `chunks_exact(channels)` it could
/// not).
fn strided_channel<const N: usize>(
    bytes: &[u8],
    c: usize,
    w: f64,
    width: usize,
    values: &mut Vec<f64>,
) {
    debug_assert!(c < N, "channel {c} of {N}");
    let (pixels, _) = bytes.as_chunks::<N>();
    // Never changes `c` (a channel of the layout): it lets the compiler drop the bounds check.
    let c = c.min(N - 1);
    values.extend(
        pixels
            .iter()
            .take(width)
            .map(|pixel| w * f64::from(pixel[c])),
    );
}
