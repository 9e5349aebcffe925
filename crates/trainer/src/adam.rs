//! Adam in one fused pass per parameter, split across threads.
//!
//! burn's `Adam` builds its update from about a dozen element-wise tensor operations (each a
//! pass over the parameter, and on burn-flex each on one thread); over the U-Net's 24.4
//! million parameters that is about 0.3 s per training step whatever the batch size. This
//! optimizer computes the same update (same hyper-parameters, same bias correction, same
//! epsilon placement) in one pass that reads the gradient and the two moments and writes the
//! parameter and the moments in place, on every core. Its state is burn's [`AdamState`], so
//! optimizer records saved by either optimizer load into the other.

use gridnav_unet::burn::optim::{AdamState, AdaptiveMomentumState, LearningRate, ModuleOptimizer, Optimizer};
use gridnav_unet::burn::prelude::*;
use gridnav_unet::burn::tensor::TensorData;
use rayon::prelude::*;

/// Elements per parallel task: large enough to amortise scheduling, small enough to balance.
const CHUNK: usize = 1 << 15;

/// Adam's hyper-parameters (burn's `AdamConfig` defaults: beta_1 0.9, beta_2 0.999,
/// epsilon 1e-5, no weight decay).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FusedAdam {
    /// Decay of the first moment.
    pub beta_1: f32,
    /// Decay of the second moment.
    pub beta_2: f32,
    /// Added to the square root of the second moment (scaled by its bias correction, as in
    /// burn).
    pub epsilon: f32,
}

impl Default for FusedAdam {
    fn default() -> Self {
        Self {
            beta_1: 0.9,
            beta_2: 0.999,
            epsilon: 1e-5,
        }
    }
}

impl FusedAdam {
    /// The module optimizer (what `step(lr, model, grads)` is called on).
    pub fn init(self) -> ModuleOptimizer {
        ModuleOptimizer::from(self)
    }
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
                        let gi = g[i];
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
