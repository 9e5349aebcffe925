//! Picture files written whole or not at all: each writer draws into a temporary file beside
//! its destination and renames it into place, so an error (or a crash) never leaves a
//! half-written picture where the old one was.

use crate::RenderError;
use crate::draw::Result;
use std::path::{Path, PathBuf};

/// A temporary path beside `path`, keeping its extension last (image encoders choose the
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
pub fn ensure_parent(path: &Path) -> Result<()> {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => {
            std::fs::create_dir_all(dir).map_err(|e| RenderError::io(dir, e))
        }
        _ => Ok(()),
    }
}

/// Runs `write` on a temporary path beside `path` (its folder created if needed), then
/// renames it into place; on error the temporary file is removed and `path` is untouched.
pub fn write_via_temp<T>(path: &Path, write: impl FnOnce(&Path) -> Result<T>) -> Result<T> {
    ensure_parent(path)?;
    let tmp = temp_path(path);
    let written = write(&tmp).and_then(|v| commit(&tmp, path).map(|()| v));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// Moves the finished temporary file `tmp` to `path`.
pub(crate) fn commit(tmp: &Path, path: &Path) -> Result<()> {
    std::fs::rename(tmp, path).map_err(|e| RenderError::io(path, e))
}
