//! The packed fuzz corpora of `fuzz/replay/` (written by `fuzz/pack.py`), for the tests that
//! replay them in `cargo test`.

use std::path::{Path, PathBuf};

/// The packed corpus of a fuzz target: `fuzz/replay/TARGET.corpus` of this repository (this
/// crate lives in `crates/test-support`, two levels below its root).
pub fn path(target: &str) -> PathBuf {
    repository_root()
        .join("fuzz/replay")
        .join(format!("{target}.corpus"))
}

/// The repository's root folder.
pub fn repository_root() -> PathBuf {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    here.parent()
        .and_then(Path::parent)
        .expect("crates/test-support is two levels below the repository root")
        .to_path_buf()
}

/// Every input of a packed corpus: each stored as its length (8 bytes, little-endian)
/// and its bytes. A damaged pack is an error naming it.
pub fn inputs(target: &str) -> std::io::Result<Vec<Vec<u8>>> {
    read(&path(target))
}

/// Every input of the packed corpus file at `path` (see [`inputs`]).
pub fn read(path: &Path) -> std::io::Result<Vec<Vec<u8>>> {
    let bytes = std::fs::read(path)?;
    let damaged = || std::io::Error::other(format!("{}: damaged corpus pack", path.display()));
    let mut rest = bytes.as_slice();
    let mut inputs = Vec::new();
    while !rest.is_empty() {
        let (len, tail) = rest.split_at_checked(8).ok_or_else(damaged)?;
        let len = usize::try_from(u64::from_le_bytes(len.try_into().map_err(|_| damaged())?))
            .map_err(|_| damaged())?;
        let (input, tail) = tail.split_at_checked(len).ok_or_else(damaged)?;
        inputs.push(input.to_vec());
        rest = tail;
    }
    Ok(inputs)
}
