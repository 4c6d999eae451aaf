//! Output files: atomic where that is safe, direct where it is not, and no temporary left
//! behind on an error or a signal.
//!
//! - A regular file (new or existing) is written into a temporary file beside it and renamed
//!   onto it, so a reader sees the old content or the new, never half of it.
//! - A symbolic link is followed to its final target, which is then written as above (the link
//!   is kept).
//! - A FIFO, a device (`/dev/null`, `/dev/full`, a tty), and the process's own streams
//!   (`/dev/stdout`, `/dev/stderr`, `/dev/fd/N`, `/proc/...`) are opened and written directly:
//!   nothing is ever renamed over a file that is not a regular file.
//! - Every live temporary file is registered; [`remove_temporaries_on_signals`] removes them on
//!   SIGINT or SIGTERM before the process exits with 130 or 143.
//! - [`OutputSet`] stages the files of a command that writes several, and commits them together
//!   at the end: a failure while staging leaves none of them.

use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard, PoisonError};

use tempfile::TempPath;

/// How many symbolic links are followed before giving up (the kernel's own limit).
const MAX_LINK_HOPS: usize = 40;

/// The paths of the temporary files alive now, removed by the signal handler.
static LIVE_TEMPORARIES: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// The registry, usable even after a panic elsewhere poisoned it.
fn live_temporaries() -> MutexGuard<'static, Vec<PathBuf>> {
    LIVE_TEMPORARIES
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
}

/// Installs a handler that removes every live temporary file on SIGINT or SIGTERM and exits
/// with 128 + the signal's number (130, 143), as a shell reports a killed command.
///
/// [`crate::run_main`] calls it; a tool does not need to.
///
/// # Errors
/// Fails when the handler's thread or signal registration cannot be set up.
#[cfg(unix)]
pub fn remove_temporaries_on_signals() -> io::Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])?;
    std::thread::Builder::new()
        .name("laserprof-signals".into())
        .spawn(move || {
            if let Some(signal) = signals.forever().next() {
                // The registry stays locked until exit, so no new temporary can appear.
                let live = live_temporaries();
                for path in live.iter() {
                    let _ = fs::remove_file(path);
                }
                std::process::exit(128 + signal);
            }
        })?;
    Ok(())
}

/// Without Unix signals there is nothing to install.
///
/// # Errors
/// Never fails.
#[cfg(not(unix))]
pub fn remove_temporaries_on_signals() -> io::Result<()> {
    Ok(())
}

/// A temporary file beside its target, registered for removal on a signal; dropping it
/// uncommitted removes it.
struct LiveTemporary {
    path: Option<TempPath>,
}

impl LiveTemporary {
    /// Creates a temporary file in `target`'s directory.
    fn beside(target: &Path) -> io::Result<(File, Self)> {
        let dir = parent_dir(target);
        // Created under the lock: a signal cannot come between creation and registration.
        let mut live = live_temporaries();
        let (file, path) = tempfile::Builder::new()
            .prefix(".laserprof-")
            .suffix(".tmp")
            .tempfile_in(dir)?
            .into_parts();
        live.push(path.to_path_buf());
        Ok((file, Self { path: Some(path) }))
    }

    /// Renames the temporary file onto `target`.
    fn persist(mut self, target: &Path) -> io::Result<()> {
        let mut live = live_temporaries();
        let Some(path) = self.path.take() else {
            return Ok(());
        };
        unregister(&mut live, &path);
        // On failure the error hands the temporary back; dropping it removes the file.
        path.persist(target).map_err(|e| e.error)
    }
}

impl Drop for LiveTemporary {
    fn drop(&mut self) {
        if let Some(path) = self.path.take() {
            let mut live = live_temporaries();
            unregister(&mut live, &path);
            drop(path);
        }
    }
}

fn unregister(live: &mut Vec<PathBuf>, path: &Path) {
    if let Some(i) = live.iter().position(|p| p == path) {
        live.swap_remove(i);
    }
}

