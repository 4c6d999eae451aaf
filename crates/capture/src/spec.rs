//! The `--source` text: which backend, which device, which settings.

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use crate::CaptureError;

/// One `key=value` setting of a source (`format=GREY`, `distance=30.5`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SpecOption {
    /// The key, as written.
    pub key: String,
    /// The value, as written.
    pub value: String,
}

impl SpecOption {
    /// The value as a number within `range`.
    ///
    /// # Errors
    ///
    /// [`CaptureError::Spec`] naming `spec`, the key and the allowed range.
    pub fn number(
        &self,
        spec: &str,
        range: std::ops::RangeInclusive<f64>,
    ) -> Result<f64, CaptureError> {
        match self.value.parse::<f64>() {
            Ok(value) if range.contains(&value) => Ok(value),
            _ => Err(CaptureError::Spec {
                spec: spec.to_owned(),
                message: format!(
                    "{}={} is not a number in {} ..= {}",
                    self.key,
                    self.value,
                    range.start(),
                    range.end()
                ),
            }),
        }
    }

    /// The value as a whole number within `range`.
    ///
    /// # Errors
    ///
    /// [`CaptureError::Spec`] naming `spec`, the key and the allowed range.
    pub fn whole(
        &self,
        spec: &str,
        range: std::ops::RangeInclusive<u64>,
    ) -> Result<u64, CaptureError> {
        match self.value.parse::<u64>() {
            Ok(value) if range.contains(&value) => Ok(value),
            _ => Err(CaptureError::Spec {
                spec: spec.to_owned(),
                message: format!(
                    "{}={} is not a whole number in {} ..= {}",
                    self.key,
                    self.value,
                    range.start(),
                    range.end()
                ),
            }),
        }
    }
}

/// A parsed `--source`.
///
/// | text | source |
/// |---|---|
/// | `sim` or `sim:key=value,...` | the simulated camera (keys in [`crate::sim_source`]) |
/// | `replay:DIR` | the images of a folder, in name order |
/// | `v4l:/dev/videoN[,key=value...]` | a V4L2 device (feature `v4l`) |
/// | `kamera[:N]` | camera `N` (default the first) through `kamera` (feature `kamera`) |
///
/// ```
/// use laserprof_capture::SourceSpec;
/// let spec = SourceSpec::parse("v4l:/dev/video2,format=GREY,exposure=2000").unwrap();
/// let SourceSpec::V4l { device, options } = &spec else { panic!() };
/// assert_eq!(device.to_str(), Some("/dev/video2"));
/// assert_eq!(options[0].key, "format");
/// assert_eq!(SourceSpec::parse("kamera:1").unwrap(), SourceSpec::Kamera { index: Some(1) });
/// assert!(SourceSpec::parse("webcam").is_err());
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SourceSpec {
    /// The simulated camera with its settings.
    Sim {
        /// The `key=value` settings after `sim:`.
        options: Vec<SpecOption>,
    },
    /// A folder of images played back as if captured.
    Replay {
        /// The folder.
        dir: PathBuf,
    },
    /// A V4L2 device.
    V4l {
        /// The device node.
        device: PathBuf,
        /// The `key=value` settings after the device.
        options: Vec<SpecOption>,
    },
    /// A camera through the `kamera` crate.
    Kamera {
        /// Which camera of the backend's list; `None` for the first.
        index: Option<usize>,
    },
}

const FORMS: &str =
    "expected sim[:key=value,...], replay:DIR, v4l:/dev/videoN[,key=value...] or kamera[:N]";

impl SourceSpec {
    /// Parses a `--source` text.
    ///
    /// # Errors
    ///
    /// [`CaptureError::Spec`] naming the text and the accepted forms.
    pub fn parse(text: &str) -> Result<Self, CaptureError> {
        let bad = |message: String| CaptureError::Spec {
            spec: text.to_owned(),
            message,
        };
        let (kind, rest) = match text.split_once(':') {
            Some((kind, rest)) => (kind, Some(rest)),
            None => (text, None),
        };
        match kind {
            "sim" => Ok(Self::Sim {
                options: parse_options(rest.unwrap_or(""), text)?,
            }),
            "replay" => match rest {
                Some(dir) if !dir.is_empty() => Ok(Self::Replay { dir: dir.into() }),
                _ => Err(bad("replay needs a folder: replay:DIR".to_owned())),
            },
            "v4l" => {
                let rest = rest.unwrap_or("");
                let (device, options) = rest.split_once(',').unwrap_or((rest, ""));
                if device.is_empty() {
                    return Err(bad("v4l needs a device: v4l:/dev/video0".to_owned()));
                }
                Ok(Self::V4l {
                    device: device.into(),
                    options: parse_options(options, text)?,
                })
            }
            "kamera" => match rest {
                None => Ok(Self::Kamera { index: None }),
                Some(index) => index
                    .parse()
                    .map(|index| Self::Kamera { index: Some(index) })
                    .map_err(|_| {
                        bad(format!(
                            "camera index `{index}` is not a whole number 0, 1, 2 ..."
                        ))
                    }),
            },
            other => Err(bad(format!("unknown source kind `{other}`: {FORMS}"))),
        }
    }
}

impl FromStr for SourceSpec {
    type Err = CaptureError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        Self::parse(text)
    }
}

impl fmt::Display for SourceSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let options = |options: &[SpecOption]| {
            options
                .iter()
                .map(|o| format!("{}={}", o.key, o.value))
                .collect::<Vec<_>>()
                .join(",")
        };
        match self {
            Self::Sim { options: o } if o.is_empty() => f.write_str("sim"),
            Self::Sim { options: o } => write!(f, "sim:{}", options(o)),
            Self::Replay { dir } => write!(f, "replay:{}", dir.display()),
            Self::V4l { device, options: o } if o.is_empty() => {
                write!(f, "v4l:{}", device.display())
            }
            Self::V4l { device, options: o } => {
                write!(f, "v4l:{},{}", device.display(), options(o))
            }
            Self::Kamera { index: None } => f.write_str("kamera"),
            Self::Kamera { index: Some(index) } => write!(f, "kamera:{index}"),
        }
    }
}

/// Splits `key=value,key=value` (empty text: no option).
fn parse_options(text: &str, spec: &str) -> Result<Vec<SpecOption>, CaptureError> {
    text.split(',')
        .filter(|item| !item.is_empty())
        .map(|item| match item.split_once('=') {
            Some((key, value)) if !key.is_empty() => Ok(SpecOption {
                key: key.to_owned(),
                value: value.to_owned(),
            }),
            _ => Err(CaptureError::Spec {
                spec: spec.to_owned(),
                message: format!("setting `{item}` is not key=value"),
            }),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_form_parses_and_prints_back() {
        for text in [
            "sim",
            "sim:distance=30,seed=4",
            "replay:some/dir",
            "v4l:/dev/video0",
            "v4l:/dev/video1,format=Y16,size=1280x1024",
            "kamera",
            "kamera:2",
        ] {
            let spec = SourceSpec::parse(text).unwrap();
            assert_eq!(spec.to_string(), text);
        }
    }

    #[test]
    fn bad_texts_name_the_text_and_the_problem() {
        for (text, needle) in [
            ("replay:", "needs a folder"),
            ("v4l:", "needs a device"),
            ("kamera:x", "not a whole number"),
            ("sim:seed", "not key=value"),
            ("camera0", "unknown source kind"),
        ] {
            let message = SourceSpec::parse(text).unwrap_err().to_string();
            assert!(message.contains(text), "{message}");
            assert!(message.contains(needle), "{message}");
        }
    }
}
