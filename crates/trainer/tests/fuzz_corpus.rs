//! Replays the training-config fuzzer's corpus (`fuzz/corpus/train_config`): every input
//! is parsed and validated without a panic.

use std::path::Path;

#[test]
fn the_train_config_corpus_replays_without_a_panic() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut files = 0;
    for folder in ["fuzz/corpus/train_config", "configs"] {
        for entry in std::fs::read_dir(root.join(folder)).unwrap_or_else(|e| panic!("{folder}: {e}")) {
            let data = std::fs::read(entry.unwrap().path()).unwrap();
            files += 1;
            if let Ok(text) = std::str::from_utf8(&data)
                && let Ok(config) = gridnav_trainer::TrainConfig::from_toml(text)
            {
                let _ = config.generator.scenario.validate();
            }
        }
    }
    assert!(files > 2, "the corpus is committed");
}
