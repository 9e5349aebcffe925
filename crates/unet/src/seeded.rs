//! Seeded smp weights: a whole `state_dict` of the U-Net that this crate and PyTorch build
//! alike, value for value, from a seed and the tensor names alone, for checking the model (or
//! an export pipeline) against PyTorch without shipping a weight file.
//!
//! The parity fixture in `crates/unet/tests/fixtures/smp-seeded/` was computed by PyTorch's
//! `segmentation_models_pytorch` for these weights (`scripts/make_smp_fixture.py` builds the
//! same values with numpy), so the repository holds a few hundred kilobytes of PyTorch's
//! outputs and gradients instead of a 98 MB weight file.
//!
//! Every value is `center + half * (2u - 1)` in float32, `u` the top 24 bits of a SplitMix64
//! draw divided by 2^24 (exact in float32), drawn from a stream keyed by the FNV-1a hash of
//! the tensor's name and the seed, so both languages round identically:
//!
//! | tensor | center | half-width |
//! |---|---|---|
//! | convolution weight `[O, I, kh, kw]` | 0 | sqrt(4.5 / (I kh kw)) |
//! | convolution bias (the head's) | 0 | 0.1 |
//! | BatchNorm weight | 1 | 0.5 |
//! | BatchNorm bias, running mean | 0 | 0.1 |
//! | BatchNorm running variance | 1.25 | 0.75 |
//!
//! and every BatchNorm's `num_batches_tracked` is [`SEEDED_BATCHES_TRACKED`]. The 4.5 makes
//! the eval-mode network neither vanish nor explode through its 36 layers: on the fixture's
//! input its logits spread with a standard deviation of 0.73 (3 gives 0.035, 6 gives 25), so
//! the output (after the sigmoid) varies enough for a wrong layer to show.

use crate::error::UnetError;
use crate::model::UnetConfig;
use crate::weights::{BatchCounts, F32Tensors, NUM_BATCHES_TRACKED, Raw, state_dict_shapes};
use burn::prelude::Device;
use safetensors::Dtype;
use std::collections::BTreeMap;

/// The seed of the parity fixture's weights.
pub const FIXTURE_SEED: u64 = 1;

/// The `num_batches_tracked` of every BatchNorm in a seeded state dict.
pub const SEEDED_BATCHES_TRACKED: i64 = 10;

const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;

/// SplitMix64's output function of one state.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// FNV-1a, 64 bits, of `bytes`.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xCBF2_9CE4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01B3)
    })
}

/// `count` values `center + half * (2u - 1)` of the stream of tensor `name` under `seed`.
fn draws(name: &str, seed: u64, count: usize, center: f32, half: f32) -> Vec<f32> {
    let key = fnv1a(name.as_bytes()) ^ seed.wrapping_mul(GOLDEN);
    (1..=count as u64)
        .map(|i| {
            let u = (mix(key.wrapping_add(i.wrapping_mul(GOLDEN))) >> 40) as f32 / 16_777_216.0;
            (u * 2.0 - 1.0) * half + center
        })
        .collect()
}

/// The `(center, half-width)` of tensor `name` of shape `shape` (table in the module docs).
fn range(name: &str, shape: &[usize], batch_norms: &[String]) -> (f32, f32) {
    let is_norm = batch_norms.iter().any(|p| name.starts_with(p.as_str()));
    if name.ends_with("running_var") {
        (1.25, 0.75)
    } else if is_norm && name.ends_with("weight") {
        (1.0, 0.5)
    } else if shape.len() == 4 {
        let fan_in: usize = shape[1..].iter().product();
        (0.0, (4.5 / fan_in as f64).sqrt() as f32)
    } else {
        (0.0, 0.1)
    }
}

/// Every f32 tensor of the U-Net's smp `state_dict` drawn under `seed`, and every BatchNorm's
/// step counter.
pub fn seeded_state_dict(seed: u64) -> (F32Tensors, BatchCounts) {
    let shapes = state_dict_shapes(&UnetConfig::new().init(&Device::flex()));
    let batch_norms: Vec<String> = shapes
        .iter()
        .filter_map(|(n, _)| n.strip_suffix("running_mean").map(str::to_owned))
        .collect();
    let tensors = shapes
        .into_iter()
        .map(|(name, shape)| {
            let (center, half) = range(&name, &shape, &batch_norms);
            let values = draws(&name, seed, shape.iter().product(), center, half);
            (name, (shape, values))
        })
        .collect();
    let counts = batch_norms
        .iter()
        .map(|p| (format!("{p}{NUM_BATCHES_TRACKED}"), SEEDED_BATCHES_TRACKED))
        .collect();
    (tensors, counts)
}

/// The seeded state dict under `seed` as an smp `state_dict` safetensors file (f32 tensors
/// and int64 `num_batches_tracked`), as `torch.save`-free PyTorch code would write it with
/// `safetensors.torch.save_file`.
pub fn seeded_smp_bytes(seed: u64) -> Result<Vec<u8>, UnetError> {
    let (tensors, counts) = seeded_state_dict(seed);
    let mut raw: BTreeMap<String, Raw> = BTreeMap::new();
    for (name, (shape, values)) in tensors {
        let data = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        raw.insert(
            name,
            Raw {
                dtype: Dtype::F32,
                shape,
                data,
            },
        );
    }
    for (name, count) in counts {
        raw.insert(
            name,
            Raw {
                dtype: Dtype::I64,
                shape: vec![],
                data: count.to_le_bytes().to_vec(),
            },
        );
    }
    safetensors::serialize(raw.iter().map(|(k, v)| (k.as_str(), v)), None).map_err(|e| UnetError::Format {
        path: "<seeded weights>".into(),
        reason: format!("cannot serialise: {e}"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The generator's first values, as numpy computes them in `scripts/make_smp_fixture.py`
    /// (its `--self-check` prints them): a change on either side breaks the fixture.
    #[test]
    fn splitmix_and_fnv_are_the_reference_functions() {
        // SplitMix64's published first output for state 0 + golden gamma.
        assert_eq!(mix(GOLDEN), 0xE220_A839_7B1D_CDAF);
        // FNV-1a 64 of "a".
        assert_eq!(fnv1a(b"a"), 0xAF63_DC4C_8601_EC8C);
    }

    #[test]
    fn draws_stay_in_their_range_and_depend_on_name_and_seed() {
        let a = draws("x", 1, 1000, 1.25, 0.75);
        assert!(a.iter().all(|v| (0.5..2.0).contains(v)));
        assert_ne!(a, draws("y", 1, 1000, 1.25, 0.75));
        assert_ne!(a, draws("x", 2, 1000, 1.25, 0.75));
        assert_eq!(a, draws("x", 1, 1000, 1.25, 0.75));
    }
}
