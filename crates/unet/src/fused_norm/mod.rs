//! Train-mode BatchNorm, fused with the ReLU that follows it, on burn-flex: two passes
//! forward and two backward on every core ([`kernel`]), where burn's generic
//! `batch_norm_train` makes about a dozen single-threaded passes. The layer's semantics are
//! PyTorch's `BatchNorm2d`: batch statistics (biased variance) to normalise, and the running
//! mean and variance moved `momentum` of the way towards the batch mean and the *unbiased*
//! batch variance (`n / (n - 1)` times the biased one, `n = B H W`), which burn's
//! `BatchNorm::forward` would leave biased. Anywhere else (eval mode, other backends, other
//! dtypes) the layer is burn's own, its running variance corrected the same way.

mod extension;
pub mod kernel;

use burn::backend::Dispatch;
use burn::nn::BatchNorm;
use burn::prelude::*;
use burn::tensor::DType;
use burn::tensor::activation::relu as relu_op;

pub use extension::{FusedNormBackend, NormStatsBackend};

/// Whether [`norm_relu`] runs the fused kernels for this input: a training forward of a
/// trainable layer (autodiff device, training flag on, as burn's own test) of an `f32`
/// `[B, C, H, W]` tensor on burn-flex.
fn fused_applies(norm: &BatchNorm, x: &Tensor<4>) -> bool {
    let device = x.device();
    device.is_autodiff()
        && norm.training.is_enabled()
        && x.dtype() == DType::F32
        && crate::is_flex_device(&device)
}

/// `relu(norm(x))` where `relu`, else `norm(x)`: the BatchNorm layer as burn computes it
/// (running statistics updated in training), fused with the ReLU after it where
/// `fused_applies`. Shapes: `[B, C, H, W]` in and out.
pub fn norm_relu(norm: &BatchNorm, x: Tensor<4>, relu: bool) -> Tensor<4> {
    if !fused_applies(norm, &x) {
        let [b, _, h, w] = x.dims();
        let updates = x.device().is_autodiff() && norm.training.is_enabled();
        let before = updates.then(|| norm.running_var.value_sync());
        let y = norm.forward(x);
        if let Some(before) = before {
            let after = norm.running_var.value_sync();
            let corrected = unbiased_running_var(before, after, norm.momentum, b * h * w);
            norm.running_var.update(corrected);
        }
        return if relu { relu_op(y) } else { y };
    }
    let device = x.device();
    let x_dims = x.dims();
    let plain = x.clone().inner();
    let stats: Tensor<2> = Tensor::from_dispatch(<Dispatch as NormStatsBackend>::batch_norm_stats(
        plain.into_dispatch(),
    ));
    let channels = stats.dims()[1];
    let y = Tensor::<4>::from_dispatch(<Dispatch as FusedNormBackend>::fused_batch_norm(
        x.into_dispatch(),
        norm.gamma.val().into_dispatch(),
        norm.beta.val().into_dispatch(),
        Tensor::<2>::from_inner(stats.clone()).into_dispatch(),
        norm.epsilon,
        relu,
    ));
    // As PyTorch's BatchNorm: running <- (1 - momentum) running + momentum batch, with the
    // batch's unbiased variance.
    let [b, _, h, w] = x_dims;
    let mean = stats.clone().slice([0..1, 0..channels]).reshape([channels]);
    let var = stats
        .slice([1..2, 0..channels])
        .reshape([channels])
        .mul_scalar(bessel(b * h * w));
    let momentum = norm.momentum;
    let running_mean = norm.running_mean.value_sync().inner().to_device(&mean.device());
    let running_var = norm.running_var.value_sync().inner().to_device(&var.device());
    let running_mean = running_mean
        .mul_scalar(1.0 - momentum)
        .add(mean.mul_scalar(momentum));
    let running_var = running_var
        .mul_scalar(1.0 - momentum)
        .add(var.mul_scalar(momentum));
    norm.running_mean
        .update(Tensor::from_inner(running_mean).to_device(&device));
    norm.running_var
        .update(Tensor::from_inner(running_var).to_device(&device));
    y
}

/// Bessel's correction `n / (n - 1)` of a variance over `n` values (1 for `n <= 1`, where
/// there is no unbiased estimate).
fn bessel(n: usize) -> f64 {
    if n > 1 { n as f64 / (n as f64 - 1.0) } else { 1.0 }
}

