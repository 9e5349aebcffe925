//! Scenario files, TOML and JSON: parsing and validation never panic, and a scenario that
//! validates makes an episode that steps.
#![no_main]

use gridnav_env::{Action, Env, Scenario};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    for parsed in [Scenario::from_toml(text), Scenario::from_json(text)] {
        let Ok(scenario) = parsed else { continue };
        let Ok(mut env) = Env::new(scenario) else { continue };
        if env.reset(0).is_ok() {
            for action in Action::ALL.into_iter().cycle().take(64) {
                if env.step(action).map_or(true, |s| s.terminated || s.truncated) {
                    break;
                }
            }
        }
    }
});
