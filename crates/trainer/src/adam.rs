//! Adam in one fused pass per parameter, split across threads.
//!
//! burn's `Adam` builds its update from about a dozen element-wise tensor operations (each a
//! pass over the parameter, and on burn-flex each on one thread); over the U-Net's 24.4
//! million parameters that is about 0.3 s per training step whatever the batch size. This
//! optimizer computes the same update (same hyper-parameters, same bias correction, same
//! epsilon placement) in one pass that reads the gradient and the two moments and writes the
//! parameter and the moments in place, on every core. Its state is burn's [`AdamState`], so
//! optimizer records saved by either optimizer load into the other.

use gridnav_unet::burn::module::{ModuleVisitor, Param};
use gridnav_unet::burn::optim::{
    AdamState, AdaptiveMomentumState, GradientsParams, LearningRate, ModuleOptimizer, Optimizer,
};
use gridnav_unet::burn::prelude::*;
use gridnav_unet::burn::tensor::TensorData;
use rayon::prelude::*;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};

/// Elements per parallel task: large enough to amortise scheduling, small enough to balance.
const CHUNK: usize = 1 << 15;

/// Adam's hyper-parameters (burn's `AdamConfig` defaults: beta_1 0.9, beta_2 0.999,
/// epsilon 1e-5, no weight decay), and the factor every gradient is multiplied by before the
/// update (global-norm clipping; see [`FusedAdam::scale_gradients`]).
#[derive(Clone, Debug)]
pub struct FusedAdam {
    /// Decay of the first moment.
    pub beta_1: f32,
    /// Decay of the second moment.
    pub beta_2: f32,
    /// Added to the square root of the second moment (scaled by its bias correction, as in
    /// burn).
    pub epsilon: f32,
    /// `f32` bits of the gradient factor of the next step, shared with the module optimizer
    /// that owns a clone of this value.
    grad_scale: Arc<AtomicU32>,
}

impl Default for FusedAdam {
    fn default() -> Self {
        Self {
            beta_1: 0.9,
            beta_2: 0.999,
            epsilon: 1e-5,
            grad_scale: Arc::new(AtomicU32::new(1.0f32.to_bits())),
        }
    }
}

impl FusedAdam {
    /// The module optimizer (what `step(lr, model, grads)` is called on). This value keeps a
    /// handle on its gradient factor.
    pub fn init(&self) -> ModuleOptimizer {
        ModuleOptimizer::from(self.clone())
    }

    /// Multiplies every gradient of the next steps by `factor` inside the fused update (no
    /// extra pass; a factor of 1 leaves the update bit for bit as without it).
    pub fn scale_gradients(&self, factor: f32) {
        self.grad_scale.store(factor.to_bits(), Ordering::Relaxed);
    }
}

/// The factor that brings a gradient of global L2 norm `norm` down to `max_norm` (1 when it
/// is already within it, or when no clipping is asked for): PyTorch's `clip_grad_norm_`.
pub fn clip_factor(norm: f64, max_norm: Option<f64>) -> f32 {
    match max_norm {
        Some(max) if norm > max => (max / norm) as f32,
        _ => 1.0,
    }
}

/// The global L2 norm of every float parameter's gradient in `grads`, taken together. On a
/// CPU the squares are summed per chunk in parallel and the chunks in order, so the result
/// does not depend on the thread pool; on a GPU each gradient is reduced where it lies.
pub fn gradient_norm<M: Module>(model: &M, grads: &GradientsParams) -> f64 {
    struct SquaredNorm<'a> {
        grads: &'a GradientsParams,
        sum: f64,
    }
    impl ModuleVisitor for SquaredNorm<'_> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            let Some(grad) = self.grads.get::<D>(param.id) else {
                return;
            };
            if !gridnav_unet::is_cpu_device(&grad.device()) {
                // On a GPU: one reduction on the device, one number back.
                let squares = (grad.clone() * grad).sum().into_data().convert::<f32>();
                self.sum += squares.try_to_vec::<f32>().map_or(f64::NAN, |v| f64::from(v[0]));
                return;
            }
            let data = values(grad);
            let Ok(g) = data.as_slice::<f32>() else {
                return;
            };
            let chunks: Vec<f64> = g
                .par_chunks(CHUNK)
                .map(|c| c.iter().map(|&x| f64::from(x) * f64::from(x)).sum())
                .collect();
            self.sum += chunks.iter().sum::<f64>();
        }
    }
    let mut visitor = SquaredNorm { grads, sum: 0.0 };
    model.visit(&mut visitor);
    visitor.sum.sqrt()
}

