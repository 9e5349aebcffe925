//! Checkpoint manifests (`manifest.json`): parsing and checks never panic, and what passes
//! can be built without exhausting memory.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data)
        && let Ok(manifest) = gridnav_unet::checkpoint::parse_manifest(text, "fuzz input")
    {
        let a = &manifest.architecture;
        assert!(a.in_channels <= gridnav_unet::checkpoint::MAX_CHANNELS);
        assert!(a.classes <= gridnav_unet::checkpoint::MAX_CHANNELS);
    }
});
