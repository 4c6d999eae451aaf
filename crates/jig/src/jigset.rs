//! Jig image sets: the images (a folder or a file-name glob) and the distances table (a CSV, or
//! the dissertation's base name + index range with a start distance and an increment), matched by
//! image file name.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use laserprof_peak::{IMAGE_EXTENSIONS, list_image_folder};
use laserprof_stats::text_table::{InputLimits, TableFormat, TextTable, read_text_file};

use crate::JigError;
use crate::unit::Unit;

/// One row of a distances table.
#[derive(Debug, Clone, PartialEq)]
pub struct DistanceRow {
    /// The image's file name as the table gives it.
    pub image: String,
    /// The distance, in the table's unit.
    pub distance: f64,
    /// The row's line in the file (1-based; the header is line 1), 0 for a generated table.
    pub line: usize,
}

/// A distances table in one unit.
#[derive(Debug, Clone, PartialEq)]
pub struct DistanceTable {
    /// The unit of every distance.
    pub unit: Unit,
    /// The rows, in table order.
    pub rows: Vec<DistanceRow>,
    /// Warnings (distances not monotonic in table order, ...).
    pub warnings: Vec<String>,
}

fn parse_unit_suffix(cell: &str) -> (&str, Option<Unit>) {
    let t = cell.trim();
    if let Some(n) = t.strip_suffix("mm") {
        (n.trim(), Some(Unit::Mm))
    } else if let Some(n) = t.strip_suffix("in") {
        (n.trim(), Some(Unit::In))
    } else {
        (t, None)
    }
}

impl DistanceTable {
    /// Reads a CSV table with a header: `image` and one of `distance_in`, `distance_mm` or
    /// `distance` (cells may carry `in`/`mm`; otherwise `unit` must say which). Blank lines and
    /// lines starting with `#` are skipped. The file is read within the default
    /// [`InputLimits`] and strictly by [`TextTable`] (distinct, non-empty column names; every
    /// row as wide as the header).
    ///
    /// # Errors
    /// [`JigError::Input`] for a file that cannot be read, passes a limit or is not text, has
    /// no rows, an empty or duplicated column name, a row of the wrong width, an empty image name, or a
    /// distance that does not parse or is not finite (naming line and column);
    /// [`JigError::DistanceTable`] naming the line for: a missing column, both a `distance_in`
    /// and a `distance_mm` column, mixed units, a unit that contradicts `unit`, no unit at all,
    /// or a duplicated image name.
    pub fn from_csv(path: &Path, unit: Option<Unit>) -> Result<Self, JigError> {
        let text = read_text_file(path, &InputLimits::default())?;
        Self::from_csv_str(&text, path, unit)
    }

