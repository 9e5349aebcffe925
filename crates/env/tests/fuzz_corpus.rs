//! Replays the scenario fuzzer's corpus (`fuzz/corpus/scenario`, minimised by `cargo fuzz
//! cmin`) and its seeds: every input is parsed, validated and, when valid, stepped, as the
//! fuzz target does, without a panic. See fuzz/README.md for running the fuzzer itself.

use gridnav_env::{Action, Env, Scenario};
use std::path::Path;

/// The files of the named folders under `fuzz/`.
fn inputs(folders: &[&str]) -> Vec<std::path::PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz");
    let mut files: Vec<_> = folders
        .iter()
        .flat_map(|f| std::fs::read_dir(root.join(f)).unwrap_or_else(|e| panic!("fuzz/{f}: {e}")))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    files
}

#[test]
fn the_scenario_corpus_replays_without_a_panic() {
    let files = inputs(&["corpus/scenario", "seeds/scenario"]);
    assert!(files.len() > 4, "the corpus is committed");
    let mut stepped = 0;
    for path in files {
        let data = std::fs::read(&path).unwrap();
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
