//! This crate's own convolution for burn-flex, training and inference. The 3x3 stride-1
//! layers (most of the U-Net's arithmetic) run Winograd: F(4x4, 3x3) (`winograd4.rs`, 4x
//! fewer multiplications) from 4 x 4 images on, forward, input gradient and weight gradient,
//! and F(2x2, 3x3) (`winograd.rs`, 2.25x fewer) on smaller images, with the transformed
//! filters of an inference model kept between calls ([`FilterCache`]). The others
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
    /// The training forward pass: its filters transformed on every call, nothing fused into
    /// its output. For measuring what [`InferencePath::Fast`] gains, back to back in one
    /// process.
    Training,
}

/// Which Winograd tile the 3 x 3 stride-1 convolutions use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum WinogradTiles {
    /// F(4x4, 3x3) where it applies (training: forward, input and weight gradient where
    /// it trains), F(2x2, 3x3) elsewhere: the default.
    #[default]
    Large,
    /// F(2x2, 3x3) wherever Winograd runs, in training and inference: the convolutions
    /// training ran before F(4x4, 3x3) did. For measuring what [`WinogradTiles::Large`]
    /// gains, back to back in one process.
    Small,
}

/// Whether the convolutions run [`WinogradTiles::Small`].
static SMALL_TILES: AtomicBool = AtomicBool::new(false);

/// Sets the Winograd tile of every later convolution in this process.
pub fn set_winograd_tiles(tiles: WinogradTiles) {
    SMALL_TILES.store(tiles == WinogradTiles::Small, Ordering::Relaxed);
}

/// Whether F(4x4, 3x3) may run ([`set_winograd_tiles`]).
fn large_tiles() -> bool {
    !SMALL_TILES.load(Ordering::Relaxed)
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