    /// As [`DistanceTable::from_csv`], from text; `path` names it in errors.
    ///
    /// # Errors
    /// As [`DistanceTable::from_csv`].
    pub fn from_csv_str(text: &str, path: &Path, unit: Option<Unit>) -> Result<Self, JigError> {
        let err = |line: u64, message: String| JigError::DistanceTable {
            path: path.to_path_buf(),
            line: line as usize,
            message,
        };
        let format = TableFormat::default().with_comments();
        let table = TextTable::parse(text, &path.display().to_string(), &format)?;
        let header_line = table.header_line().unwrap_or(1);
        let find = |name: &str| {
            table
                .headers()
                .iter()
                .position(|h| h.eq_ignore_ascii_case(name))
        };
        let image_col = find("image").ok_or_else(|| {
            err(
                header_line,
                format!("no 'image' column (header: {})", table.headers().join(",")),
            )
        })?;
        let (dist_col, column_unit) =
            match (find("distance_in"), find("distance_mm"), find("distance")) {
                (Some(_), Some(_), _) => {
                    return Err(err(
                        header_line,
                        "both distance_in and distance_mm columns: mixed units; keep one".into(),
                    ));
                }
                (Some(c), None, _) => (c, Some(Unit::In)),
                (None, Some(c), _) => (c, Some(Unit::Mm)),
                (None, None, Some(c)) => (c, None),
                (None, None, None) => {
                    return Err(err(
                        header_line,
                        "no distance column: expected distance_in, distance_mm or distance".into(),
                    ));
                }
            };
        if let (Some(c), Some(u)) = (column_unit, unit)
            && c != u
        {
            return Err(err(
                header_line,
                format!("the column says {c} but the unit was given as {u}: mixed units"),
            ));
        }
        table.require_rows()?;
        let mut table_unit = column_unit.or(unit);
        let mut rows = Vec::new();
        let mut seen: HashMap<String, u64> = HashMap::new();
        for record in table.rows() {
            let line = record.line;
            let image = record.cell(image_col).to_string();
            if image.is_empty() {
                return Err(table
                    .cell_error(record, image_col, "empty image name")
                    .into());
            }
            let cell = record.cell(dist_col);
            let (number, cell_unit) = parse_unit_suffix(cell);
            let distance: f64 = number.parse().map_err(|_| {
                table.cell_error(
                    record,
                    dist_col,
                    format!("distance '{cell}' is not a number (expected e.g. 4.5 or 4.5in)"),
                )
            })?;
            if !distance.is_finite() {
                return Err(table
                    .cell_error(record, dist_col, format!("distance '{cell}' is not finite"))
                    .into());
            }
            if let Some(u) = cell_unit {
                match table_unit {
                    Some(t) if t != u => {
                        return Err(err(
                            line,
                            format!(
                                "distance '{cell}' is in {u} but the table is in {t}: mixed units"
                            ),
                        ));
                    }
                    _ => table_unit = Some(u),
                }
            }
            if let Some(first) = seen.insert(image.clone(), line) {
                return Err(err(
                    line,
                    format!("image {image} is listed twice (lines {first} and {line})"),
                ));
            }
            rows.push(DistanceRow {
                image,
                distance,
                line: line as usize,
            });
        }
        let unit = table_unit.ok_or_else(|| {
            err(0, "the distances have no unit: use a distance_in or distance_mm column, units in the cells, or --unit".into())
        })?;
        let warnings = order_warnings(&rows, path);
        Ok(Self {
            unit,
            rows,
            warnings,
        })
    }

    /// The dissertation's form: images `{base}{index}` for `index` in `first..=last` (an extension
    /// is matched later), at `start + (index - first) * step`.
    ///
    /// # Errors
    /// [`JigError::InvalidArgument`] when `last < first` or a value is not finite.
    pub fn from_sequence(
        base: &str,
        first: usize,
        last: usize,
        start: f64,
        step: f64,
        unit: Unit,
    ) -> Result<Self, JigError> {
        if last < first || !start.is_finite() || !step.is_finite() || step == 0.0 {
            return Err(JigError::InvalidArgument(format!(
                "a sequence needs first <= last and a finite, non-zero step (got {first}..={last}, start {start}, step {step})"
            )));
        }
        let rows = (first..=last)
            .map(|i| DistanceRow {
                image: format!("{base}{i}"),
                distance: start + (i - first) as f64 * step,
                line: 0,
            })
            .collect();
        Ok(Self {
            unit,
            rows,
            warnings: Vec::new(),
        })
    }
}

fn order_warnings(rows: &[DistanceRow], path: &Path) -> Vec<String> {
    let mut warnings = Vec::new();
    let rising = rows
        .windows(2)
        .filter(|w| w[1].distance > w[0].distance)
        .count();
    let falling = rows
        .windows(2)
        .filter(|w| w[1].distance < w[0].distance)
        .count();
    if rising > 0 && falling > 0 {
        // Name the first step against the majority direction: the likely typo.
        let against = rows.windows(2).find(|w| {
            if rising >= falling {
                w[1].distance < w[0].distance
            } else {
                w[1].distance > w[0].distance
            }
        });
        if let Some(w) = against {
            warnings.push(format!(
                "{}:{}: distances are not monotonic in table order: {} ({}) follows {} ({})",
                path.display(),
                w[1].line,
                w[1].distance,
                w[1].image,
                w[0].distance,
                w[0].image
            ));
        }
    }
    warnings
}

