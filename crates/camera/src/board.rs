//! The chessboard: its inner-corner count (`9x6`) and its geometry (square size, corner
//! positions in the board frame).

use std::str::FromStr;

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::CameraError;

/// A board's inner-corner count: `cols` along its x axis, `rows` along y (`9x6`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct BoardSize {
    /// Inner corners along x.
    pub cols: usize,
    /// Inner corners along y.
    pub rows: usize,
}

impl BoardSize {
    /// Number of inner corners.
    pub fn count(self) -> usize {
        self.cols * self.rows
    }
}

impl std::fmt::Display for BoardSize {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{}", self.cols, self.rows)
    }
}

impl FromStr for BoardSize {
    type Err = CameraError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || {
            CameraError::InvalidArgument(format!(
                "board size '{s}': expected COLSxROWS inner corners, both at least 2, e.g. 9x6"
            ))
        };
        let (a, b) = s.trim().split_once(['x', 'X']).ok_or_else(bad)?;
        let cols: usize = a.trim().parse().map_err(|_| bad())?;
        let rows: usize = b.trim().parse().map_err(|_| bad())?;
        if cols < 2 || rows < 2 {
            return Err(bad());
        }
        Ok(Self { cols, rows })
    }
}

/// A chessboard's geometry: its inner-corner count and square size (any length unit; poses and
/// the laser plane come out in it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BoardGeometry {
    /// Inner corners.
    pub size: BoardSize,
    /// Side of a square.
    pub square: f64,
}

impl BoardGeometry {
    /// Inner-corner positions in the board frame, row-major.
    pub fn object_points(&self) -> Vec<Vector3<f64>> {
        (0..self.size.rows)
            .flat_map(|j| (0..self.size.cols).map(move |i| (i, j)))
            .map(|(i, j)| Vector3::new(i as f64 * self.square, j as f64 * self.square, 0.0))
            .collect()
    }
}

/// One view: its name and its corners, row-major as the board's object points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct View {
    /// Image name.
    pub name: String,
    /// Corner pixels.
    pub corners: Vec<Vector2<f64>>,
}
