//! Replays the suite fuzzer's corpus (`fuzz/corpus/suite`) and the shipped suites: every
//! input is parsed and validated without a panic, and the shipped suites load.

use gridnav_policies::Suite;
use std::path::Path;

#[test]
fn the_suite_corpus_replays_without_a_panic() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut loaded = 0;
    for folder in ["fuzz/corpus/suite", "datasets"] {
        for entry in std::fs::read_dir(root.join(folder)).unwrap_or_else(|e| panic!("{folder}: {e}")) {
            let data = std::fs::read(entry.unwrap().path()).unwrap();
            if let Ok(text) = std::str::from_utf8(&data)
                && Suite::from_json(text, "corpus").is_ok()
            {
                loaded += 1;
            }
        }
    }
    assert!(loaded >= 3, "the shipped suites load");
}
