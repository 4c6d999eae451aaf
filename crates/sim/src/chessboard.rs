//! Chessboard images through a known camera.
