//! Checkpoint weights (`model.bpk`, burnpack): decoding arbitrary bytes never panics. The
//! SHA-256 check in front of it is left out here so that the decoder itself is reached.
#![no_main]

use gridnav_unet::burn::prelude::Device;
use gridnav_unet::{Unet, UnetConfig};
use libfuzzer_sys::fuzz_target;
use std::sync::{Mutex, OnceLock};

fn model() -> &'static Mutex<Unet> {
    static MODEL: OnceLock<Mutex<Unet>> = OnceLock::new();
    MODEL.get_or_init(|| Mutex::new(UnetConfig::new().init(&Device::flex())))
}

fuzz_target!(|data: &[u8]| {
    let mut model = model().lock().unwrap_or_else(|e| e.into_inner());
    let _ = gridnav_unet::checkpoint::decode_into(&mut model, data.to_vec(), "fuzz input");
});