/// Lists the images of a folder (by [`IMAGE_EXTENSIONS`], sorted by name), or of a file-name
/// glob `DIR/pattern` where the pattern's `*` matches any run of characters and `?` one, or a
/// single file.
///
/// # Errors
/// [`JigError::Io`] when the folder cannot be read; [`JigError::InvalidArgument`] when nothing
/// matches.
pub fn list_images(spec: &Path) -> Result<Vec<PathBuf>, JigError> {
    let io = |p: &Path, source| JigError::Io {
        path: p.to_path_buf(),
        source,
    };
    let name = spec.file_name().and_then(|n| n.to_str()).unwrap_or("");
    let mut out: Vec<PathBuf> = if spec.is_dir() {
        list_image_folder(spec).map_err(|e| io(spec, e))?
    } else if name.contains('*') || name.contains('?') {
        let dir = match spec.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let mut v = Vec::new();
        for entry in std::fs::read_dir(dir).map_err(|e| io(dir, e))? {
            let p = entry.map_err(|e| io(dir, e))?.path();
            let file = p
                .file_name()
                .map(|n| n.as_encoded_bytes())
                .unwrap_or_default();
            if !p.is_dir() && glob_match(name.as_bytes(), file) {
                v.push(p);
            }
        }
        v
    } else {
        vec![spec.to_path_buf()]
    };
    out.sort();
    if out.is_empty() {
        return Err(JigError::InvalidArgument(format!(
            "{}: no image files ({})",
            spec.display(),
            IMAGE_EXTENSIONS.join(", ")
        )));
    }
    Ok(out)
}

/// The name of a head whose images are `images` (a folder, a glob or a file): the folder's
/// name, or `head<index + 1>` when it has none.
pub fn default_head_name(images: &Path, index: usize) -> String {
    let dir = if images.is_dir() {
        Some(images)
    } else {
        images.parent()
    };
    dir.and_then(|d| d.file_name())
        .and_then(|n| n.to_str())
        .map_or_else(|| format!("head{}", index + 1), str::to_string)
}

/// `*` and `?` wildcard match of a whole file name.
fn glob_match(pattern: &[u8], name: &[u8]) -> bool {
    let (mut p, mut n) = (0, 0);
    let mut star: Option<(usize, usize)> = None;
    while n < name.len() {
        if p < pattern.len() && (pattern[p] == b'?' || pattern[p] == name[n]) {
            p += 1;
            n += 1;
        } else if p < pattern.len() && pattern[p] == b'*' {
            star = Some((p, n));
            p += 1;
        } else if let Some((sp, sn)) = star {
            p = sp + 1;
            n = sn + 1;
            star = Some((sp, sn + 1));
        } else {
            return false;
        }
    }
    pattern[p..].iter().all(|&c| c == b'*')
}

/// An image matched to its distance.
#[derive(Debug, Clone, PartialEq)]
pub struct MatchedImage {
    /// The image file.
    pub path: PathBuf,
    /// Its name as in the table.
    pub name: String,
    /// Its distance, in the table's unit.
    pub distance: f64,
}

