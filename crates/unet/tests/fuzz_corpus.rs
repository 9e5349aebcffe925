//! Replays the fuzzers' corpora of the model's files (`fuzz/corpus/manifest`,
//! `smp_weights`, `burnpack`): every input goes through the same checks as in its fuzz
//! target without a panic.

use gridnav_unet::burn::prelude::Device;
use gridnav_unet::{UnetConfig, checkpoint, weights};
use std::path::Path;

fn corpus(target: &str) -> Vec<Vec<u8>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/corpus")
        .join(target);
    let files: Vec<Vec<u8>> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| std::fs::read(e.unwrap().path()).unwrap())
        .collect();
    assert!(!files.is_empty(), "fuzz/corpus/{target} is committed");
    files
}

#[test]
fn the_model_file_corpora_replay_without_a_panic() {
    for data in corpus("manifest") {
        if let Ok(text) = std::str::from_utf8(&data) {
            let _ = checkpoint::parse_manifest(text, "corpus");
        }
    }
    let mut model = UnetConfig::new().init(&Device::flex());
    for data in corpus("smp_weights") {
        let _ = weights::load_smp_into(&mut model, &data, "corpus");
    }
    for data in corpus("burnpack") {
        let _ = checkpoint::decode_into(&mut model, data, "corpus");
    }
}
