//! Replays the training-config fuzzer's minimised corpus (`fuzz/replay/train_config.corpus`)
//! and the shipped configs: every input is parsed and validated without a panic, and the
//! shipped configs are valid.

use gridnav_test_support::fuzz_corpus;
use std::path::Path;

#[test]
fn the_train_config_corpus_replays_without_a_panic() {
    let inputs = fuzz_corpus::inputs("train_config").unwrap();
    assert!(inputs.len() > 100, "the corpus is committed");
    for data in &inputs {
        if let Ok(text) = std::str::from_utf8(data)
            && let Ok(config) = gridnav_trainer::TrainConfig::from_toml(text)
        {
            let _ = config.generator.scenario.validate();
        }
    }
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    for entry in std::fs::read_dir(configs).unwrap() {
        let path = entry.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            gridnav_trainer::TrainConfig::from_toml(&text).is_ok(),
            "{}",
            path.display()
        );
    }
}