/// The directory a file lives in (`.` for a bare file name).
fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Where the bytes for an output path really go.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Destination {
    /// A regular file, new or existing (the final target of any symbolic links): written
    /// through a temporary file beside it, then renamed onto it.
    Replace(PathBuf),
    /// A FIFO, a device or one of the process's streams: opened and written in place.
    Direct(PathBuf),
}

/// True for the process's own streams, whose symbolic links lead into `/proc` and must be
/// opened, not followed (`/dev/stdout` -> `/proc/self/fd/1` -> `pipe:[...]`).
fn is_process_stream(path: &Path) -> bool {
    ["/dev/stdin", "/dev/stdout", "/dev/stderr"]
        .iter()
        .any(|s| path == Path::new(s))
        || path.starts_with("/dev/fd")
        || path.starts_with("/proc")
}

/// Follows `path`'s symbolic links and decides how to write it.
fn destination(path: &Path) -> io::Result<Destination> {
    let mut current = path.to_path_buf();
    for _ in 0..MAX_LINK_HOPS {
        if is_process_stream(&current) {
            return Ok(Destination::Direct(path.to_path_buf()));
        }
        let meta = match fs::symlink_metadata(&current) {
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                return Ok(Destination::Replace(current));
            }
            other => other?,
        };
        let kind = meta.file_type();
        if kind.is_symlink() {
            let link = fs::read_link(&current)?;
            current = if link.is_absolute() {
                link
            } else {
                parent_dir(&current).join(link)
            };
        } else if kind.is_file() {
            return Ok(Destination::Replace(current));
        } else if kind.is_dir() {
            return Err(io::Error::new(
                io::ErrorKind::IsADirectory,
                format!("{} is a directory, not a file", current.display()),
            ));
        } else {
            return Ok(Destination::Direct(current));
        }
    }
    Err(io::Error::other(format!(
        "{}: more than {MAX_LINK_HOPS} symbolic links to follow",
        path.display()
    )))
}

/// Opens a FIFO, device or stream for writing, without creating or truncating anything.
fn open_direct(path: &Path) -> io::Result<File> {
    // Append: a stream redirected to a file (`>> log`) keeps what is already there.
    fs::OpenOptions::new().append(true).open(path)
}

/// The mode the new file gets: the mode of the file it replaces, or rw-r--r-- when it is new
/// (the temporary file is created private, 0600).
fn permissions_for(target: &Path, temp: &File) -> io::Result<fs::Permissions> {
    match fs::metadata(target) {
        Ok(meta) => Ok(meta.permissions()),
        Err(_) => Ok(default_permissions(temp.metadata()?.permissions())),
    }
}

#[cfg(unix)]
fn default_permissions(mut permissions: fs::Permissions) -> fs::Permissions {
    use std::os::unix::fs::PermissionsExt;
    permissions.set_mode(0o644);
    permissions
}

#[cfg(not(unix))]
fn default_permissions(permissions: fs::Permissions) -> fs::Permissions {
    permissions
}

/// Flushes a finished temporary file to disk with its final mode.
fn seal(temp: &File, target: &Path) -> io::Result<()> {
    temp.set_permissions(permissions_for(target, temp)?)?;
    temp.sync_all()
}

/// Writes `bytes` to `path`: atomically for a regular file (see the module's rules), directly
/// for a FIFO or a device.
///
/// # Errors
/// Fails when the directory does not exist or is not writable, a write fails (a full device
/// included) or the rename fails; no temporary file is left behind.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut out = AtomicFile::create(path)?;
    out.write_all(bytes)?;
    out.commit()
}

/// A file being written: for a regular file nothing appears at the target path until
/// [`AtomicFile::commit`], and dropping it uncommitted removes the temporary file; a FIFO or
/// a device is written as the bytes come.
pub struct AtomicFile {
    writer: io::BufWriter<File>,
    mode: FileMode,
}

