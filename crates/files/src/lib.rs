//! Files written whole or not at all. A writer writes into a temporary file beside its
//! destination (same folder, so the rename cannot cross file systems) and the file is then
//! renamed into place: an error or a crash never leaves a half-written file where the old
//! one was, and a reader never sees one. Every gridnav crate that writes a file (a
//! checkpoint, a run folder's state, a picture, an episode table, a summary) writes it
//! through [`write_atomic`] or [`write_via_temp`].

use std::path::{Path, PathBuf};

/// A file or folder that could not be written.
#[derive(Debug, thiserror::Error)]
#[error("{}: {source}", path.display())]
pub struct FileError {
    /// The file or folder.
    pub path: PathBuf,
    /// What went wrong.
    #[source]
    pub source: std::io::Error,
}

impl FileError {
    /// An I/O error on `path`.
    pub fn new(path: &Path, source: std::io::Error) -> Self {
        Self {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// The temporary path beside `path`, its extension kept last (image encoders choose the
/// format from it): `dir/.NAME.PID.tmp.EXT`.
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.tmp.{ext}", std::process::id()))
}

/// Creates `path`'s parent folder if it is missing.
pub fn ensure_parent(path: &Path) -> Result<(), FileError> {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => {
            std::fs::create_dir_all(dir).map_err(|e| FileError::new(dir, e))
        }
        _ => Ok(()),
    }
}

/// Moves the finished temporary file `tmp` (from [`temp_path`]) to `path`.
pub fn commit(tmp: &Path, path: &Path) -> Result<(), FileError> {
    std::fs::rename(tmp, path).map_err(|e| FileError::new(path, e))
}

/// Runs `write` on [`temp_path`]`(path)` (the parent folder created if needed), then renames
/// it into place; on error the temporary file is removed and `path` is untouched. The
/// writer's error type takes [`FileError`]s, so each crate keeps its own typed errors.
pub fn write_via_temp<T, E: From<FileError>>(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<T, E>,
) -> Result<T, E> {
    ensure_parent(path)?;
    let tmp = temp_path(path);
    let written = write(&tmp).and_then(|v| commit(&tmp, path).map(|()| v).map_err(E::from));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// Writes `bytes` to `path` whole or not at all (see [`write_via_temp`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    write_via_temp(path, |tmp| {
        std::fs::write(tmp, bytes).map_err(|e| FileError::new(tmp, e))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh folder of this test's own under the system's temporary folder.
    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("gridnav-files-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn a_file_is_replaced_whole_and_no_temporary_file_stays() {
        let dir = scratch("replaced");
        let path = dir.join("sub").join("summary.json");
        write_atomic(&path, b"first").unwrap();
        write_atomic(&path, b"second").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"second");
        let names: Vec<_> = std::fs::read_dir(path.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["summary.json"]);
    }

    #[test]
    fn a_failed_writer_leaves_the_old_file_and_no_temporary_file() {
        let dir = scratch("failed");
        let path = dir.join("episodes.csv");
        write_atomic(&path, b"old").unwrap();
        let failed: Result<(), FileError> = write_via_temp(&path, |tmp| {
            std::fs::write(tmp, b"half").unwrap();
            Err(FileError::new(tmp, std::io::Error::other("the writer failed")))
        });
        let e = failed.unwrap_err();
        assert!(e.to_string().contains("the writer failed"), "{e}");
        assert_eq!(std::fs::read(&path).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(dir).unwrap().count(), 1);
    }

    #[test]
    fn the_temporary_path_keeps_the_extension_last_beside_the_file() {
        let tmp = temp_path(Path::new("out/run.gif"));
        assert_eq!(tmp.parent(), Some(Path::new("out")));
        assert_eq!(tmp.extension().unwrap(), "gif");
        assert!(
            tmp.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with(".run.gif.")
        );
    }

    #[test]
    fn a_destination_that_cannot_be_written_is_an_error_naming_it() {
        let dir = scratch("blocked");
        let blocker = dir.join("file");
        std::fs::write(&blocker, b"x").unwrap();
        let e = write_atomic(&blocker.join("below.json"), b"y").unwrap_err();
        assert!(e.path.ends_with("file"), "{e}");
    }
}
