//! Scan image names (dissertation 6.2.4): `{stop}{F|R}{B|L}{angular stop}.{bmp|jpg|png}`, e.g.
//! `12FL37.png`: stop 12, front camera, laser image, angular stop 37. Digits may be
//! zero-padded when parsed.

use std::fmt;
use std::str::FromStr;

use crate::error::Error;
use crate::ring::Head;

/// Which illumination an image was taken with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Light {
    /// The halogen backlight (letter `B`).
    Backlight,
    /// The line laser (letter `L`).
    Laser,
}

impl Light {
    /// The dissertation's letter.
    pub fn letter(self) -> char {
        match self {
            Self::Backlight => 'B',
            Self::Laser => 'L',
        }
    }
}

/// An image file type the dissertation's software could write.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ImageType {
    /// Windows bitmap.
    Bmp,
    /// JPEG.
    Jpg,
    /// PNG.
    Png,
}

impl ImageType {
    /// The file extension, lowercase, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            Self::Bmp => "bmp",
            Self::Jpg => "jpg",
            Self::Png => "png",
        }
    }

    /// The type named by an extension or by the raw file's `Image file type:` cell
    /// (`PNG`, `.png`, `jpeg`, ...).
    pub fn from_name(name: &str) -> Option<Self> {
        match name
            .trim()
            .trim_start_matches('.')
            .to_ascii_lowercase()
            .as_str()
        {
            "bmp" => Some(Self::Bmp),
            "jpg" | "jpeg" => Some(Self::Jpg),
            "png" => Some(Self::Png),
            _ => None,
        }
    }
}

/// The name of one scan image (dissertation 6.2.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ImageName {
    /// Robot stop number (1-based in the seed).
    pub stop: u32,
    /// Front or rear camera.
    pub head: Head,
    /// Backlight or laser.
    pub light: Light,
    /// Stepper angular stop (0-based).
    pub angular_stop: u32,
    /// File type.
    pub image_type: ImageType,
}

impl fmt::Display for ImageName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}{}{}{}.{}",
            self.stop,
            self.head.letter(),
            self.light.letter(),
            self.angular_stop,
            self.image_type.extension()
        )
    }
}

impl FromStr for ImageName {
    type Err = Error;

    fn from_str(name: &str) -> Result<Self, Error> {
        let bad = |message: String| Error::ImageName {
            name: name.to_string(),
            message,
        };
        let (stem, ext) = name
            .rsplit_once('.')
            .ok_or_else(|| bad("no extension: expected e.g. 12FL37.png".into()))?;
        let image_type = ImageType::from_name(ext)
            .ok_or_else(|| bad(format!("extension '{ext}' is not bmp, jpg or png")))?;
        let digits_end = stem
            .find(|c: char| !c.is_ascii_digit())
            .unwrap_or(stem.len());
        let stop: u32 = stem[..digits_end]
            .parse()
            .map_err(|_| bad("expected the stop number first".into()))?;
        let mut rest = stem[digits_end..].chars();
        let head_letter = rest
            .next()
            .ok_or_else(|| bad("expected F or R after the stop number".into()))?;
        let head = Head::from_letter(head_letter).ok_or_else(|| {
            bad(format!(
                "unknown head letter '{head_letter}': expected F (front) or R (rear)"
            ))
        })?;
        let light = match rest.next().map(|c| c.to_ascii_uppercase()) {
            Some('B') => Light::Backlight,
            Some('L') => Light::Laser,
            other => {
                return Err(bad(format!(
                    "expected B (backlight) or L (laser) after the head letter, found {}",
                    other.map_or("nothing".to_string(), |c| format!("'{c}'"))
                )));
            }
        };
        let tail: String = rest.collect();
        let angular_stop: u32 = tail
            .parse()
            .map_err(|_| bad(format!("angular stop '{tail}' is not a whole number")))?;
        Ok(Self {
            stop,
            head,
            light,
            angular_stop,
            image_type,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_names_round_trip_and_reject_unknown_letters() {
        let name = ImageName {
            stop: 12,
            head: Head::Front,
            light: Light::Laser,
            angular_stop: 37,
            image_type: ImageType::Png,
        };
        assert_eq!(name.to_string(), "12FL37.png");
        assert_eq!("12FL37.png".parse::<ImageName>().unwrap(), name);
        assert_eq!("012fl037.PNG".parse::<ImageName>().unwrap(), name);
        let back = "3RB0.bmp".parse::<ImageName>().unwrap();
        assert_eq!(
            (back.head, back.light, back.image_type),
            (Head::Rear, Light::Backlight, ImageType::Bmp)
        );
        assert!(
            "12XL37.png"
                .parse::<ImageName>()
                .unwrap_err()
                .to_string()
                .contains("unknown head letter 'X'")
        );
        assert!(
            "12FQ37.png"
                .parse::<ImageName>()
                .unwrap_err()
                .to_string()
                .contains("B (backlight) or L")
        );
        assert!("12FL.png".parse::<ImageName>().is_err());
        assert!("12FL3.gif".parse::<ImageName>().is_err());
        assert!("FL3.png".parse::<ImageName>().is_err());
    }
}
