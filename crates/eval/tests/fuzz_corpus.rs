//! Replays the suite fuzzer's minimised corpus (`fuzz/replay/suite.corpus`) and the shipped
//! suites: every input is parsed and validated without a panic, and the shipped suites load.

use gridnav_eval::Suite;
use gridnav_test_support::fuzz_corpus;
use std::path::Path;

#[test]
fn the_suite_corpus_replays_without_a_panic() {
    let inputs = fuzz_corpus::inputs("suite").unwrap();
    assert!(inputs.len() > 100, "the corpus is committed");
    for data in &inputs {
        if let Ok(text) = std::str::from_utf8(data) {
            let _ = Suite::from_json(text, "corpus");
        }
    }
    let datasets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets");
    for entry in std::fs::read_dir(datasets).unwrap() {
        let path = entry.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(Suite::from_json(&text, "shipped").is_ok(), "{}", path.display());
    }
}
