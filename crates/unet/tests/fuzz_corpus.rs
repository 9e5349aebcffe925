//! Replays the fuzzers' minimised corpora of the model's files (`fuzz/replay/manifest`,
//! `smp_weights`, `burnpack`; the last two hold only their inputs of at most 16 KiB): every
//! input goes through the same checks as in its fuzz target without a panic.

use gridnav_test_support::fuzz_corpus;
use gridnav_unet::burn::prelude::Device;
use gridnav_unet::{UnetConfig, checkpoint, weights};

#[test]
fn the_model_file_corpora_replay_without_a_panic() {
    let manifests = fuzz_corpus::inputs("manifest").unwrap();
    assert!(manifests.len() > 100, "the corpus is committed");
    for data in &manifests {
        if let Ok(text) = std::str::from_utf8(data) {
            let _ = checkpoint::parse_manifest(text, "corpus");
        }
    }
    let mut model = UnetConfig::new().init(&Device::flex());
    for data in fuzz_corpus::inputs("smp_weights").unwrap() {
        let _ = weights::load_smp_into(&mut model, &data, "corpus");
    }
    for data in fuzz_corpus::inputs("burnpack").unwrap() {
        let _ = checkpoint::decode_into(&mut model, data, "corpus");
    }
}