/// The f32 values of a tensor, moved out without a copy where the tensor is not shared.
fn values<const D: usize>(t: Tensor<D>) -> TensorData {
    t.into_data().convert::<f32>()
}

impl Optimizer for FusedAdam {
    type State<const D: usize> = AdamState<D>;

    fn step<const D: usize>(
        &self,
        lr: LearningRate,
        tensor: Tensor<D>,
        grad: Tensor<D>,
        state: Option<Self::State<D>>,
    ) -> (Tensor<D>, Option<Self::State<D>>) {
        let device = tensor.device();
        let shape = tensor.shape();
        let mut param = values(tensor);
        let grad = values(grad);
        let (time, mut m, mut v) = match state {
            Some(s) => (
                s.momentum.time + 1,
                values(s.momentum.moment_1),
                values(s.momentum.moment_2),
            ),
            None => {
                let zeros = TensorData::new(vec![0.0f32; shape.num_elements()], shape.clone());
                (1, zeros.clone(), zeros)
            }
        };
        let (b1, b2) = (self.beta_1, self.beta_2);
        let t = time as i32;
        let correction_2 = (1.0 - b2.powi(t)).sqrt();
        // burn's form: lr * m * sqrt(1 - b2^t) / (1 - b1^t) / (sqrt(v) + eps sqrt(1 - b2^t)).
        let step_size = lr as f32 * correction_2 / (1.0 - b1.powi(t));
        let eps = self.epsilon * correction_2;
        let scale = f32::from_bits(self.grad_scale.load(Ordering::Relaxed));
        {
            let p = param.as_mut_slice::<f32>().expect("f32 parameter");
            let g = grad.as_slice::<f32>().expect("f32 gradient");
            let m = m.as_mut_slice::<f32>().expect("f32 first moment");
            let v = v.as_mut_slice::<f32>().expect("f32 second moment");
            p.par_chunks_mut(CHUNK)
                .zip(m.par_chunks_mut(CHUNK))
                .zip(v.par_chunks_mut(CHUNK))
                .zip(g.par_chunks(CHUNK))
                .for_each(|(((p, m), v), g)| {
                    for i in 0..p.len() {
                        let gi = g[i] * scale;
                        m[i] = b1 * m[i] + (1.0 - b1) * gi;
                        v[i] = b2 * v[i] + (1.0 - b2) * gi * gi;
                        p[i] -= step_size * m[i] / (v[i].sqrt() + eps);
                    }
                });
        }
        let tensor = Tensor::from_data(param, &device);
        let state = AdamState::new(AdaptiveMomentumState::new(
            time,
            Tensor::from_data(m, &device),
            Tensor::from_data(v, &device),
        ));
        (tensor, Some(state))
    }

    fn to_device<const D: usize>(mut state: Self::State<D>, device: &Device) -> Self::State<D> {
        state.momentum = state.momentum.to_device(device);
        state
    }
}

#[cfg(test)]
mod tests {
    use super::clip_factor;

    #[test]
    fn the_clip_factor_brings_the_norm_down_to_the_bound() {
        assert_eq!(clip_factor(10.0, None), 1.0);
        assert_eq!(clip_factor(0.5, Some(1.0)), 1.0);
        assert_eq!(clip_factor(1.0, Some(1.0)), 1.0);
        assert!((clip_factor(4.0, Some(1.0)) - 0.25).abs() < 1e-7);
        assert!((4.0 * clip_factor(4.0, Some(2.0)) as f64 - 2.0).abs() < 1e-6);
    }
}