/// The running variance PyTorch keeps, from the one burn's BatchNorm kept: burn moved
/// `before` to `after = (1 - m) before + m v` with the biased batch variance `v` over `n`
/// values; PyTorch moves it by `m v n / (n - 1)`, that is `after + (after - (1 - m) before) /
/// (n - 1)`. Shapes `[C]`.
fn unbiased_running_var(before: Tensor<1>, after: Tensor<1>, momentum: f64, n: usize) -> Tensor<1> {
    if n <= 1 {
        return after;
    }
    let step = after.clone() - before.mul_scalar(1.0 - momentum);
    after + step.div_scalar(n as f64 - 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::BatchNormConfig;
    use burn::tensor::TensorData;

    /// The correction of burn's running variance is PyTorch's update, value by value.
    #[test]
    fn burns_running_variance_becomes_pytorchs() {
        let device = Device::flex();
        let t = |v: [f32; 2]| Tensor::<1>::from_floats(v, &device);
        let (before, batch_var, m, n) = ([1.0f32, 0.5], [0.3f32, 2.0], 0.1f64, 128usize);
        let burns: [f32; 2] = std::array::from_fn(|c| (1.0 - m as f32) * before[c] + m as f32 * batch_var[c]);
        let want: [f32; 2] = std::array::from_fn(|c| {
            (1.0 - m as f32) * before[c] + m as f32 * batch_var[c] * n as f32 / (n as f32 - 1.0)
        });
        let got = unbiased_running_var(t(before), t(burns), m, n)
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        for c in 0..2 {
            assert!((got[c] - want[c]).abs() < 1e-6, "{got:?} against {want:?}");
        }
        let one = unbiased_running_var(t(before), t(burns), m, 1)
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        assert_eq!(one, burns.to_vec(), "no correction over one value");
    }

    /// The fused layer computes what burn's BatchNorm (+ ReLU) computes: output, the
    /// gradients of input, gamma and beta, and the running mean after the step; its running
    /// variance is PyTorch's (the unbiased batch variance).
    #[test]
    fn the_fused_layer_equals_burns_batch_norm_and_relu() {
        let device = Device::flex().autodiff();
        let layer = || {
            let mut norm = BatchNormConfig::new(5).init(&device);
            let g: Vec<f32> = (0..5).map(|c| 0.7 + 0.2 * c as f32).collect();
            let b: Vec<f32> = (0..5).map(|c| 0.1 * c as f32 - 0.2).collect();
            norm.gamma =
                burn::module::Param::from_tensor(Tensor::from_data(TensorData::new(g, [5]), &device));
            norm.beta = burn::module::Param::from_tensor(Tensor::from_data(TensorData::new(b, [5]), &device));
            norm
        };
        let n = 3 * 5 * 6 * 7;
        let x: Vec<f32> = (0..n).map(|i| ((i * 7919) % 97) as f32 / 30.0 - 1.5).collect();
        let w: Vec<f32> = (0..n).map(|i| ((i * 31) % 17) as f32 / 8.0 - 1.0).collect();
        let input =
            || Tensor::<4>::from_data(TensorData::new(x.clone(), [3, 5, 6, 7]), &device).require_grad();
        let weights = Tensor::<4>::from_data(TensorData::new(w, [3, 5, 6, 7]), &device);
        for relu in [false, true] {
            let (ours_norm, burn_norm) = (layer(), layer());
            let (x1, x2) = (input(), input());
            let ours = norm_relu(&ours_norm, x1.clone(), relu);
            let burns = burn_norm.forward(x2.clone());
            let burns = if relu { relu_op(burns) } else { burns };
            let g_ours = (ours.clone() * weights.clone()).sum().backward();
            let g_burn = (burns.clone() * weights.clone()).sum().backward();
            let max = |a: Tensor<4>, b: Tensor<4>| (a - b).abs().max().into_scalar::<f32>();
            let max1 = |a: Tensor<1>, b: Tensor<1>| (a - b).abs().max().into_scalar::<f32>();
            assert!(max(ours, burns) <= 1e-5, "relu {relu}: output");
            assert!(
                max(x1.grad(&g_ours).unwrap(), x2.grad(&g_burn).unwrap()) <= 1e-4,
                "input gradient"
            );
            let grad = |norm: &BatchNorm, g, beta: bool| {
                if beta {
                    norm.beta.val().grad(g).unwrap()
                } else {
                    norm.gamma.val().grad(g).unwrap()
                }
            };
            assert!(
                max1(grad(&ours_norm, &g_ours, false), grad(&burn_norm, &g_burn, false)) <= 1e-4,
                "gamma gradient"
            );
            assert!(
                max1(grad(&ours_norm, &g_ours, true), grad(&burn_norm, &g_burn, true)) <= 1e-4,
                "beta gradient"
            );
            let (ours_norm, burn_norm) = (ours_norm.valid(), burn_norm.valid());
            let mean = ours_norm.running_mean.value();
            assert!(
                mean.clone().abs().max().into_scalar::<f32>() > 0.0,
                "the running mean moved"
            );
            assert!(max1(mean, burn_norm.running_mean.value()) <= 1e-6, "running mean");
            // PyTorch's running variance: burn's (from 1, the initial value) with the batch
            // variance unbiased, n = 3 x 6 x 7 values per channel.
            let n = 3.0 * 6.0 * 7.0;
            let burns = burn_norm.running_var.value();
            let pytorch = burns.clone() + (burns.clone() - (1.0 - burn_norm.momentum)) / (n - 1.0);
            let ours = ours_norm.running_var.value();
            assert!(max1(ours.clone(), pytorch) <= 1e-6, "running variance");
            assert!(max1(ours, burns) > 1e-4, "the correction is there");
        }
    }
}
