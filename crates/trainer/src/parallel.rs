//! One training step's forward and backward pass, on one device or split over several (data
//! parallel), and the optimizer update that follows it on any backend.
//!
//! On several devices the batch is cut into one contiguous shard per device; each device runs
//! a replica of the model (`Module::fork`) on its shard in its own thread, and burn's
//! [`MultiGradientsParams`] sums the replicas' gradients, each parameter on one device, as
//! burn's own multi-device training does. The loss of SPEC 8 is one RMSE over the whole
//! batch, `L = sqrt(S / C)` with `S` the masked squared error and `C` the mask's count, not a
//! mean of per-shard RMSEs: each replica backpropagates its share of the mean squared error,
//! `S_i / C`, whose gradients sum to that of `S / C`, and the sum is scaled by
//! `dL/d(S/C) = 1 / (2 L)`. So several devices compute the gradient of the same loss as one,
//! up to the order of floating-point sums, except for BatchNorm: each replica normalises by
//! its own shard's statistics (as PyTorch's DistributedDataParallel does without
//! SyncBatchNorm), and burn averages the replicas' running statistics.

use crate::TrainLoss;
use crate::adam::{FusedAdam, clip_factor, gradient_norm};
use crate::batch::Batch;
use gridnav_generator::Sample;
use gridnav_unet::burn::module::{Module, ModuleVisitor, Param};
use gridnav_unet::burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer, MultiGradientsParams};
use gridnav_unet::burn::prelude::*;
use gridnav_unet::burn::tensor::Bytes;
use gridnav_unet::{Unet, is_cpu_device};

/// The gradient of one batch's loss and what the update needs to know about it.
pub struct StepGradients {
    /// The gradients, each parameter's on one device. On several devices these are the
    /// gradients of `S / C` (see the module doc), which `factor` turns into those of `L`.
    pub grads: GradientsParams,
    /// The batch's loss, masked RMSE.
    pub loss: f64,
    /// What every gradient is multiplied by to be the gradient of the loss (1 on one device).
    pub factor: f64,
}

/// Forward and backward of `samples` (a `rows x cols` grid) through `model`, which lives on
/// `devices[0]`; on several (autodiff) devices, data parallel as the module doc says.
pub fn forward_backward(
    model: &Unet,
    samples: &[Sample],
    rows: usize,
    cols: usize,
    devices: &[Device],
    loss: TrainLoss,
) -> StepGradients {
    if devices.len() == 1 {
        let batch = Batch::from_samples(samples, rows, cols, &devices[0]);
        let value = loss.of(model.forward_train(batch.input), batch.target, batch.mask);
        let loss_value = scalar(value.clone());
        let grads = GradientsParams::from_grads(value.backward(), model);
        return StepGradients {
            grads,
            loss: loss_value,
            factor: 1.0,
        };
    }
    let count: f64 = samples
        .iter()
        .map(|s| s.mask.iter().map(|&m| f64::from(m)).sum::<f64>())
        .sum();
    let shards = shard_bounds(samples.len(), devices.len());
    let results: Vec<(GradientsParams, f64, Device)> = std::thread::scope(|scope| {
        let handles: Vec<_> = shards
            .iter()
            .zip(devices)
            .map(|(&(start, end), device)| {
                let shard = &samples[start..end];
                scope.spawn(move || {
                    let replica = model.clone().fork(device);
                    let batch = Batch::from_samples(shard, rows, cols, device);
                    let diff =
                        loss.compared(replica.forward_train(batch.input)) - loss.compared(batch.target);
                    let squared = (diff.clone() * diff * batch.mask).sum();
                    let squared_value = scalar(squared.clone());
                    let share = squared / count.max(f64::MIN_POSITIVE);
                    let grads = GradientsParams::from_grads(share.backward(), &replica);
                    (grads, squared_value, device.clone())
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("a replica's thread panicked"))
            .collect()
    });
    let squared: f64 = results.iter().map(|(_, s, _)| s).sum();
    let loss = (squared / count).sqrt();
    let multi = MultiGradientsParams {
        grads: results.into_iter().map(|(g, _, d)| (g, d)).collect(),
    };
    StepGradients {
        grads: accumulate(model, multi),
        loss,
        factor: if loss > 0.0 { 0.5 / loss } else { 0.0 },
    }
}

/// The first value of a tensor, as `f64` (NaN if it cannot be read).
fn scalar(t: Tensor<1>) -> f64 {
    t.into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .map_or(f64::NAN, |v| f64::from(v[0]))
}

/// `n` items cut into `parts` contiguous shards whose sizes differ by at most one, as
/// `(start, end)` pairs; empty shards are left out.
pub fn shard_bounds(n: usize, parts: usize) -> Vec<(usize, usize)> {
    let parts = parts.max(1);
    let (base, extra) = (n / parts, n % parts);
    let mut bounds = Vec::with_capacity(parts);
    let mut start = 0;
    for i in 0..parts {
        let len = base + usize::from(i < extra);
        if len > 0 {
            bounds.push((start, start + len));
        }
        start += len;
    }
    bounds
}

/// The replicas' gradients summed per parameter by burn ([`MultiGradientsParams::remove`]),
/// each parameter's sum on the device burn assigns it.
fn accumulate(model: &Unet, mut multi: MultiGradientsParams) -> GradientsParams {
    struct Sum<'a> {
        multi: &'a mut MultiGradientsParams,
        out: GradientsParams,
    }
    impl ModuleVisitor for Sum<'_> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            if let Some((grad, _device)) = self.multi.remove::<D>(param.id) {
                self.out.register::<D>(param.id, grad);
            }
        }
    }
    let mut sum = Sum {
        multi: &mut multi,
        out: GradientsParams::new(),
    };
    model.visit(&mut sum);
    sum.out
}

