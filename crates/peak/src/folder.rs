//! The images of a folder, as every tool that takes a folder of laser images lists them.

use std::io;
use std::path::{Path, PathBuf};

/// File-name extensions read as images (compared ignoring ASCII case).
pub const IMAGE_EXTENSIONS: [&str; 7] = ["png", "jpg", "jpeg", "bmp", "tif", "tiff", "exr"];

/// True when `path`'s extension is one of [`IMAGE_EXTENSIONS`].
pub fn has_image_extension(path: &Path) -> bool {
    path.extension().is_some_and(|e| {
        IMAGE_EXTENSIONS.contains(&e.to_string_lossy().to_ascii_lowercase().as_str())
    })
}

/// The entries of `dir` with an image extension, sorted by name. Anything but a folder is
/// kept: a dangling link or an unreadable file is listed, so that reading it gives the image
/// its own error record instead of silence. Names need not be UTF-8.
///
/// # Errors
/// The I/O error of listing `dir`.
///
/// ```
/// let dir = tempfile::tempdir().unwrap();
/// std::fs::write(dir.path().join("b.PNG"), b"").unwrap();
/// std::fs::write(dir.path().join("a.jpg"), b"").unwrap();
/// std::fs::write(dir.path().join("notes.txt"), b"").unwrap();
/// let names: Vec<_> = laserprof_peak::list_image_folder(dir.path())
///     .unwrap()
///     .into_iter()
///     .map(|p| p.file_name().unwrap().to_owned())
///     .collect();
/// assert_eq!(names, ["a.jpg", "b.PNG"]);
/// ```
pub fn list_image_folder(dir: &Path) -> io::Result<Vec<PathBuf>> {
    let mut images = Vec::new();
    for entry in std::fs::read_dir(dir)? {
        let path = entry?.path();
        if has_image_extension(&path) && !path.is_dir() {
            images.push(path);
        }
    }
    images.sort();
    Ok(images)
}
