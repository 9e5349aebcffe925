//! Training configs (TOML): parsing and validation never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data)
        && let Ok(config) = gridnav_trainer::TrainConfig::from_toml(text)
    {
        let _ = config.generator.scenario.validate();
    }
});
