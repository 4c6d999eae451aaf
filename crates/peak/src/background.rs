//! Laser-off background frames: a frame of the same scene without the laser, subtracted from
//! each laser image's rows so that what is left is the laser's own light.
//!
//! A bright scene (white paper, a printed chessboard, a lit pipe wall) can outshine the laser
//! in its own colour; the dissertation's robot therefore took a second image beside each laser
//! image (letter `B` instead of `L` in its file names). The frame is read with the laser
//! image's channel, rows and band, and its profile subtracted from the laser image's, in
//! floating point: negative values are kept. Channels are combined first and the combined
//! profiles subtracted, which in exact arithmetic is the same as subtracting per channel (the
//! channel sum and the band average are linear) and costs one subtraction per sample.
//!
//! Clipping stays the laser image's: a sample is clipped when the laser image's sample (its
//! clip probe for a weighted channel, [`crate::ImageRows::clip_probes`]) is at or above the
//! saturation level. The detector takes clipping as a level, so each such row gets the level
//! of its lowest clipped sample in the subtracted profile; every clipped sample lies at or
//! above it, and so does any unclipped sample as high, which is then left out of `gauss-fit`
//! too. That is conservative: every sample so marked truly has a value at or above the level.

use std::path::{Path, PathBuf};
use std::str::FromStr;

use crate::raster::{ImageRows, ImageShape, RowVisitor, read_rows, visit_rows};
use crate::{PeakError, PeakOptions};

/// Where each image's laser-off frame comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum Background {
    /// One frame subtracted from every image.
    Frame(PathBuf),
    /// Each image's own frame, named from the image's file name.
    Pattern(BackgroundPattern),
}

/// How an image's background frame is named from the image's file name, in the image's
/// folder. Parsed from `seed` or a template ([`FromStr`]).
///
/// ```
/// use std::path::Path;
/// use laserprof_peak::BackgroundPattern;
/// let seed: BackgroundPattern = "seed".parse().unwrap();
/// assert_eq!(seed.frame_for(Path::new("scan/12FL37.png")).unwrap(), Path::new("scan/12FB37.png"));
/// let off: BackgroundPattern = "dark/{stem/_on/_off}.{ext}".parse().unwrap();
/// assert_eq!(off.frame_for(Path::new("a/board_on.png")).unwrap(), Path::new("a/dark/board_off.png"));
/// ```
#[derive(Debug, Clone, PartialEq)]
pub enum BackgroundPattern {
    /// The dissertation's names `{stop}{F|R}L{angular stop}.{ext}`: the `B` image of the same
    /// stop, head and angular stop (`12FL37.png` -> `12FB37.png`), same extension.
    Seed,
    /// A template of literal text and fields.
    Template(Vec<TemplatePiece>),
}

/// One piece of a [`BackgroundPattern::Template`].
#[derive(Debug, Clone, PartialEq)]
pub enum TemplatePiece {
    /// Text copied as is.
    Literal(String),
    /// A field of the image's file name, with the last occurrence of `from` replaced by `to`
    /// when `replace` is given.
    Field {
        /// Which part of the name.
        field: NameField,
        /// `(from, to)`: the substitution.
        replace: Option<(String, String)>,
    },
}

/// A part of an image's file name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NameField {
    /// The whole file name, `board_on.png`.
    Name,
    /// The name without its extension, `board_on`.
    Stem,
    /// The extension without the dot, `png`.
    Ext,
}

impl NameField {
    fn key(self) -> &'static str {
        match self {
            NameField::Name => "name",
            NameField::Stem => "stem",
            NameField::Ext => "ext",
        }
    }
}

/// The template syntax, for error messages.
const TEMPLATE_HELP: &str = "expected `seed` or a template of text and {name}, {stem}, {ext} \
     (each optionally {stem/FROM/TO}: the last FROM replaced by TO), such as \
     {stem/_on/_off}.{ext} or dark/{name}";