enum FileMode {
    Replace {
        target: PathBuf,
        temp: LiveTemporary,
    },
    Direct,
}

impl AtomicFile {
    /// Starts writing `path`: a temporary file beside its (final) target, or the FIFO or
    /// device itself.
    ///
    /// # Errors
    /// Fails when `path` is a directory, the temporary file cannot be created in the target's
    /// directory, or the FIFO or device cannot be opened.
    pub fn create(path: &Path) -> io::Result<Self> {
        let (file, mode) = match destination(path)? {
            Destination::Replace(target) => {
                let (file, temp) = LiveTemporary::beside(&target)?;
                (file, FileMode::Replace { target, temp })
            }
            Destination::Direct(device) => (open_direct(&device)?, FileMode::Direct),
        };
        Ok(Self {
            writer: io::BufWriter::new(file),
            mode,
        })
    }

    /// Flushes, and renames the temporary file onto the target.
    ///
    /// # Errors
    /// Fails when flushing (a full device included), syncing or renaming fails.
    pub fn commit(self) -> io::Result<()> {
        let file = self
            .writer
            .into_inner()
            .map_err(io::IntoInnerError::into_error)?;
        match self.mode {
            FileMode::Replace { target, temp } => {
                seal(&file, &target)?;
                drop(file);
                temp.persist(&target)
            }
            FileMode::Direct => Ok(()),
        }
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.writer.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.writer.flush()
    }
}

/// Where a table goes: stdout, or a file (`-o FILE`) written as [`AtomicFile`] does.
pub enum Output {
    /// Standard output, buffered.
    Stdout(io::BufWriter<io::Stdout>),
    /// A file that appears only when [`Output::finish`] succeeds.
    File(AtomicFile),
}

impl Output {
    /// Opens `path`, or stdout when `path` is `None` or `-`.
    ///
    /// # Errors
    /// Fails as [`AtomicFile::create`] does.
    pub fn open(path: Option<&Path>) -> io::Result<Self> {
        match path {
            Some(p) if p != Path::new("-") => Ok(Self::File(AtomicFile::create(p)?)),
            _ => Ok(Self::Stdout(io::BufWriter::new(io::stdout()))),
        }
    }

    /// Flushes stdout, or commits the file.
    ///
    /// # Errors
    /// Fails when flushing or renaming fails (a broken pipe included).
    pub fn finish(self) -> io::Result<()> {
        match self {
            Self::Stdout(mut w) => w.flush(),
            Self::File(f) => f.commit(),
        }
    }
}

impl Write for Output {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match self {
            Self::Stdout(w) => w.write(buf),
            Self::File(f) => f.write(buf),
        }
    }
    fn flush(&mut self) -> io::Result<()> {
        match self {
            Self::Stdout(w) => w.flush(),
            Self::File(f) => f.flush(),
        }
    }
}

/// The files of a command that writes several, committed together: each is staged (a
/// complete, synced temporary file beside its target, or an opened FIFO or device with its
/// bytes held), and nothing reaches a target until [`OutputSet::commit`]. Dropping the set
/// uncommitted removes every temporary file.
#[derive(Default)]
pub struct OutputSet {
    staged: Vec<Staged>,
}

enum Staged {
    Replace {
        shown: PathBuf,
        target: PathBuf,
        temp: LiveTemporary,
    },
    Direct {
        shown: PathBuf,
        device: File,
        bytes: Vec<u8>,
    },
}

impl Staged {
    fn shown(&self) -> &Path {
        match self {
            Self::Replace { shown, .. } | Self::Direct { shown, .. } => shown,
        }
    }
}

