//! Validation: the fixed set of samples a run is validated on, and the masked RMSE of a model
//! on it in eval mode.

use crate::TrainLoss;
use crate::batch::Batch;
use crate::config::TrainConfig;
use crate::error::TrainError;
use gridnav_generator::{LabelSource, Sample};
use gridnav_unet::Unet;
use gridnav_unet::burn::prelude::*;

/// A deterministic validation set of up to `validation_samples` samples spread over the
/// validation episodes: from each seed once, the teacher's steps `stride, 2 stride, ...` (as
/// many as that seed's share, fewer if its episode is shorter), so early and late moments of
/// many maps are represented.
pub fn validation_set(config: &TrainConfig) -> Result<Vec<Sample>, TrainError> {
    let seeds = &config.validation_seeds;
    let share = config.validation_samples.div_ceil(seeds.len()).max(1);
    let mut out = Vec::with_capacity(config.validation_samples);
    for &seed in seeds {
        if out.len() >= config.validation_samples {
            break;
        }
        let mut source = LabelSource::on_seeds(&config.generator, vec![seed])?;
        let mut taken = 0;
        let mut step = 0usize;
        // `episodes()` is 1 while the first episode runs; it grows when the episode ends.
        while taken < share && out.len() < config.validation_samples && source.episodes() == 1 {
            let s = source.next_sample()?;
            step += 1;
            if step.is_multiple_of(config.validation_stride) {
                out.push(s);
                taken += 1;
            }
        }
    }
    Ok(out)
}

/// Mean masked RMSE of `model` in eval mode (BatchNorm on its running statistics), on the
/// plain `device`, over `samples` in batches of `batch`. `model` may be the one in training,
/// on an autodiff device: it is left as it was (its running statistics included).
pub fn validation_loss(
    model: &Unet,
    samples: &[Sample],
    batch: usize,
    rows: usize,
    cols: usize,
    device: &Device,
    loss: TrainLoss,
) -> f64 {
    let device = device.clone();
    // `valid()`, not `to_device` alone: moving an autodiff model to the plain device keeps its
    // parameters autodiff tensors, so BatchNorm would run in training mode (normalising by
    // each validation batch's own statistics) and fold those batches into the model's running
    // statistics. `valid()` gives plain tensors and turns training mode off.
    let model = model.valid().to_device(&device);
    let mut total = 0.0;
    let mut count = 0;
    for chunk in samples.chunks(batch.max(1)) {
        let b = Batch::from_samples(chunk, rows, cols, &device);
        let v = loss
            .of(model.forward(b.input), b.target, b.mask)
            .into_data()
            .try_to_vec::<f32>()
            .map_or(f64::NAN, |v| v[0] as f64);
        total += v * chunk.len() as f64;
        count += chunk.len();
    }
    total / count.max(1) as f64
}