impl FromStr for BackgroundPattern {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "seed" {
            return Ok(BackgroundPattern::Seed);
        }
        let bad = |what: String| format!("background pattern '{s}': {what}; {TEMPLATE_HELP}");
        let mut pieces = Vec::new();
        let mut rest = s;
        while !rest.is_empty() {
            match rest.find(['{', '}']) {
                Some(0) if rest.starts_with('}') => return Err(bad("unmatched '}'".into())),
                Some(0) => {
                    let close = rest
                        .find('}')
                        .ok_or_else(|| bad("unclosed '{'".to_string()))?;
                    pieces.push(parse_field(&rest[1..close]).map_err(bad)?);
                    rest = &rest[close + 1..];
                }
                Some(at) => {
                    pieces.push(TemplatePiece::Literal(rest[..at].to_string()));
                    rest = &rest[at..];
                }
                None => {
                    pieces.push(TemplatePiece::Literal(rest.to_string()));
                    rest = "";
                }
            }
        }
        if !pieces
            .iter()
            .any(|p| matches!(p, TemplatePiece::Field { .. }))
        {
            return Err(bad(
                "it has no field, so it names one file for every image (use --background FILE)"
                    .into(),
            ));
        }
        Ok(BackgroundPattern::Template(pieces))
    }
}

/// Parses the inside of `{...}`: `stem` or `stem/FROM/TO`.
fn parse_field(inside: &str) -> Result<TemplatePiece, String> {
    let mut parts = inside.split('/');
    let key = parts.next().unwrap_or_default();
    let field = [NameField::Name, NameField::Stem, NameField::Ext]
        .into_iter()
        .find(|f| f.key() == key)
        .ok_or_else(|| format!("unknown field '{{{inside}}}'"))?;
    let replace = match (parts.next(), parts.next(), parts.next()) {
        (None, _, _) => None,
        (Some(""), _, _) => return Err(format!("'{{{inside}}}' replaces an empty text")),
        (Some(from), Some(to), None) => Some((from.to_string(), to.to_string())),
        _ => return Err(format!("'{{{inside}}}' is not {{{key}/FROM/TO}}")),
    };
    Ok(TemplatePiece::Field { field, replace })
}

impl BackgroundPattern {
    /// The background frame of the image at `image`: a file in the image's folder (or below it,
    /// or elsewhere when the template gives an absolute path).
    ///
    /// # Errors
    /// A message saying why the pattern does not apply: the name is not UTF-8, not of the
    /// dissertation's form (`seed`), lacks the text to replace or an extension, or the pattern
    /// names the image itself.
    pub fn frame_for(&self, image: &Path) -> Result<PathBuf, String> {
        let name = image
            .file_name()
            .and_then(|n| n.to_str())
            .ok_or_else(|| "the file name is not UTF-8 text".to_string())?;
        let frame_name = match self {
            BackgroundPattern::Seed => seed_backlight_name(name)?,
            BackgroundPattern::Template(pieces) => {
                let mut out = String::new();
                for piece in pieces {
                    match piece {
                        TemplatePiece::Literal(text) => out.push_str(text),
                        TemplatePiece::Field { field, replace } => {
                            out.push_str(&field_text(name, *field, replace.as_ref())?);
                        }
                    }
                }
                out
            }
        };
        let frame = image.with_file_name(&frame_name);
        if frame == image {
            return Err(format!("the pattern names the image itself ({frame_name})"));
        }
        Ok(frame)
    }
}

fn field_text(
    name: &str,
    field: NameField,
    replace: Option<&(String, String)>,
) -> Result<String, String> {
    let dot = name.rfind('.').filter(|&at| at > 0);
    let text = match (field, dot) {
        (NameField::Name, _) => name,
        (NameField::Stem, Some(at)) => &name[..at],
        (NameField::Stem, None) => name,
        (NameField::Ext, Some(at)) => &name[at + 1..],
        (NameField::Ext, None) => return Err(format!("'{name}' has no extension for {{ext}}")),
    };
    match replace {
        None => Ok(text.to_string()),
        Some((from, to)) => {
            let at = text.rfind(from.as_str()).ok_or_else(|| {
                format!(
                    "'{text}' (its {{{}}}) holds no '{from}' to replace",
                    field.key()
                )
            })?;
            Ok(format!("{}{to}{}", &text[..at], &text[at + from.len()..]))
        }
    }
}

/// The dissertation's backlight image beside a laser image: `12FL37.png` -> `12FB37.png`
/// (the letter's case kept; digits may be zero-padded).
fn seed_backlight_name(name: &str) -> Result<String, String> {
    let not_seed = || {
        format!(
            "'{name}' is not a laser image named as the dissertation's robot names them, \
             {{stop}}{{F|R}}L{{angular stop}}.{{ext}} such as 12FL37.png"
        )
    };
    let bytes = name.as_bytes();
    let stop_digits = bytes.iter().take_while(|b| b.is_ascii_digit()).count();
    let light = stop_digits + 1;
    if stop_digits == 0
        || !matches!(bytes.get(stop_digits), Some(b'F' | b'f' | b'R' | b'r'))
        || !bytes.get(light).is_some_and(|b| b.is_ascii_alphabetic())
    {
        return Err(not_seed());
    }
    let angle_digits = bytes[light + 1..]
        .iter()
        .take_while(|b| b.is_ascii_digit())
        .count();
    if angle_digits == 0 || bytes.get(light + 1 + angle_digits) != Some(&b'.') {
        return Err(not_seed());
    }
    let backlight = match bytes[light] {
        b'L' => "B",
        b'l' => "b",
        b'B' | b'b' => {
            return Err(format!(
                "'{name}' is a backlight (B) image itself: give the laser (L) images only"
            ));
        }
        _ => return Err(not_seed()),
    };
    Ok(format!(
        "{}{backlight}{}",
        &name[..light],
        &name[light + 1..]
    ))
}