impl OutputSet {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Stages `bytes` for `path`.
    ///
    /// # Errors
    /// Fails as [`AtomicFile::create`] does, or when writing the temporary file fails.
    pub fn stage(&mut self, path: &Path, bytes: &[u8]) -> io::Result<()> {
        let staged = match destination(path)? {
            Destination::Replace(target) => {
                let (mut file, temp) = LiveTemporary::beside(&target)?;
                file.write_all(bytes)?;
                seal(&file, &target)?;
                Staged::Replace {
                    shown: path.to_path_buf(),
                    target,
                    temp,
                }
            }
            Destination::Direct(device) => Staged::Direct {
                shown: path.to_path_buf(),
                device: open_direct(&device)?,
                bytes: bytes.to_vec(),
            },
        };
        self.staged.push(staged);
        Ok(())
    }

    /// Writes every staged file to its target, in the order staged; returns their paths.
    ///
    /// # Errors
    /// A [`CommitError`] naming the files already written, the one that failed and those not
    /// written.
    pub fn commit(self) -> Result<Vec<PathBuf>, CommitError> {
        let mut written = Vec::with_capacity(self.staged.len());
        let mut rest = self.staged.into_iter();
        while let Some(staged) = rest.next() {
            let shown = staged.shown().to_path_buf();
            let outcome = match staged {
                Staged::Replace { target, temp, .. } => temp.persist(&target),
                Staged::Direct {
                    mut device, bytes, ..
                } => device.write_all(&bytes).and_then(|()| device.flush()),
            };
            if let Err(source) = outcome {
                return Err(CommitError {
                    written,
                    failed: shown,
                    not_written: rest.map(|s| s.shown().to_path_buf()).collect(),
                    source,
                });
            }
            written.push(shown);
        }
        Ok(written)
    }
}

/// A commit of an [`OutputSet`] that failed part-way: what was written and what was not.
#[derive(Debug)]
pub struct CommitError {
    /// Files written before the failure.
    pub written: Vec<PathBuf>,
    /// The file whose commit failed.
    pub failed: PathBuf,
    /// Files after it, not written.
    pub not_written: Vec<PathBuf>,
    /// The cause.
    pub source: io::Error,
}

impl std::fmt::Display for CommitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let list = |paths: &[PathBuf]| {
            if paths.is_empty() {
                "none".to_string()
            } else {
                paths
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            }
        };
        write!(
            f,
            "writing {} failed; already written: {}; not written: {}",
            self.failed.display(),
            list(&self.written),
            list(&self.not_written)
        )
    }
}

