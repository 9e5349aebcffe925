//! An exponential moving average of the weights (Polyak averaging).
//!
//! Adam at a high learning rate moves the U-Net's weights a long way between checkpoints, and
//! the BatchNorm running statistics, an average of the last few batches' activations, follow
//! them with a lag: the validation loss of two checkpoints 100 steps apart can differ by a
//! factor of four. The average of the weights over the last `1 / (1 - decay)` steps is a far
//! steadier model to validate, select and ship. Every float tensor of the model is averaged,
//! the BatchNorm running statistics included (as timm's `ModelEmaV2` does), so the averaged
//! model is a complete eval-mode network.

use gridnav_unet::burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use gridnav_unet::burn::prelude::*;
use gridnav_unet::burn::tensor::TensorData;
use gridnav_unet::{Unet, UnetConfig};
use rayon::prelude::*;

/// Elements per parallel task of the update.
const CHUNK: usize = 1 << 15;

/// The running average of a model's float tensors, in the order burn's module visitor meets
/// them.
#[derive(Clone, Debug)]
pub struct WeightAverage {
    decay: f64,
    updates: u64,
    values: Vec<Vec<f32>>,
    /// The model's architecture (input channels, residual channel).
    architecture: UnetConfig,
}

/// The f32 values of one tensor.
fn tensor_values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .expect("f32 values")
}

/// Collects every float tensor of a module.
struct Collect(Vec<Vec<f32>>);

impl ModuleVisitor for Collect {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.0.push(tensor_values(param.val()));
    }
}

/// Moves every stored value `weight` of the way towards the module's.
struct Blend<'a> {
    values: &'a mut [Vec<f32>],
    next: usize,
    weight: f32,
}

impl ModuleVisitor for Blend<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let data = param.val().into_data().convert::<f32>();
        let src = data.as_slice::<f32>().expect("f32 values");
        let dst = &mut self.values[self.next];
        assert_eq!(dst.len(), src.len(), "the averaged model changed shape");
        let w = self.weight;
        dst.par_chunks_mut(CHUNK)
            .zip(src.par_chunks(CHUNK))
            .for_each(|(d, s)| {
                for (d, s) in d.iter_mut().zip(s) {
                    *d += w * (s - *d);
                }
            });
        self.next += 1;
    }
}

/// Replaces every float tensor of a module by the stored values.
struct Write<'a> {
    values: &'a [Vec<f32>],
    next: usize,
}

impl ModuleMapper for Write<'_> {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let values = &self.values[self.next];
        self.next += 1;
        param.map(|t| {
            let shape = t.shape();
            assert_eq!(
                shape.num_elements(),
                values.len(),
                "the averaged model changed shape"
            );
            Tensor::from_data(TensorData::new(values.clone(), shape), &t.device())
        })
    }
}

impl WeightAverage {
    /// An average that starts at `model`'s weights. `decay` in [0, 1): each update keeps
    /// that fraction of the average (after a warm-up: the first updates use
    /// `min(decay, (1 + n) / (10 + n))` so the start is not weighted for long).
    pub fn new(model: &Unet, decay: f64) -> Self {
        Self::resume(model, decay, 0)
    }

    /// An average whose current value is `average`'s weights, after `updates` updates (a
    /// resumed run).
    pub fn resume(average: &Unet, decay: f64, updates: u64) -> Self {
        let mut collect = Collect(Vec::new());
        average.visit(&mut collect);
        Self {
            decay,
            updates,
            values: collect.0,
            architecture: UnetConfig::new()
                .with_in_channels(average.in_channels())
                .with_residual(average.residual()),
        }
    }

    /// Updates done so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// The decay the next update uses.
    pub fn current_decay(&self) -> f64 {
        let n = self.updates as f64;
        self.decay.min((1.0 + n) / (10.0 + n))
    }

    /// Moves the average towards `model`'s current weights: `a <- d a + (1 - d) w`.
    pub fn update(&mut self, model: &Unet) {
        let weight = (1.0 - self.current_decay()) as f32;
        let mut blend = Blend {
            values: &mut self.values,
            next: 0,
            weight,
        };
        model.visit(&mut blend);
        assert_eq!(blend.next, self.values.len(), "the averaged model changed shape");
        self.updates += 1;
    }

    /// The averaged model on `device`: a fresh network of the model's architecture holding the
    /// average (its own tensors: nothing is shared with the trained model).
    pub fn model(&self, device: &Device) -> Unet {
        let mut write = Write {
            values: &self.values,
            next: 0,
        };
        // Building a network draws its (here discarded) initial weights from the device RNG,
        // which `seeded_init` relies on: never at the same time.
        let fresh = {
            let _guard = crate::init::INIT_LOCK
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            self.architecture.init(device)
        };
        let model = fresh.map(&mut write);
        assert_eq!(write.next, self.values.len(), "the averaged model changed shape");
        model
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::init::seeded_init;
    use gridnav_unet::BackendKind;

    /// Every float tensor of a model, in visiting order.
    fn all_values(model: &Unet) -> Vec<Vec<f32>> {
        let mut c = Collect(Vec::new());
        model.visit(&mut c);
        c.0
    }

    #[test]
    fn average_is_the_warmed_up_exponential_mean_of_the_models() {
        let device = BackendKind::Flex.device().unwrap();
        let a = seeded_init(&device, 1);
        let b = seeded_init(&device, 2);
        let (va, vb) = (all_values(&a), all_values(&b));
        let mut avg = WeightAverage::new(&a, 0.99);
        // First update: decay min(0.99, 1/10) = 0.1, so 0.1 a + 0.9 b.
        avg.update(&b);
        assert_eq!(avg.updates(), 1);
        let got = all_values(&avg.model(&device));
        assert_eq!(got.len(), va.len());
        let mut worst = 0.0f32;
        for ((g, x), y) in got.iter().zip(&va).zip(&vb) {
            assert_eq!(g.len(), x.len());
            for ((g, x), y) in g.iter().zip(x).zip(y) {
                worst = worst.max((g - (0.1 * x + 0.9 * y)).abs());
            }
        }
        assert!(worst < 1e-5, "largest deviation {worst}");
        // The averaged model is its own: updating the average again leaves it alone.
        let before = all_values(&avg.model(&device));
        let snapshot = avg.model(&device);
        avg.update(&a);
        assert_eq!(all_values(&snapshot), before);
    }

    #[test]
    fn decay_warms_up_to_its_setting() {
        let device = BackendKind::Flex.device().unwrap();
        let a = seeded_init(&device, 1);
        let avg = WeightAverage::resume(&a, 0.999, 0);
        assert!((avg.current_decay() - 0.1).abs() < 1e-12);
        let late = WeightAverage::resume(&a, 0.999, 1_000_000);
        assert_eq!(late.current_decay(), 0.999);
    }
}