/// The background frames of a run, read once where they are shared.
pub(crate) enum BackgroundFrames {
    /// No background subtraction.
    None,
    /// One frame for every image, read once (or its error, reported on every image).
    Fixed {
        path: PathBuf,
        frame: Result<ImageRows, String>,
    },
    /// Each image's own frame, read with the image.
    PerImage(BackgroundPattern),
}

/// Which frame, if any, is subtracted from the image being read.
enum Frame<'a> {
    /// No background: the profiles as read.
    None,
    /// The frame, read once for the run or with this image.
    Rows(FrameRows<'a>),
    /// The frame could not be named, read or matched: the image's error, once the image
    /// itself has read without error.
    Failed(PeakError),
}

/// A frame's rows: the run's fixed frame, or the image's own.
enum FrameRows<'a> {
    Fixed(&'a ImageRows),
    Own(ImageRows),
}

impl FrameRows<'_> {
    fn rows(&self) -> &ImageRows {
        match self {
            FrameRows::Fixed(rows) => rows,
            FrameRows::Own(rows) => rows,
        }
    }
}

/// The [`RowVisitor`] of a laser image: subtracts its frame and hands each row, with the
/// saturation level its detector is to use, to `on_row`.
struct LaserVisitor<'a, F> {
    path: &'a Path,
    options: &'a PeakOptions,
    frames: &'a BackgroundFrames,
    frame: Frame<'a>,
    /// The detector's level, or the image's full scale.
    saturation: Option<f64>,
    on_row: F,
}

impl<F> RowVisitor for LaserVisitor<'_, F>
where
    F: FnMut(usize, usize, Result<&[f64], PeakError>, Option<f64>),
{
    fn begin(&mut self, shape: ImageShape, _requested: usize, _probed: bool) {
        self.saturation = self.options.detector.saturation.or(shape.full_scale);
        self.frame = match self.frames.frame_for(self.path, self.options) {
            Ok(None) => Frame::None,
            Ok(Some((frame_path, frame))) => {
                match check_match(self.path, shape, &frame_path, frame.rows().shape()) {
                    Ok(()) => Frame::Rows(frame),
                    Err(err) => Frame::Failed(err),
                }
            }
            Err(err) => Frame::Failed(err),
        };
    }

    fn row(
        &mut self,
        index: usize,
        row: usize,
        profile: Result<&mut [f64], PeakError>,
        probe: Option<&[f64]>,
    ) {
        let saturation = self.saturation;
        match (&self.frame, profile) {
            (Frame::Failed(_), _) => {}
            (_, Err(err)) => (self.on_row)(index, row, Err(err), None),
            (Frame::None, Ok(laser)) => {
                // Difference channels carry their own clip level per row.
                let level = match probe {
                    Some(probe) => clip_level(laser, probe, saturation),
                    None => saturation,
                };
                (self.on_row)(index, row, Ok(laser), level);
            }
            (Frame::Rows(frame), Ok(laser)) => match &frame.rows().rows[index].1 {
                Ok(dark) => {
                    let level = subtract(laser, dark, probe, saturation);
                    (self.on_row)(index, row, Ok(laser), level);
                }
                Err(e) => {
                    let err = PeakError::Background {
                        path: self.path.to_path_buf(),
                        detail: format!("row {row}: {e}"),
                    };
                    (self.on_row)(index, row, Err(err), None);
                }
            },
        }
    }
}

impl BackgroundFrames {
    /// Reads the fixed frame of `options`, if it has one.
    pub(crate) fn prepare(options: &PeakOptions) -> Self {
        match &options.background {
            None => BackgroundFrames::None,
            Some(Background::Frame(path)) => BackgroundFrames::Fixed {
                path: path.clone(),
                frame: read_rows(path, options.channel, &options.rows, options.band)
                    .map_err(|e| e.to_string()),
            },
            Some(Background::Pattern(pattern)) => BackgroundFrames::PerImage(pattern.clone()),
        }
    }

