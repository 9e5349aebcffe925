//! Building blocks shared by the encoder and the decoder.

use burn::module::Param;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, Initializer, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::ops::PadMode;

/// One member of a PyTorch `nn.Sequential` that holds parameters. smp keeps some layers in
/// sequentials (`downsample.0` is a convolution, `downsample.1` its BatchNorm); a `Vec` of
/// these reproduces those keys exactly when saved with enum variants skipped, which is how
/// [`crate::weights`] reads and writes smp files.
#[derive(Module, Debug)]
pub enum SeqLayer {
    /// A convolution.
    Conv(Conv2d),
    /// A BatchNorm.
    Norm(BatchNorm),
}

impl SeqLayer {
    /// Applies the layer. Shapes: `[B, C_in, H, W]` to `[B, C_out, H', W']`.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        match self {
            SeqLayer::Conv(c) => conv_forward(c, x),
            SeqLayer::Norm(n) => n.forward(x),
        }
    }
}

/// Below this batch size, inference convolutions run as [`conv_inference`]; from it on,
/// burn-flex's own kernel is as fast or faster. Measured with `cargo xtask bench unet
/// --infer-batches 1,2,4,8,16,32` (ms per sample, this GEMM path / flex's): 33-45 / 116-125
/// at batch 1, 38-40 / 66-69 at 2, 27-29 / 45-48 at 4, 27-28 / 33-35 at 8, 29-30 / 29-30
/// at 16, 30 / 26-27 at 32.
pub const GEMM_CONV_MAX_BATCH: usize = 16;

/// A convolution, as the layer computes it when training and, on a device without autodiff
/// and for batches under [`GEMM_CONV_MAX_BATCH`], as [`conv_inference`].
pub fn conv_forward(conv: &Conv2d, x: Tensor<4>) -> Tensor<4> {
    if x.device().is_autodiff() || x.dims()[0] >= GEMM_CONV_MAX_BATCH {
        conv.forward(x)
    } else {
        conv_inference(conv, x)
    }
}

/// An eval-mode convolution as one im2col copy and one batched GEMM:
/// `Y_b = W [C_out, C_in k k] x cols_b [C_in k k, H' W']` (+ bias). The weight needs no
/// re-layout (its `[C_out, C_in, k, k]` storage already is the GEMM's left operand), where
/// burn-flex's own convolution transposes every weight and converts every input to NHWC on
/// one thread at each call. Shapes: `[B, C_in, H, W]` to `[B, C_out, H', W']`. Falls back to
/// the layer's own forward for dilation, groups or asymmetric padding (unused here).
pub fn conv_inference(conv: &Conv2d, x: Tensor<4>) -> Tensor<4> {
    let [channels_out, channels_in, kh, kw] = conv.weight.dims();
    let [sh, sw] = conv.stride;
    let pad = match conv.padding {
        PaddingConfig2d::Explicit(t, l, b, r) if t == l && l == b && b == r => t,
        PaddingConfig2d::Valid => 0,
        _ => return conv.forward(x),
    };
    if conv.dilation != [1, 1] || conv.groups != 1 {
        return conv.forward(x);
    }
    let [batch, _, _, _] = x.dims();
    let x = if pad > 0 {
        x.pad((pad, pad, pad, pad), PadMode::Constant(0.0))
    } else {
        x
    };
    // [B, C, H', W', kh, kw] as a strided view, then the one copy: [B, C kh kw, H' W'].
    let windows: Tensor<6> = x.unfold::<5, _>(2, kh, sh).unfold(3, kw, sw);
    let [_, _, ho, wo, _, _] = windows.dims();
    let cols = windows
        .permute([0, 1, 4, 5, 2, 3])
        .reshape([batch, channels_in * kh * kw, ho * wo]);
    let weight = conv
        .weight
        .val()
        .reshape([1, channels_out, channels_in * kh * kw]);
    let mut y = weight.matmul(cols);
    if let Some(bias) = &conv.bias {
        y = y + bias.val().reshape([1, channels_out, 1]);
    }
    y.reshape([batch, channels_out, ho, wo])
}

/// Applies every layer of a sequential in order.
pub fn forward_seq(layers: &[SeqLayer], x: Tensor<4>) -> Tensor<4> {
    layers.iter().fold(x, |x, l| l.forward(x))
}

/// Applies a BatchNorm, or nothing where it has been folded into the convolution before it.
pub fn forward_norm(norm: &Option<BatchNorm>, x: Tensor<4>) -> Tensor<4> {
    match norm {
        Some(n) => n.forward(x),
        None => x,
    }
}