/// Matches table rows to image files by file name (a row may omit the extension, as the
/// the dissertation's base-name sequences do). Returns the matches in table order and warnings for
/// rows naming no image and images with no row.
pub fn match_images(table: &DistanceTable, images: &[PathBuf]) -> (Vec<MatchedImage>, Vec<String>) {
    let file_name = |p: &Path| {
        p.file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("")
            .to_string()
    };
    let stem = |p: &Path| {
        p.file_stem()
            .and_then(|n| n.to_str())
            .unwrap_or("")
            .to_string()
    };
    let mut used = vec![false; images.len()];
    let mut matched = Vec::new();
    let mut warnings = Vec::new();
    for row in &table.rows {
        let wanted = Path::new(&row.image)
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or(&row.image)
            .to_string();
        let hit = images
            .iter()
            .position(|p| file_name(p) == wanted)
            .or_else(|| images.iter().position(|p| stem(p) == wanted));
        match hit {
            Some(i) => {
                used[i] = true;
                matched.push(MatchedImage {
                    path: images[i].clone(),
                    name: row.image.clone(),
                    distance: row.distance,
                });
            }
            None => warnings.push(if row.line > 0 {
                format!(
                    "distances line {}: image {} is not among the images; row skipped",
                    row.line, row.image
                )
            } else {
                format!(
                    "image {} (distance {}) is not among the images; skipped",
                    row.image, row.distance
                )
            }),
        }
    }
    for (p, u) in images.iter().zip(&used) {
        if !u {
            warnings.push(format!(
                "{}: no distance in the table; not used",
                p.display()
            ));
        }
    }
    (matched, warnings)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str, unit: Option<Unit>) -> Result<DistanceTable, JigError> {
        DistanceTable::from_csv_str(text, Path::new("d.csv"), unit)
    }

    #[test]
    fn a_head_is_named_after_its_images_folder() {
        let dir = tempfile::tempdir().unwrap();
        let front = dir.path().join("front");
        std::fs::create_dir(&front).unwrap();
        assert_eq!(default_head_name(&front, 0), "front");
        assert_eq!(default_head_name(&front.join("img*.png"), 1), "front");
        assert_eq!(default_head_name(Path::new("img.png"), 1), "head2");
    }

    #[cfg(unix)]
    #[test]
    fn a_folder_lists_dangling_links_and_non_utf8_names_but_not_folders() {
        use std::os::unix::ffi::OsStrExt;
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::write(d.join("a.png"), b"x").unwrap();
        std::os::unix::fs::symlink(d.join("missing.png"), d.join("b.png")).unwrap();
        std::fs::create_dir(d.join("c.png")).unwrap();
        let odd = d.join(std::ffi::OsStr::from_bytes(b"d\xff.png"));
        std::fs::write(&odd, b"x").unwrap();
        std::fs::write(d.join("notes.txt"), b"x").unwrap();
        let expected = vec![d.join("a.png"), d.join("b.png"), odd.clone()];
        assert_eq!(list_images(d).unwrap(), expected);
        assert_eq!(list_images(&d.join("*.png")).unwrap(), expected);
    }
    #[test]
    fn tables_in_every_accepted_form() {
        let t = parse("image,distance_in\na.png,4.5\nb.png,4.75\n", None).unwrap();
        assert_eq!(t.unit, Unit::In);
        assert_eq!(t.rows[1].distance, 4.75);
        assert_eq!(t.rows[1].line, 3);
        let t = parse("image,distance\na.png,114.3\n", Some(Unit::Mm)).unwrap();
        assert_eq!(t.unit, Unit::Mm);
        let t = parse("# jig\nimage,distance\na.png,4.5in\nb.png, 4.6 in\n", None).unwrap();
        assert_eq!(t.unit, Unit::In);
        let t = DistanceTable::from_sequence("front_", 0, 3, 4.5, 0.25, Unit::In).unwrap();
        assert_eq!(t.rows[3].image, "front_3");
        assert_eq!(t.rows[3].distance, 5.25);
    }

    #[test]
    fn bad_tables_name_the_line() {
        let e = parse("image,distance\na.png,4.5in\nb.png,120mm\n", None).unwrap_err();
        assert!(
            e.to_string().contains("d.csv:3") && e.to_string().contains("mixed"),
            "{e}"
        );
        let e = parse("image,distance_in\na.png,4.5\na.png,4.6\n", None).unwrap_err();
        assert!(e.to_string().contains("listed twice"), "{e}");
        let e = parse("image,distance_in\na.png,abc\n", None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "d.csv:2: column 2 'distance_in': distance 'abc' is not a number (expected e.g. 4.5 or 4.5in)"
        );
        let e = parse("image,distance\na.png,4.5\n", None).unwrap_err();
        assert!(e.to_string().contains("no unit"), "{e}");
        let e = parse("image,distance_in\na.png,4.5\n", Some(Unit::Mm)).unwrap_err();
        assert!(e.to_string().contains("mixed"), "{e}");
        let e = parse("image,distance_in,distance_mm\n", None).unwrap_err();
        assert!(e.to_string().contains("mixed"), "{e}");
        let e = parse("file,d\n", None).unwrap_err();
        assert!(e.to_string().contains("no 'image' column"), "{e}");
        let e = parse("image,distance_in\na.png,NaN\n", None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "d.csv:2: column 2 'distance_in': distance 'NaN' is not finite"
        );
        let t = parse("image,distance_in\na,4.5\nb,4.75\nc,4.70\nd,5.0\n", None).unwrap();
        assert!(t.warnings[0].contains("d.csv:4") && t.warnings[0].contains("not monotonic"));
    }

    #[test]
    fn a_duplicated_distance_column_is_refused() {
        let e = parse("image,distance_in,Distance_In\na.png,4.5,4.6\n", None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "d.csv:1: column 3 'Distance_In': duplicated column name (also column 2)"
        );
    }

    #[test]
    fn an_empty_distance_column_name_is_refused() {
        let e = parse("image,,distance_in\na.png,x,4.5\n", None).unwrap_err();
        assert_eq!(e.to_string(), "d.csv:1: column 2: empty column name");
    }

    #[test]
    fn a_distance_row_with_an_extra_cell_is_refused() {
        let e = parse("image,distance_in\na.png,4.5,4.6\n", None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "d.csv:2: column 3: extra cell: the row has 3 cells, the table 2 columns"
        );
    }

    #[test]
    fn a_distance_row_with_a_missing_cell_is_refused() {
        let e = parse("image,distance_in\na.png,4.5\nb.png\n", None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "d.csv:3: column 2 'distance_in': missing cell: the row has 1 cells, the table 2 columns"
        );
    }

    #[test]
    fn a_header_only_distance_table_is_refused() {
        let e = parse("image,distance_in\n", None).unwrap_err();
        assert_eq!(e.to_string(), "d.csv: no data rows after the header");
    }

    #[test]
    fn a_binary_distance_table_is_not_text() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("d.csv");
        std::fs::write(&path, b"\x89PNG\r\n\x1a\n\x00\x00").unwrap();
        let e = DistanceTable::from_csv(&path, None).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "{}: not a text/CSV file (it holds NUL bytes)",
                path.display()
            )
        );
    }

    #[test]
    fn globs_and_matching() {
        assert!(glob_match(b"front_*.jpg", b"front_01.jpg"));
        assert!(!glob_match(b"front_*.jpg", b"rear_01.jpg"));
        assert!(glob_match(b"f?o*", b"front"));
        assert!(glob_match(b"*", b""));
        let dir = tempfile::tempdir().unwrap();
        for n in ["a_0.png", "a_1.png", "b_0.png", "notes.txt"] {
            std::fs::write(dir.path().join(n), b"x").unwrap();
        }
        assert_eq!(list_images(dir.path()).unwrap().len(), 3);
        assert_eq!(list_images(&dir.path().join("a_*.png")).unwrap().len(), 2);
        assert!(list_images(&dir.path().join("z*.png")).is_err());
        let images = list_images(dir.path()).unwrap();
        let table = parse("image,distance_in\na_0.png,1\na_1,2\nmissing.png,3\n", None).unwrap();
        let (m, w) = match_images(&table, &images);
        assert_eq!(m.len(), 2);
        assert!(
            w.iter()
                .any(|w| w.contains("line 4") && w.contains("missing.png"))
        );
        assert!(
            w.iter()
                .any(|w| w.contains("b_0.png") && w.contains("no distance"))
        );
    }
}