    /// The frame of the laser image at `path`, if the run subtracts one.
    fn frame_for(
        &self,
        path: &Path,
        options: &PeakOptions,
    ) -> Result<Option<(PathBuf, FrameRows<'_>)>, PeakError> {
        match self {
            BackgroundFrames::None => Ok(None),
            BackgroundFrames::Fixed {
                path: frame_path,
                frame,
            } => match frame {
                Ok(frame) => Ok(Some((frame_path.clone(), FrameRows::Fixed(frame)))),
                Err(detail) => Err(PeakError::Background {
                    path: path.to_path_buf(),
                    detail: detail.clone(),
                }),
            },
            BackgroundFrames::PerImage(pattern) => {
                let frame_path =
                    pattern
                        .frame_for(path)
                        .map_err(|detail| PeakError::BackgroundName {
                            path: path.to_path_buf(),
                            detail,
                        })?;
                let frame = read_rows(&frame_path, options.channel, &options.rows, options.band)
                    .map_err(|e| PeakError::Background {
                        path: path.to_path_buf(),
                        detail: e.to_string(),
                    })?;
                Ok(Some((frame_path, FrameRows::Own(frame))))
            }
        }
    }

    /// Reads the rows of the laser image at `path`, subtracts its background frame and hands
    /// each requested row to `on_row(index, row, profile, saturation)` as it is decoded:
    /// `index` in request order, the profile (or the row's error), and the level at or above
    /// which its samples are clipped (the detector's saturation level, or for difference
    /// channels and subtracted rows the row's own level, `None` when nothing is clipped).
    ///
    /// # Errors
    /// The image's own read errors, and, naming the image: a frame that cannot be named or
    /// read, or whose size, bit depth or channel count differs from the image's. Rows handed
    /// over before an error are to be discarded.
    pub(crate) fn read_laser_rows<F>(
        &self,
        path: &Path,
        options: &PeakOptions,
        on_row: F,
    ) -> Result<(), PeakError>
    where
        F: FnMut(usize, usize, Result<&[f64], PeakError>, Option<f64>),
    {
        let mut visitor = LaserVisitor {
            path,
            options,
            frames: self,
            frame: Frame::None,
            saturation: None,
            on_row,
        };
        visit_rows(
            path,
            options.channel,
            &options.rows,
            options.band,
            &mut visitor,
        )?;
        match visitor.frame {
            Frame::Failed(err) => Err(err),
            Frame::None | Frame::Rows(_) => Ok(()),
        }
    }
}

/// An error unless the frame has the image's size, bit depth and channel count.
fn check_match(
    path: &Path,
    image: ImageShape,
    frame_path: &Path,
    frame: ImageShape,
) -> Result<(), PeakError> {
    let describe = |shape: ImageShape| {
        let depth = match shape.full_scale {
            Some(255.0) => "8-bit".to_string(),
            Some(65535.0) => "16-bit".to_string(),
            Some(other) => format!("full scale {other}"),
            None => "floating-point".to_string(),
        };
        format!(
            "{} x {} pixels, {depth}, {} channel(s)",
            shape.width, shape.height, shape.channels
        )
    };
    let (ours, theirs) = (describe(image), describe(frame));
    if ours == theirs {
        Ok(())
    } else {
        Err(PeakError::BackgroundMismatch {
            path: path.to_path_buf(),
            background: frame_path.to_path_buf(),
            detail: format!("the frame is {theirs}, the image {ours}"),
        })
    }
}

/// Subtracts `dark` from `laser` in place and returns the row's clip level in the result: the
/// lowest result among the samples clipped in the laser image (its `probe`, or its own
/// value), `None` when none is.
fn subtract(
    laser: &mut [f64],
    dark: &[f64],
    probe: Option<&[f64]>,
    saturation: Option<f64>,
) -> Option<f64> {
    let mut level = None::<f64>;
    for (i, (v, d)) in laser.iter_mut().zip(dark).enumerate() {
        let clipped = saturation.is_some_and(|s| probe.map_or(*v, |p| p[i]) >= s);
        *v -= d;
        if clipped {
            level = Some(level.map_or(*v, |l| l.min(*v)));
        }
    }
    level
}