/// An eval-mode BatchNorm after a convolution, folded into it: with
/// `s = gamma / sqrt(running_var + epsilon)` per output channel, `W' = s W` and
/// `b' = s (b - running_mean) + beta`, so that `conv'(x) = BN(conv(x))` with one pass fewer
/// over the activations. Only for inference: the result has no batch statistics to train.
pub fn fold_batch_norm(conv: &Conv2d, norm: &BatchNorm) -> Conv2d {
    let [channels_out, _, _, _] = conv.weight.dims();
    let scale = norm.gamma.val() / (norm.running_var.value() + norm.epsilon).sqrt();
    let weight = conv.weight.val() * scale.clone().reshape([channels_out, 1, 1, 1]);
    let bias = match &conv.bias {
        Some(b) => b.val(),
        None => Tensor::zeros([channels_out], &weight.device()),
    };
    let bias = (bias - norm.running_mean.value()) * scale + norm.beta.val();
    Conv2d {
        weight: Param::from_tensor(weight),
        bias: Some(Param::from_tensor(bias)),
        ..conv.clone()
    }
}

/// A convolution with the BatchNorm after it folded in, where there is one.
pub fn fold_optional(conv: Conv2d, norm: Option<BatchNorm>) -> Conv2d {
    match norm {
        Some(n) => fold_batch_norm(&conv, &n),
        None => conv,
    }
}

/// Folds every `[Conv, Norm]` pair of a sequential into one biased convolution.
pub fn fold_seq(layers: &[SeqLayer]) -> Vec<SeqLayer> {
    let mut out: Vec<SeqLayer> = Vec::with_capacity(layers.len());
    for layer in layers {
        match (out.last(), layer) {
            (Some(SeqLayer::Conv(c)), SeqLayer::Norm(n)) => {
                let folded = fold_batch_norm(c, n);
                *out.last_mut().expect("a convolution") = SeqLayer::Conv(folded);
            }
            (_, l) => out.push(l.clone()),
        }
    }
    out
}

/// A square convolution without bias (every convolution followed by a BatchNorm).
pub fn conv(
    channels_in: usize,
    channels_out: usize,
    kernel: usize,
    stride: usize,
    initializer: Initializer,
    device: &Device,
) -> Conv2d {
    let pad = kernel / 2;
    Conv2dConfig::new([channels_in, channels_out], [kernel, kernel])
        .with_stride([stride, stride])
        .with_padding(PaddingConfig2d::Explicit(pad, pad, pad, pad))
        .with_bias(false)
        .with_initializer(initializer)
        .init(device)
}

/// A BatchNorm with PyTorch's defaults (epsilon 1e-5, momentum 0.1), weight 1, bias 0.
pub fn batch_norm(channels: usize, device: &Device) -> BatchNorm {
    BatchNormConfig::new(channels).init(device)
}

/// torchvision's ResNet convolution initialisation: Kaiming normal, fan out, ReLU gain.
pub fn resnet_init() -> Initializer {
    Initializer::KaimingNormal {
        gain: std::f64::consts::SQRT_2,
        fan_out_only: true,
    }
}

/// smp's decoder convolution initialisation: Kaiming uniform, fan in, ReLU gain.
pub fn decoder_init() -> Initializer {
    Initializer::KaimingUniform {
        gain: std::f64::consts::SQRT_2,
        fan_out_only: false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::TensorData;

    /// The GEMM inference path computes the same convolution as burn's, for every kind the
    /// model has: 3x3 stride 1 and 2, the 7x7 stride-2 stem, 1x1 stride-2 shortcuts, with
    /// and without bias.
    #[test]
    fn gemm_inference_equals_burns_convolution() {
        let device = Device::flex();
        for (c_in, c_out, k, stride, bias) in [
            (5, 7, 3, 1, false),
            (4, 6, 3, 2, true),
            (3, 8, 7, 2, false),
            (6, 5, 1, 2, true),
        ] {
            let conv = Conv2dConfig::new([c_in, c_out], [k, k])
                .with_stride([stride, stride])
                .with_padding(PaddingConfig2d::Explicit(k / 2, k / 2, k / 2, k / 2))
                .with_bias(bias)
                .init(&device);
            let n = 3 * c_in * 12 * 12;
            let x: Vec<f32> = (0..n).map(|i| ((i * 7919) % 97) as f32 / 48.0 - 1.0).collect();
            let x = Tensor::<4>::from_data(TensorData::new(x, [3, c_in, 12, 12]), &device);
            let want = conv.forward(x.clone()).into_data().try_to_vec::<f32>().unwrap();
            let got = conv_inference(&conv, x);
            assert_eq!(got.dims()[1], c_out);
            let got = got.into_data().try_to_vec::<f32>().unwrap();
            assert_eq!(got.len(), want.len(), "k {k} stride {stride}");
            let err = got
                .iter()
                .zip(&want)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            assert!(err <= 1e-5, "k {k} stride {stride}: differs by {err}");
        }
    }
}
