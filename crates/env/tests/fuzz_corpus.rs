//! Replays the scenario fuzzer's minimised corpus (`fuzz/replay/scenario.corpus`) and its
//! seeds: every input is parsed, validated and, when valid, stepped, as the fuzz target
//! does, without a panic. See fuzz/README.md for running the fuzzer itself.

use gridnav_env::{Action, Env, Scenario};
use gridnav_test_support::fuzz_corpus;
use std::path::Path;

#[test]
fn the_scenario_corpus_replays_without_a_panic() {
    let mut inputs = fuzz_corpus::inputs("scenario").unwrap();
    assert!(inputs.len() > 100, "the corpus is committed");
    let seeds = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/seeds/scenario");
    for entry in std::fs::read_dir(seeds).unwrap() {
        inputs.push(std::fs::read(entry.unwrap().path()).unwrap());
    }
    let mut stepped = 0;
    for data in inputs {
        let Ok(text) = std::str::from_utf8(&data) else {
            continue;
        };
        for parsed in [Scenario::from_toml(text), Scenario::from_json(text)] {
            let Ok(scenario) = parsed else { continue };
            let Ok(mut env) = Env::new(scenario) else { continue };
            if env.reset(0).is_ok() {
                stepped += 1;
                for action in Action::ALL.into_iter().cycle().take(64) {
                    if env.step(action).map_or(true, |s| s.terminated || s.truncated) {
                        break;
                    }
                }
            }
        }
    }
    assert!(stepped >= 4, "the seeds at least make episodes");
}

#[test]
fn packs_read_back_and_a_damaged_one_is_an_error() {
    let path = std::env::temp_dir().join(format!("gridnav-pack-{}.corpus", std::process::id()));
    let mut pack = Vec::new();
    for input in [&b"rows = 16"[..], b"", b"cols = 20\n"] {
        pack.extend_from_slice(&(input.len() as u64).to_le_bytes());
        pack.extend_from_slice(input);
    }
    std::fs::write(&path, &pack).unwrap();
    let back = fuzz_corpus::read(&path).unwrap();
    assert_eq!(
        back,
        vec![b"rows = 16".to_vec(), Vec::new(), b"cols = 20\n".to_vec()]
    );
    std::fs::write(&path, &pack[..pack.len() - 1]).unwrap();
    let err = fuzz_corpus::read(&path).unwrap_err();
    assert!(err.to_string().contains("damaged"), "{err}");
    std::fs::remove_file(&path).unwrap();
    assert!(fuzz_corpus::inputs("no-such-target").is_err());
}
