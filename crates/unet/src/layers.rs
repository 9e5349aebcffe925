//! Building blocks shared by the encoder and the decoder.

use burn::module::Param;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, Initializer, PaddingConfig2d};
use burn::prelude::*;

use crate::{fused_norm, gemm_conv};
use burn::tensor::activation::relu;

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
            SeqLayer::Norm(n) => fused_norm::norm_relu(n, x, false),
        }
    }
}

/// A convolution, as the layer computes it: [`gemm_conv::conv2d`] where it applies (flex,
/// `f32`, square stride and padding), the layer's own forward elsewhere.
pub fn conv_forward(conv: &Conv2d, x: Tensor<4>) -> Tensor<4> {
    match gemm_padding(conv, &x) {
        Some(pad) => gemm_conv::conv2d(
            x,
            conv.weight.val(),
            conv.bias.as_ref().map(Param::val),
            conv.stride[0],
            pad,
        ),
        None => conv.forward(x),
    }
}

/// `relu(conv(x) + residual)` (`residual`, if any, of the output's shape): with the addition
/// and the ReLU fused into [`gemm_conv::conv2d_relu`] where the convolution runs there, as
/// burn's own operations elsewhere. What a folded model runs after each convolution whose
/// BatchNorm it absorbed.
pub fn conv_relu_forward(conv: &Conv2d, x: Tensor<4>, residual: Option<Tensor<4>>) -> Tensor<4> {
    match gemm_padding(conv, &x) {
        Some(pad) => gemm_conv::conv2d_relu(
            x,
            conv.weight.val(),
            conv.bias.as_ref().map(Param::val),
            residual,
            conv.stride[0],
            pad,
        ),
        None => {
            let y = conv.forward(x);
            relu(residual.map_or(y.clone(), |r| y + r))
        }
    }
}

/// The padding with which [`gemm_conv`] computes `conv` on `x`, or `None` where it does not
/// (padding or stride not the same on both axes, dilation, groups, another device or dtype).
fn gemm_padding(conv: &Conv2d, x: &Tensor<4>) -> Option<usize> {
    let pad = match conv.padding {
        PaddingConfig2d::Explicit(t, l, b, r) if t == l && l == b && b == r => t,
        PaddingConfig2d::Valid => 0,
        _ => return None,
    };
    let [sh, sw] = conv.stride;
    (sh == sw
        && conv.dilation == [1, 1]
        && conv.groups == 1
        && gemm_conv::supports(x, &conv.weight.val(), sh, pad))
    .then_some(pad)
}

/// Applies every layer of a sequential in order.
pub fn forward_seq(layers: &[SeqLayer], x: Tensor<4>) -> Tensor<4> {
    layers.iter().fold(x, |x, l| l.forward(x))
}

/// `relu(layers(x))`: every layer of a sequential in order and a ReLU, fused into the last
/// layer where it is a BatchNorm ([`fused_norm::norm_relu`]).
pub fn forward_seq_relu(layers: &[SeqLayer], x: Tensor<4>) -> Tensor<4> {
    match layers.split_last() {
        Some((SeqLayer::Norm(n), rest)) => fused_norm::norm_relu(n, forward_seq(rest, x), true),
        Some((SeqLayer::Conv(c), rest)) => conv_relu_forward(c, forward_seq(rest, x), None),
        None => relu(x),
    }
}