/// Adam on whichever backend trains: this crate's [`FusedAdam`] on a CPU (one pass over the
/// parameters on every core), burn's own `Adam` on a GPU (its fused kernels, no copies to the
/// host). Both keep burn's `AdamState`, so a run resumes on either backend.
pub struct TrainOptimizer {
    optim: ModuleOptimizer,
    fused: Option<FusedAdam>,
}

impl TrainOptimizer {
    /// The optimizer for a model on `device`.
    pub fn new(device: &Device) -> Self {
        if is_cpu_device(device) {
            let fused = FusedAdam::default();
            Self {
                optim: fused.init(),
                fused: Some(fused),
            }
        } else {
            Self {
                optim: AdamConfig::new().with_epsilon(1e-5).init(),
                fused: None,
            }
        }
    }

    /// The optimizer with the state a checkpoint saved (`optimizer.bpk`), which it moves to
    /// each parameter's device at its first step.
    pub fn with_state(mut self, bytes: Bytes) -> Result<Self, String> {
        self.optim = self.optim.from_bytes(bytes).map_err(|e| format!("{e:?}"))?;
        Ok(self)
    }

    /// The state to save in a checkpoint.
    pub fn state_bytes(&self) -> Result<Bytes, String> {
        self.optim.into_bytes().map_err(|e| format!("{e:?}"))
    }

    /// One Adam step at rate `lr` from `step`'s gradients, clipped to the global L2 norm
    /// `grad_clip` (PyTorch's `clip_grad_norm_`) when there is one. Returns the updated model
    /// and the norm of the loss's gradient before clipping.
    pub fn step(&mut self, lr: f64, model: Unet, step: StepGradients, grad_clip: Option<f64>) -> (Unet, f64) {
        let StepGradients {
            mut grads, factor, ..
        } = step;
        let grad_norm = gradient_norm(&model, &grads) * factor;
        let scale = f64::from(clip_factor(grad_norm, grad_clip)) * factor;
        let model = match &self.fused {
            Some(fused) => {
                fused.scale_gradients(scale as f32);
                self.optim.step(lr, model, grads)
            }
            None => {
                if scale != 1.0 {
                    grads = scale_gradients(&model, grads, scale);
                }
                self.optim.step(lr, model, grads)
            }
        };
        (model, grad_norm)
    }
}

/// Every gradient of `grads` multiplied by `factor`, where it lies (one pass on its device).
fn scale_gradients(model: &Unet, grads: GradientsParams, factor: f64) -> GradientsParams {
    struct Scale {
        grads: GradientsParams,
        factor: f64,
    }
    impl ModuleVisitor for Scale {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            if let Some(g) = self.grads.remove::<D>(param.id) {
                self.grads.register::<D>(param.id, g.mul_scalar(self.factor));
            }
        }
    }
    let mut scale = Scale { grads, factor };
    model.visit(&mut scale);
    scale.grads
}

#[cfg(test)]
mod tests {
    use super::shard_bounds;

    #[test]
    fn shards_cover_the_batch_in_order_with_sizes_one_apart() {
        assert_eq!(shard_bounds(32, 1), vec![(0, 32)]);
        assert_eq!(shard_bounds(10, 4), vec![(0, 3), (3, 6), (6, 8), (8, 10)]);
        assert_eq!(shard_bounds(2, 4), vec![(0, 1), (1, 2)]);
        for n in 0..40 {
            for parts in 1..6 {
                let b = shard_bounds(n, parts);
                assert_eq!(b.iter().map(|(s, e)| e - s).sum::<usize>(), n);
                assert!(b.windows(2).all(|w| w[0].1 == w[1].0));
            }
        }
    }
}
