//! The U-Net's pooling and upsampling at inference on burn-flex: the stem's 3 x 3 stride-2
//! max-pool, and each decoder block's nearest x2 upsampling with the skip connection's
//! concatenation after it, one pass over the values each ([`kernel`]) where burn-flex makes
//! two (upsampling, then concatenation) or a slower generic pooling. Anywhere else (an autodiff
//! device, other backends or dtypes) they are burn's own operations, which compute the same.

mod extension;
pub mod kernel;

use burn::backend::Dispatch;
use burn::nn::pool::MaxPool2d;
use burn::prelude::*;
use burn::tensor::DType;
use burn::tensor::module::interpolate;
use burn::tensor::ops::{InterpolateMode, InterpolateOptions};

pub use extension::ResampleBackend;

/// Whether the kernels run for `x`: `f32` on a plain (no autodiff) flex device.
fn applies(x: &Tensor<4>) -> bool {
    let device = x.device();
    !device.is_autodiff() && x.dtype() == DType::F32 && crate::is_flex_device(&device)
}

/// `pool.forward(x)` for ResNet's stem pooling (3 x 3, stride 2, padding 1, no dilation):
/// `[B, C, H, W]` to `[B, C, (H - 1) / 2 + 1, (W - 1) / 2 + 1]`. Any other pooling is the
/// layer's own.
pub fn max_pool(pool: &MaxPool2d, x: Tensor<4>) -> Tensor<4> {
    let stem = pool.kernel_size == [3, 3]
        && pool.stride == [2, 2]
        && pool.dilation == [1, 1]
        && !pool.ceil_mode
        && matches!(pool.padding, nn::PaddingConfig2d::Explicit(1, 1, 1, 1));
    if stem && applies(&x) {
        Tensor::from_dispatch(<Dispatch as ResampleBackend>::max_pool_3x3_s2(x.into_dispatch()))
    } else {
        pool.forward(x)
    }
}

/// A decoder block's input: `x` `[B, C_x, h, w]` upsampled to `[B, C_x, 2h, 2w]` by nearest
/// neighbour, then the channels of `skip` (`[B, C_s, 2h, 2w]`) after its own, if there is a
/// skip: `[B, C_x + C_s, 2h, 2w]`.
pub fn upsample_cat(x: Tensor<4>, skip: Option<Tensor<4>>) -> Tensor<4> {
    if applies(&x) && skip.as_ref().is_none_or(|s| s.dtype() == DType::F32) {
        return Tensor::from_dispatch(match skip {
            Some(s) => <Dispatch as ResampleBackend>::upsample2x_cat(x.into_dispatch(), s.into_dispatch()),
            None => <Dispatch as ResampleBackend>::upsample2x(x.into_dispatch()),
        });
    }
    let [_, _, h, w] = x.dims();
    let x = interpolate(
        x,
        InterpolateOptions::new(InterpolateMode::Nearest).with_output_size([2 * h, 2 * w]),
    );
    match skip {
        Some(s) => Tensor::cat(vec![x, s], 1),
        None => x,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::PaddingConfig2d;
    use burn::nn::pool::MaxPool2dConfig;
    use burn::tensor::TensorData;

    fn tensor(shape: [usize; 4], seed: usize, device: &Device) -> Tensor<4> {
        let n = shape.iter().product();
        let v: Vec<f32> = (0..n)
            .map(|i| ((i * 40503 + seed) % 997) as f32 / 97.0 - 5.0)
            .collect();
        Tensor::from_data(TensorData::new(v, shape), device)
    }

    fn assert_same(a: Tensor<4>, b: Tensor<4>) {
        assert_eq!(a.dims(), b.dims());
        assert_eq!(
            a.into_data().try_to_vec::<f32>().unwrap(),
            b.into_data().try_to_vec::<f32>().unwrap()
        );
    }

    /// The kernels give exactly what burn's own pooling, interpolation and concatenation do
    /// (the autodiff device runs those), on the shapes of the U-Net and odd ones.
    #[test]
    fn the_kernels_equal_burns_operations() {
        let device = Device::flex();
        let pool = MaxPool2dConfig::new([3, 3])
            .with_strides([2, 2])
            .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
            .init();
        for shape in [[2, 4, 32, 32], [1, 3, 7, 5], [3, 2, 1, 1]] {
            let x = tensor(shape, 1, &device);
            assert!(applies(&x));
            assert_same(max_pool(&pool, x.clone()), pool.forward(x));
        }
        for ([b, c, h, w], skip) in [([2, 8, 4, 4], 3), ([1, 5, 3, 2], 0), ([2, 2, 1, 1], 4)] {
            let x = tensor([b, c, h, w], 2, &device);
            let s = (skip > 0).then(|| tensor([b, skip, 2 * h, 2 * w], 3, &device));
            let up = interpolate(
                x.clone(),
                InterpolateOptions::new(InterpolateMode::Nearest).with_output_size([2 * h, 2 * w]),
            );
            let want = match &s {
                Some(s) => Tensor::cat(vec![up, s.clone()], 1),
                None => up,
            };
            assert_same(upsample_cat(x, s), want);
        }
    }
}
