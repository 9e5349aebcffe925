//! Evaluation suite files: parsing and validation never panic.
#![no_main]

use gridnav_policies::Suite;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = Suite::from_json(text, "fuzz input");
    }
});
