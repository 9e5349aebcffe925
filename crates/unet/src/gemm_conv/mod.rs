//! This crate's own convolution for burn-flex, training and inference. The 3x3 stride-1
//! layers (most of the U-Net's arithmetic) run Winograd's F(2x2, 3x3) (`winograd.rs`):
//! forward, input gradient and weight gradient, 2.25x fewer multiplications; inference runs
//! F(4x4, 3x3) (`winograd4.rs`, 4x fewer) on those from 4 x 4 images on, with the
//! transformed filters of an inference model kept between calls ([`FilterCache`]). The others
//! (the 7x7 stem, the stride-2 and 1x1 layers, layers with too few tiles) run im2col and one
//! well-shaped GEMM per chunk of samples (`im2col.rs`; `dispatch.rs` picks the path). The backward pass is written by hand
//! (`extension.rs`, a burn backend extension for `Flex` and `Autodiff<Flex>`).
//!
//! burn-flex 0.22's own convolution runs one small GEMM per sample and output tile, converts
//! every input to NHWC and transposes every weight on one thread per call, and
//! differentiates through a transposed convolution; on the U-Net's shapes this module
//! trains about twice as fast and infers about 2.1x as fast (BENCHMARKS.md, "What each
//! change did").

mod dispatch;
mod epilogue;
mod extension;
mod filter_cache;
mod geometry;
mod im2col;
mod matmul;
mod scratch;
#[cfg(test)]
mod test_support;
mod winograd;
mod winograd4;

use burn::backend::Dispatch;
use burn::prelude::*;
use burn::tensor::DType;
use std::sync::atomic::{AtomicBool, Ordering};

pub use extension::GemmConvBackend;
pub use filter_cache::FilterCache;
pub use geometry::ConvGeometry;

/// Which convolutions a forward pass without gradients (inference) runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum InferencePath {
    /// F(4x4, 3x3) where it applies, the transformed filters of a folded model cached: the
    /// default.
    #[default]
    Fast,
    /// The training forward pass: F(2x2, 3x3) with its filters transformed on every call. For
    /// measuring what [`InferencePath::Fast`] gains, back to back in one process.
    Training,
}

/// Whether inference runs [`InferencePath::Training`].
static TRAINING_PATH: AtomicBool = AtomicBool::new(false);

/// Sets the inference path of every later forward pass in this process.
pub fn set_inference_path(path: InferencePath) {
    TRAINING_PATH.store(path == InferencePath::Training, Ordering::Relaxed);
}

/// The inference path in force ([`set_inference_path`]).
pub fn inference_path() -> InferencePath {
    if TRAINING_PATH.load(Ordering::Relaxed) {
        InferencePath::Training
    } else {
        InferencePath::Fast
    }
}

/// The widest instruction set the convolution GEMMs (the `gemm` crate, built with its
/// `x86-v4` kernels) dispatch to on this machine, decided at run time: `"AVX-512"` where the
/// CPU has AVX-512F, `"AVX2+FMA"` where it has FMA, else `"scalar"`; on other architectures
/// the architecture's name.
pub fn simd_level() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            "AVX-512"
        } else if std::arch::is_x86_feature_detected!("fma") {
            "AVX2+FMA"
        } else {
            "scalar"
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        std::env::consts::ARCH
    }
}

/// Whether [`conv2d`] computes this convolution: an `f32` input on a flex device (with or
/// without autodiff) and shapes [`ConvGeometry::from_shapes`] accepts.
pub fn supports(x: &Tensor<4>, weight: &Tensor<4>, stride: usize, padding: usize) -> bool {
    crate::is_flex_device(&x.device())
        && x.dtype() == DType::F32
        && weight.dtype() == DType::F32
        && ConvGeometry::from_shapes(&x.dims(), &weight.dims(), stride, padding).is_some()
}

/// `conv(x, weight) + bias` with the same stride and zero padding on both axes, differentiable
/// on an autodiff device. Shapes: `x` `[B, C_in, H, W]`, `weight` `[C_out, C_in, k, k]`,
/// `bias` `[C_out]`; the result `[B, C_out, H', W']`. Call only where [`supports`] holds.
pub fn conv2d(
    x: Tensor<4>,
    weight: Tensor<4>,
    bias: Option<Tensor<1>>,
    stride: usize,
    padding: usize,
) -> Tensor<4> {
    let bias = bias.unwrap_or_else(|| Tensor::zeros([weight.dims()[0]], &x.device()));
    Tensor::from_dispatch(<Dispatch as GemmConvBackend>::gemm_conv2d(
        x.into_dispatch(),
        weight.into_dispatch(),
        bias.into_dispatch(),
        stride,
        padding,
    ))
}

/// `relu(conv(x, weight) + bias + residual)`, `residual` (if any) of the result's shape
/// `[B, C_out, H', W']`: on a plain flex device the addition and the ReLU are fused into the
/// convolution's output pass; on an autodiff device they are burn's own, differentiable.
/// Shapes as [`conv2d`]; call only where [`supports`] holds.
pub fn conv2d_relu(
    x: Tensor<4>,
    weight: Tensor<4>,
    bias: Option<Tensor<1>>,
    residual: Option<Tensor<4>>,
    stride: usize,
    padding: usize,
) -> Tensor<4> {
    let bias = bias.unwrap_or_else(|| Tensor::zeros([weight.dims()[0]], &x.device()));
    let (x, weight, bias) = (x.into_dispatch(), weight.into_dispatch(), bias.into_dispatch());
    Tensor::from_dispatch(match residual {
        Some(r) => <Dispatch as GemmConvBackend>::gemm_conv2d_add_relu(
            x,
            weight,
            bias,
            r.into_dispatch(),
            stride,
            padding,
        ),
        None => <Dispatch as GemmConvBackend>::gemm_conv2d_relu(x, weight, bias, stride, padding),
    })
}
