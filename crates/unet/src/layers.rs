//! Building blocks shared by the encoder and the decoder.

use burn::module::Param;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, Initializer, PaddingConfig2d};
use burn::prelude::*;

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
            SeqLayer::Conv(c) => c.forward(x),
            SeqLayer::Norm(n) => n.forward(x),
        }
    }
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