/// The clip level of a weighted-channel row without background: the lowest profile value
/// among the samples whose probe is at or above `saturation`.
fn clip_level(profile: &[f64], probe: &[f64], saturation: Option<f64>) -> Option<f64> {
    let saturation = saturation?;
    profile
        .iter()
        .zip(probe)
        .filter(|(_, p)| **p >= saturation)
        .map(|(v, _)| *v)
        .reduce(f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(pattern: &str, image: &str) -> Result<PathBuf, String> {
        pattern
            .parse::<BackgroundPattern>()?
            .frame_for(Path::new(image))
    }

    #[test]
    fn seed_pairs_each_laser_image_with_the_backlight_image_of_its_stop() {
        assert_eq!(
            frame("seed", "scan/12FL37.png").unwrap(),
            Path::new("scan/12FB37.png")
        );
        assert_eq!(
            frame("seed", "003rl007.BMP").unwrap(),
            Path::new("003rb007.BMP")
        );
        let err = frame("seed", "scan/12FB37.png").unwrap_err();
        assert!(err.contains("backlight (B) image itself"), "{err}");
        for odd in [
            "FL37.png",
            "12XL37.png",
            "12FL.png",
            "12FL37",
            "12FZ37.png",
            "12FL3x.png",
        ] {
            let err = frame("seed", odd).unwrap_err();
            assert!(
                err.contains("{stop}{F|R}L{angular stop}.{ext}"),
                "{odd}: {err}"
            );
        }
    }

    #[test]
    fn templates_substitute_fields_in_the_images_folder() {
        assert_eq!(
            frame("{stem}-dark.{ext}", "a/b/x.y.png").unwrap(),
            Path::new("a/b/x.y-dark.png")
        );
        assert_eq!(
            frame("off/{name}", "img_01.tif").unwrap(),
            Path::new("off/img_01.tif")
        );
        assert_eq!(
            frame("/frames/{stem/on/off}.png", "d/on_on_3.png").unwrap(),
            Path::new("/frames/on_off_3.png")
        );
        assert_eq!(
            frame("{name/_laser/}", "d/p_laser.png").unwrap(),
            Path::new("d/p.png")
        );
        let err = frame("{stem/_on/_off}.{ext}", "d/p.png").unwrap_err();
        assert!(err.contains("'p' (its {stem}) holds no '_on'"), "{err}");
        assert!(
            frame("{stem}.{ext}", "d/noext")
                .unwrap_err()
                .contains("no extension")
        );
        assert!(
            frame("{name}", "d/p.png")
                .unwrap_err()
                .contains("the image itself")
        );
    }

    #[test]
    fn bad_templates_are_refused_with_the_syntax() {
        let err = |s: &str| s.parse::<BackgroundPattern>().unwrap_err();
        assert!(err("dark.png").contains("no field"));
        assert!(err("{stem").contains("unclosed '{'"));
        assert!(err("x}{stem}").contains("unmatched '}'"));
        assert!(err("{base}.png").contains("unknown field '{base}'"));
        assert!(err("{stem//x}").contains("replaces an empty text"));
        assert!(err("{stem/a}").contains("is not {stem/FROM/TO}"));
        assert!(err("{stem/a/b/c}").contains("{stem/FROM/TO}"));
        assert!(err("").contains("expected `seed` or a template"));
    }

    #[test]
    fn subtraction_keeps_negatives_and_the_laser_images_clipping() {
        let mut laser = vec![10.0, 255.0, 255.0, 200.0];
        let dark = vec![12.0, 180.0, 100.0, 50.0];
        // Plain channel: the laser's own value is compared with the level.
        let level = subtract(&mut laser, &dark, None, Some(255.0));
        assert_eq!(laser, vec![-2.0, 75.0, 155.0, 150.0]);
        assert_eq!(level, Some(75.0));
        // Weighted channel: its probe says which samples are clipped.
        let mut profile = vec![5.0, 40.0, 60.0];
        let probe = [250.0, 255.0, 255.0];
        let level = subtract(&mut profile, &[1.0, 1.0, 1.0], Some(&probe), Some(255.0));
        assert_eq!((profile, level), (vec![4.0, 39.0, 59.0], Some(39.0)));
        let mut clean = vec![1.0, 2.0];
        assert_eq!(subtract(&mut clean, &[0.0, 0.0], None, Some(255.0)), None);
        assert_eq!(subtract(&mut clean, &[0.0, 0.0], None, None), None);
        assert_eq!(
            clip_level(&[3.0, 9.0, 7.0], &[255.0, 255.0, 1.0], Some(255.0)),
            Some(3.0)
        );
        assert_eq!(clip_level(&[3.0], &[255.0], None), None);
    }
}
