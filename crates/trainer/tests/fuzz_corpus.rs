//! Replays the training-config fuzzer's minimised corpus (`fuzz/replay/train_config.corpus`)
//! and the shipped configs: every input is parsed and validated without a panic (as a
//! training config and as a reinforcement-learning one), and the shipped configs parse
//! (`rl*.toml` as `cargo xtask rl`'s).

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
        if let Ok(text) = std::str::from_utf8(data)
            && let Ok(config) = gridnav_trainer::RlConfig::from_toml(text)
        {
            let _ = config.validate();
        }
    }
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    for entry in std::fs::read_dir(configs).unwrap() {
        let path = entry.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        let parses = if gridnav_trainer::RlConfig::is_config_file(&path) {
            gridnav_trainer::RlConfig::from_toml(&text).is_ok()
        } else {
            gridnav_trainer::TrainConfig::from_toml(&text).is_ok()
        };
        assert!(parses, "{}", path.display());
    }
}