impl std::error::Error for CommitError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.source)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names_in(dir: &Path) -> Vec<String> {
        let mut names: Vec<_> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn atomic_write_replaces_the_file_whole() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("model.json");
        write_atomic(&path, b"first").unwrap();
        write_atomic(&path, b"second").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"second");
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = fs::metadata(&path).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode, 0o644, "a new file is readable by others, not private");
        }
        // An uncommitted file leaves nothing behind, and is no longer registered.
        drop(AtomicFile::create(&dir.path().join("never.json")).unwrap());
        assert_eq!(names_in(dir.path()), ["model.json"]);
        assert!(!live_temporaries().iter().any(|p| p.starts_with(dir.path())));
    }

    #[test]
    fn a_live_temporary_is_registered_until_committed() {
        let dir = tempfile::tempdir().unwrap();
        let mut file = AtomicFile::create(&dir.path().join("a.csv")).unwrap();
        file.write_all(b"x").unwrap();
        let registered = || {
            live_temporaries()
                .iter()
                .filter(|p| p.starts_with(dir.path()))
                .count()
        };
        assert_eq!(registered(), 1);
        file.commit().unwrap();
        assert_eq!(registered(), 0);
        assert_eq!(names_in(dir.path()), ["a.csv"]);
    }

    #[cfg(unix)]
    #[test]
    fn a_symlink_is_written_through_and_kept() {
        let dir = tempfile::tempdir().unwrap();
        let real = dir.path().join("real.csv");
        fs::write(&real, "old").unwrap();
        // A relative link, through a second link, as `ln -s` makes them.
        std::os::unix::fs::symlink("real.csv", dir.path().join("hop.csv")).unwrap();
        std::os::unix::fs::symlink("hop.csv", dir.path().join("link.csv")).unwrap();
        let link = dir.path().join("link.csv");
        write_atomic(&link, b"new").unwrap();
        assert!(
            fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(fs::read_link(&link).unwrap(), Path::new("hop.csv"));
        assert_eq!(fs::read(&real).unwrap(), b"new");
        assert_eq!(names_in(dir.path()), ["hop.csv", "link.csv", "real.csv"]);
        // A dangling link gets its target created.
        std::os::unix::fs::symlink("later.csv", dir.path().join("dangling.csv")).unwrap();
        write_atomic(&dir.path().join("dangling.csv"), b"made").unwrap();
        assert_eq!(fs::read(dir.path().join("later.csv")).unwrap(), b"made");
    }

    #[cfg(unix)]
    #[test]
    fn a_fifo_is_written_in_place_and_stays_a_fifo() {
        use std::os::unix::fs::FileTypeExt;
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("pipe");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap();
        assert!(made.success());
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || fs::read(fifo).unwrap())
        };
        write_atomic(&fifo, b"through the pipe").unwrap();
        assert_eq!(reader.join().unwrap(), b"through the pipe");
        assert!(fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo());
        assert_eq!(names_in(dir.path()), ["pipe"]);
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn dev_null_stays_a_device_and_dev_full_is_an_error() {
        use std::os::unix::fs::{FileTypeExt, MetadataExt};
        let null = Path::new("/dev/null");
        let before = fs::symlink_metadata(null).unwrap();
        write_atomic(null, b"gone").unwrap();
        let after = fs::symlink_metadata(null).unwrap();
        assert!(after.file_type().is_char_device());
        assert_eq!((before.ino(), before.rdev()), (after.ino(), after.rdev()));

        let full = Path::new("/dev/full");
        let before = fs::symlink_metadata(full).unwrap();
        let err = write_atomic(full, b"no room").unwrap_err();
        assert_eq!(err.raw_os_error(), Some(28), "ENOSPC, got {err}");
        let after = fs::symlink_metadata(full).unwrap();
        assert!(after.file_type().is_char_device());
        assert_eq!(before.ino(), after.ino());
    }

    #[test]
    fn a_directory_is_refused_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let err = write_atomic(dir.path(), b"x").unwrap_err();
        assert!(err.to_string().contains("is a directory"), "{err}");
        assert!(names_in(dir.path()).is_empty());
    }

    #[test]
    fn a_set_failing_on_its_second_file_writes_none() {
        let dir = tempfile::tempdir().unwrap();
        let first = dir.path().join("first.json");
        let mut set = OutputSet::new();
        set.stage(&first, b"1").unwrap();
        // The second target's directory does not exist.
        assert!(
            set.stage(&dir.path().join("missing/second.json"), b"2")
                .is_err()
        );
        drop(set);
        assert!(names_in(dir.path()).is_empty());
    }

    #[test]
    fn a_set_commits_every_file_and_names_them() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.json"), dir.path().join("b.html"));
        let mut set = OutputSet::new();
        set.stage(&a, b"a").unwrap();
        set.stage(&b, b"b").unwrap();
        // Staged, nothing visible yet but the temporaries.
        assert!(names_in(dir.path()).iter().all(|n| n.ends_with(".tmp")));
        assert_eq!(set.commit().unwrap(), [a.clone(), b.clone()]);
        assert_eq!(names_in(dir.path()), ["a.json", "b.html"]);
        assert_eq!(fs::read(&b).unwrap(), b"b");
    }

    #[test]
    fn a_commit_error_says_what_was_and_was_not_written() {
        let err = CommitError {
            written: vec![PathBuf::from("a.json")],
            failed: PathBuf::from("b.json"),
            not_written: vec![PathBuf::from("c.html")],
            source: io::Error::from(io::ErrorKind::StorageFull),
        };
        assert_eq!(
            err.to_string(),
            "writing b.json failed; already written: a.json; not written: c.html"
        );
    }
}
