//! Turning samples into tensors.

use gridnav_generator::Sample;
use gridnav_unet::burn::prelude::*;
use gridnav_unet::burn::tensor::TensorData;

/// A batch on a device: input `[B, C, H, W]` (`C` the samples' input layers), target and
/// mask `[B, 1, H, W]`.
pub struct Batch {
    /// Network input.
    pub input: Tensor<4>,
    /// Destination maps `D'`.
    pub target: Tensor<4>,
    /// Loss mask.
    pub mask: Tensor<4>,
}

impl Batch {
    /// Stacks samples of a `rows x cols` grid.
    pub fn from_samples(samples: &[Sample], rows: usize, cols: usize, device: &Device) -> Self {
        let b = samples.len();
        let n = rows * cols;
        let channels = samples
            .first()
            .map_or(gridnav_policies::INPUT_CHANNELS, |s| s.input.len() / n);
        let mut input = Vec::with_capacity(b * channels * n);
        let mut target = Vec::with_capacity(b * n);
        let mut mask = Vec::with_capacity(b * n);
        for s in samples {
            input.extend_from_slice(&s.input);
            target.extend_from_slice(&s.target);
            mask.extend_from_slice(&s.mask);
        }
        let t =
            |v: Vec<f32>, c: usize| Tensor::<4>::from_data(TensorData::new(v, [b, c, rows, cols]), device);
        Self {
            input: t(input, channels),
            target: t(target, 1),
            mask: t(mask, 1),
        }
    }
}
