//! Fresh weights from a seed: burn's lazily initialised parameters drawn at once, under a
//! process-wide lock, on the CPU, so a seed gives the same model on every backend.

use gridnav_unet::burn::module::{Module, ModuleVisitor, Param};
use gridnav_unet::burn::prelude::*;
use gridnav_unet::{Unet, UnetConfig};

/// burn draws initial weights from the device's RNG, which is shared by the whole process:
/// seeding it and building the model must not interleave with another thread doing the same.
pub(crate) static INIT_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// A fresh model on `device` whose initial weights depend only on `seed` (within this
/// process, as long as nothing else draws from the device RNG at the same time; see
/// `INIT_LOCK`). The weights are always drawn on the CPU (burn-flex's RNG) and then moved,
/// so a seed gives the same model on every backend: each backend's RNG draws other numbers.
pub fn seeded_init(device: &Device, seed: u64) -> Unet {
    seeded_init_of(&UnetConfig::new(), device, seed)
}

/// [`seeded_init`] of the architecture `config` (a variant with more input layers).
pub fn seeded_init_of(config: &UnetConfig, device: &Device, seed: u64) -> Unet {
    let cpu = if device.is_autodiff() {
        Device::flex().autodiff()
    } else {
        Device::flex()
    };
    let model = {
        let _guard = INIT_LOCK
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        cpu.seed(seed);
        let model = config.init(&cpu);
        // burn initialises parameters lazily, at their first use, from the RNG of the device
        // they are on by then: draw them all now, here, while the seeded RNG is ours.
        model.visit(&mut Materialize);
        model
    };
    if *device == cpu {
        model
    } else if device.is_autodiff() {
        // `fork`, not `to_device`: a move on an autodiff device would be a differentiable
        // operation, leaving the parameters as non-leaf nodes that gather no gradients.
        model.fork(device)
    } else {
        model.to_device(device)
    }
}

/// Reads every float parameter once, which makes burn draw the lazily initialised ones.
struct Materialize;

impl ModuleVisitor for Materialize {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let _ = param.val();
    }
}