/// `relu(norm(conv(x)) + residual)`: a convolution, its BatchNorm where it has one (`None`
/// once folded into it), the residual (if any, of the output's shape) and a ReLU, as
/// ResNet's stem and blocks run them. Folded, the addition and the ReLU run inside the
/// convolution ([`conv_relu_forward`]); otherwise the ReLU is fused with the BatchNorm where
/// no residual comes between them.
pub fn conv_norm_relu(
    conv: &Conv2d,
    norm: &Option<BatchNorm>,
    x: Tensor<4>,
    residual: Option<Tensor<4>>,
) -> Tensor<4> {
    match (norm, residual) {
        (None, residual) => conv_relu_forward(conv, x, residual),
        (Some(n), None) => fused_norm::norm_relu(n, conv_forward(conv, x), true),
        (Some(n), Some(r)) => relu(fused_norm::norm_relu(n, conv_forward(conv, x), false) + r),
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

    /// The layers' convolution (this crate's GEMM kernel) computes what burn's does, values
    /// and gradients of input, weight and bias, for every kind the model has: 3x3 stride 1
    /// and 2, the 7x7 stride-2 stem, 1x1 stride-2 shortcuts, with and without bias.
    #[test]
    fn layer_convolution_equals_burns_in_values_and_gradients() {
        let device = Device::flex().autodiff();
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
            let x = Tensor::<4>::from_data(TensorData::new(x, [3, c_in, 12, 12]), &device).require_grad();
            assert!(gemm_conv::supports(&x, &conv.weight.val(), stride, k / 2));
            let ours = conv_forward(&conv, x.clone());
            let burns = conv.forward(x.clone());
            assert_eq!(ours.dims(), burns.dims());
            let v = burns.clone().detach().sin();
            let grads_ours = (ours.clone() * v.clone()).sum().backward();
            let grads_burn = (burns.clone() * v).sum().backward();
            let close = |a: Tensor<4>, b: Tensor<4>, what: &str| {
                let err = (a - b).abs().max().into_scalar::<f32>();
                assert!(err <= 1e-4, "k {k} stride {stride}: {what} differs by {err}");
            };
            close(ours, burns, "output");
            close(
                x.grad(&grads_ours).unwrap(),
                x.grad(&grads_burn).unwrap(),
                "input gradient",
            );
            close(
                conv.weight.grad(&grads_ours).unwrap(),
                conv.weight.grad(&grads_burn).unwrap(),
                "weight gradient",
            );
            if let Some(b) = &conv.bias {
                let err = (b.grad(&grads_ours).unwrap() - b.grad(&grads_burn).unwrap())
                    .abs()
                    .max()
                    .into_scalar::<f32>();
                assert!(
                    err <= 1e-4,
                    "k {k} stride {stride}: bias gradient differs by {err}"
                );
            }
        }
    }

    /// `relu(conv(x) + residual)` through [`conv_relu_forward`] is burn's convolution, sum and
    /// ReLU: fused on the plain device (every inference path the dispatch picks: 3x3 stride
    /// 1 with F(4x4) and F(2x2) Winograd, stride 2 and the 7x7 stem with im2col), burn's own
    /// operations on the autodiff device, with the input's gradient.
    #[test]
    fn fused_relu_and_residual_equal_burns_operations() {
        for autodiff in [false, true] {
            let device = if autodiff {
                Device::flex().autodiff()
            } else {
                Device::flex()
            };
            for (batch, side, k, stride) in [(4, 8, 3, 1), (16, 3, 3, 1), (2, 9, 3, 2), (2, 12, 7, 2)] {
                let (c_in, c_out) = (5, 6);
                let conv = Conv2dConfig::new([c_in, c_out], [k, k])
                    .with_stride([stride, stride])
                    .with_padding(PaddingConfig2d::Explicit(k / 2, k / 2, k / 2, k / 2))
                    .init(&device);
                let values = |n: usize, m: usize| -> Vec<f32> {
                    (0..n).map(|i| ((i * m) % 97) as f32 / 48.0 - 1.0).collect()
                };
                let shape = [batch, c_in, side, side];
                let x = Tensor::<4>::from_data(
                    TensorData::new(values(shape.iter().product(), 7919), shape),
                    &device,
                );
                let x = if autodiff { x.require_grad() } else { x };
                let out = side.div_ceil(stride);
                let rshape = [batch, c_out, out, out];
                let r = Tensor::<4>::from_data(
                    TensorData::new(values(rshape.iter().product(), 613), rshape),
                    &device,
                );
                for residual in [None, Some(r)] {
                    let ours = conv_relu_forward(&conv, x.clone(), residual.clone());
                    let y = conv.forward(x.clone());
                    let burns = relu(residual.map_or(y.clone(), |r| y + r));
                    let err = (ours.clone() - burns.clone()).abs().max().into_scalar::<f32>();
                    assert!(err <= 1e-4, "{shape:?} k {k} stride {stride}: differs by {err}");
                    if autodiff {
                        let gx = |t: Tensor<4>| x.grad(&t.sum().backward()).unwrap();
                        let err = (gx(ours) - gx(burns)).abs().max().into_scalar::<f32>();
                        assert!(err <= 1e-4, "{shape:?} k {k}: input gradient differs by {err}");
                    }
                }
            }
        }
    }
}
