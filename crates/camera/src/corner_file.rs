//! Corner files: mrgingham's `filename x y level` lines, the laserprof corners file and a bare
//! JSON list of `{image, corners}`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::CameraError;
use crate::board::BoardSize;

/// The `"format"` of a laserprof corners file.
pub const CORNERS_FORMAT: &str = "laserprof/corners";

/// The corners of one image as read from a file or found by [`crate::find_corners`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImageCorners {
    /// The image file name as given.
    pub image: String,
    /// Row-major inner corners `[u, v]`; `None` when the board was not found.
    pub corners: Option<Vec<[f64; 2]>>,
    /// Why the board was not found.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// A corners file: `{"format": "laserprof/corners", "version": 1, "board": "9x6", ...}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CornersFile {
    /// [`CORNERS_FORMAT`].
    pub format: String,
    /// 1.
    pub version: u32,
    /// Board size, `COLSxROWS`.
    pub board: String,
    /// Image width and height in pixels, when known.
    #[serde(default)]
    pub image_size: Option<[u32; 2]>,
    /// One record per image, in input order.
    pub images: Vec<ImageCorners>,
}

fn corner_file_error(path: &Path, line: usize, message: impl Into<String>) -> CameraError {
    CameraError::CornersFile {
        path: path.to_path_buf(),
        line,
        message: message.into(),
    }
}

/// Reads corners: mrgingham's `filename x y level` lines (a `filename - - -` line for an image
/// without a board; `#` comments), a laserprof corners file, or a bare JSON list of
/// `{"image": ..., "corners": [[u, v], ...]}`.
///
/// # Errors
/// [`CameraError::Io`] or [`CameraError::CornersFile`] naming the line and what was expected,
/// including a count of corners that does not match `board`.
pub fn read_corners(path: &Path, board: BoardSize) -> Result<Vec<ImageCorners>, CameraError> {
    let text = std::fs::read_to_string(path).map_err(|source| CameraError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let trimmed = text.trim_start();
    let records = if trimmed.starts_with('{') || trimmed.starts_with('[') {
        let value: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| corner_file_error(path, e.line(), format!("invalid JSON: {e}")))?;
        if value.is_object() {
            let f: CornersFile = serde_json::from_value(value).map_err(|e| {
                corner_file_error(path, 0, format!("not a laserprof corners file: {e}"))
            })?;
            if f.format != CORNERS_FORMAT {
                return Err(corner_file_error(
                    path,
                    0,
                    format!("format '{}', expected {CORNERS_FORMAT}", f.format),
                ));
            }
            f.images
        } else {
            serde_json::from_value(value).map_err(|e| {
                corner_file_error(
                    path,
                    0,
                    format!("expected a list of {{\"image\", \"corners\"}}: {e}"),
                )
            })?
        }
    } else {
        parse_mrgingham(path, &text)?
    };
    for (k, r) in records.iter().enumerate() {
        if let Some(c) = &r.corners {
            if c.len() != board.count() {
                return Err(corner_file_error(
                    path,
                    0,
                    format!(
                        "image {} ('{}') has {} corners, the {board} board has {}",
                        k + 1,
                        r.image,
                        c.len(),
                        board.count()
                    ),
                ));
            }
            if c.iter().flatten().any(|v| !v.is_finite()) {
                return Err(corner_file_error(
                    path,
                    0,
                    format!("image '{}' has a non-finite corner", r.image),
                ));
            }
        }
    }
    Ok(records)
}

fn parse_mrgingham(path: &Path, text: &str) -> Result<Vec<ImageCorners>, CameraError> {
    let mut out: Vec<ImageCorners> = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line_no = n + 1;
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() < 3 || f.len() > 4 {
            return Err(corner_file_error(
                path,
                line_no,
                format!("expected 'filename x y [level]', got '{line}'"),
            ));
        }
        let same = out.last().is_some_and(|r| r.image == f[0]);
        if f[1] == "-" {
            if same {
                return Err(corner_file_error(
                    path,
                    line_no,
                    format!("'{}' has both corners and a no-board line", f[0]),
                ));
            }
            out.push(ImageCorners {
                image: f[0].to_string(),
                corners: None,
                error: Some("no board (mrgingham)".into()),
            });
            continue;
        }
        let num = |s: &str, what: &str| -> Result<f64, CameraError> {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    corner_file_error(
                        path,
                        line_no,
                        format!("{what} '{s}' is not a finite number"),
                    )
                })
        };
        let (u, v) = (num(f[1], "x")?, num(f[2], "y")?);
        if !same {
            if out.iter().any(|r| r.image == f[0]) {
                return Err(corner_file_error(
                    path,
                    line_no,
                    format!("the lines of '{}' are not contiguous", f[0]),
                ));
            }
            out.push(ImageCorners {
                image: f[0].to_string(),
                corners: Some(Vec::new()),
                error: None,
            });
        }
        match out.last_mut().and_then(|r| r.corners.as_mut()) {
            Some(c) => c.push([u, v]),
            None => {
                return Err(corner_file_error(
                    path,
                    line_no,
                    format!("'{}' has both corners and a no-board line", f[0]),
                ));
            }
        }
    }
    Ok(out)
}
