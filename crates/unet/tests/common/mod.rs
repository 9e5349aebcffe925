//! Shared by the test binaries that read the PyTorch reference data.

use std::path::PathBuf;

/// A file of `../shared/reference/smp-unet-resnet34/` (read in place, never copied).
pub fn reference(file: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/reference/smp-unet-resnet34")
        .join(file);
    assert!(
        p.exists(),
        "reference data missing: {} (the project expects ../shared beside it)",
        p.display()
    );
    p
}
