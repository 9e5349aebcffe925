//! Shared by the test binaries that check the U-Net against PyTorch.
//!
//! The data they check against is in the repository: `fixtures/smp-seeded/` beside this
//! folder, PyTorch's smp outputs, loss and gradients for the seeded weights of
//! `gridnav_unet::seeded` (made by `scripts/make_smp_fixture.py`; its README says how). An
//! independent reference made elsewhere, a folder with smp's `weights.safetensors`,
//! `io.safetensors` and `keys.txt` (the same layout), is checked as well where the
//! environment variable `GRIDNAV_SMP_REFERENCE` names one: an optional extra, never needed.

#![allow(dead_code)] // each test binary uses its own part

use gridnav_unet::seeded::{FIXTURE_SEED, seeded_smp_bytes};
use gridnav_unet::weights::read_f32_tensors;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The environment variable that may name an extra reference folder.
pub const EXTRA_REFERENCE: &str = "GRIDNAV_SMP_REFERENCE";

/// One set of PyTorch reference data: smp weights, the batch with what PyTorch made of it,
/// and smp's `state_dict` keys.
#[derive(Clone, Debug)]
pub struct Reference {
    /// What it is, for messages.
    pub name: String,
    /// smp's `state_dict` (safetensors).
    pub weights: PathBuf,
    /// Input, eval-mode logits and output, training target and mask, train-mode loss,
    /// gradients (safetensors).
    pub io: PathBuf,
    /// Every `state_dict` key, dtype and shape, tab-separated.
    pub keys: PathBuf,
}

/// The repository's fixture folder.
pub fn fixture_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/smp-seeded")
}

/// The SHA-256 of f32 tensors as the fixture script hashes them: each name, then its
/// little-endian values, in name order.
pub fn tensors_sha256(path: &Path) -> String {
    let tensors = read_f32_tensors(path).unwrap();
    let mut h = Sha256::new();
    for (name, (_, values)) in &tensors {
        h.update(name.as_bytes());
        for v in values {
            h.update(v.to_le_bytes());
        }
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// The seeded weights of the fixture, written once per test process to a temporary file,
/// and checked to be the very weights PyTorch was given (the fixture records their hash).
fn seeded_weights() -> PathBuf {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("gridnav-seeded-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("weights.safetensors");
        std::fs::write(&path, seeded_smp_bytes(FIXTURE_SEED).unwrap()).unwrap();
        let io = std::fs::read(fixture_dir().join("io.safetensors")).unwrap();
        let (_, meta) = safetensors::SafeTensors::read_metadata(&io).unwrap();
        let want = meta.metadata().as_ref().unwrap()["weights_sha256"].clone();
        assert_eq!(
            tensors_sha256(&path),
            want,
            "gridnav_unet::seeded no longer builds the weights the fixture was made for \
             (rerun scripts/make_smp_fixture.py, or mend the generator)"
        );
        path
    })
    .clone()
}

/// The repository's fixture: always there.
pub fn fixture() -> Reference {
    Reference {
        name: "the repository's fixture (seeded weights)".into(),
        weights: seeded_weights(),
        io: fixture_dir().join("io.safetensors"),
        keys: fixture_dir().join("keys.txt"),
    }
}

/// The extra reference named by `GRIDNAV_SMP_REFERENCE`, if any (a named folder that lacks
/// the files is an error, not a silent skip).
pub fn extra() -> Option<Reference> {
    let dir = PathBuf::from(std::env::var_os(EXTRA_REFERENCE)?);
    let r = Reference {
        name: format!("the reference in {}", dir.display()),
        weights: dir.join("weights.safetensors"),
        io: dir.join("io.safetensors"),
        keys: dir.join("keys.txt"),
    };
    for f in [&r.weights, &r.io, &r.keys] {
        assert!(
            f.exists(),
            "{EXTRA_REFERENCE} names {}, which lacks {}",
            dir.display(),
            f.display()
        );
    }
    Some(r)
}

/// Every reference to check: the fixture, then the extra one where named.
pub fn references() -> Vec<Reference> {
    let mut all = vec![fixture()];
    match extra() {
        Some(r) => all.push(r),
        None => eprintln!("note: {EXTRA_REFERENCE} is not set: checking the repository's fixture only"),
    }
    all
}
