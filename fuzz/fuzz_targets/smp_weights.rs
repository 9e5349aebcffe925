//! smp `state_dict` safetensors files (`cargo xtask import`): every check runs on the bytes
//! without panicking; one model is reused, as a failed load leaves it untouched.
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
    let _ = gridnav_unet::weights::load_smp_into(&mut model, data, "fuzz input");
});
