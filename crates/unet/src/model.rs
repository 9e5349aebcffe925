//! The whole network: `smp.Unet(encoder_name="resnet34", in_channels=6, classes=1,
//! activation="sigmoid")`.

use crate::decoder::{DECODER_CHANNELS, UnetDecoder};
use crate::encoder::ResNet34Encoder;
use crate::error::UnetError;
use crate::gemm_conv::FilterCache;
use crate::layers::{SeqLayer, forward_seq};
use burn::module::Param;
use burn::nn::conv::Conv2dConfig;
use burn::nn::{Initializer, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::TensorData;
use burn::tensor::activation::sigmoid;

/// Spatial sizes must be multiples of this (five stride-2 stages).
pub const SIZE_MULTIPLE: usize = 32;

/// Architecture of the U-Net. The defaults are the SPEC's model; only the input and output
/// channel counts may change.
#[derive(Config, Debug, PartialEq)]
pub struct UnetConfig {
    /// Input layers (6: `M_O`, `M_P`, `M_t1`, `M_t2`, `M_T`, `M_A`).
    #[config(default = 6)]
    pub in_channels: usize,
    /// Output maps (1: the destination map).
    #[config(default = 1)]
    pub classes: usize,
    /// A residual model: the input channel (a map in `[0, 1]`) that the network's own output
    /// is added to, the sum clamped to `[0, 1]` in place of smp's sigmoid, so that the model
    /// is that map plus a learned correction (`Unet::into_residual`). `None` (smp's model):
    /// no such addition.
    pub residual: Option<usize>,
}

impl UnetConfig {
    /// Builds the model with smp's initialisation: torchvision's Kaiming-normal (fan out)
    /// encoder convolutions, Kaiming-uniform (fan in) decoder convolutions, Xavier-uniform
    /// head with zero bias, BatchNorm weight 1 and bias 0.
    pub fn init(&self, device: &Device) -> Unet {
        let mut head = Conv2dConfig::new([DECODER_CHANNELS[4], self.classes], [3, 3])
            .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
            .with_initializer(Initializer::XavierUniform { gain: 1.0 })
            .init(device);
        head.bias = Some(Param::from_tensor(Tensor::zeros([self.classes], device)));
        Unet {
            encoder: ResNet34Encoder::new(self.in_channels, device),
            decoder: UnetDecoder::new(device),
            segmentation_head: vec![SeqLayer::Conv(head)],
            residual: self.residual,
            filters: None,
        }
    }
}

/// The ResNet-34 U-Net. Field names follow smp's `state_dict` keys.
#[derive(Module, Debug)]
pub struct Unet {
    /// ResNet-34 encoder.
    pub encoder: ResNet34Encoder,
    /// U-Net decoder.
    pub decoder: UnetDecoder,
    /// `[conv 3x3 16 -> classes]` (the sigmoid has no parameters).
    pub segmentation_head: Vec<SeqLayer>,
    /// [`UnetConfig::residual`]: the input channel the output corrects.
    #[module(skip)]
    residual: Option<usize>,
    /// The transformed filters of a folded (inference-only) model, kept between forward
    /// passes and shared by its clones; `None` for a model that trains, whose weights change.
    #[module(skip)]
    filters: Option<FilterCache>,
}

impl Unet {
    /// Checks an input shape: `[B, in_channels, H, W]`, `B >= 1`, `H` and `W` positive
    /// multiples of 32.
    pub fn check_input(&self, dims: [usize; 4]) -> Result<(), UnetError> {
        let [b, c, h, w] = dims;
        let expected = self.in_channels();
        if b == 0 || c != expected || h == 0 || w == 0 || h % SIZE_MULTIPLE != 0 || w % SIZE_MULTIPLE != 0 {
            return Err(UnetError::InputShape { dims, expected });
        }
        Ok(())
    }

    /// Trainable parameters (smp's `sum(p.numel() for p in model.parameters())`): every
    /// tensor but the BatchNorm running statistics. 24,445,777 for the default config.
    pub fn parameter_count(&self) -> usize {
        // burn's own `num_params` counts the running statistics too (they are module state),
        // so the count walks the named tensors instead.
        burn_store::ModuleSnapshot::collect(self, None, None, true)
            .into_iter()
            .filter(|t| {
                let name = &t.name;
                !name.ends_with("running_mean") && !name.ends_with("running_var")
            })
            .map(|t| t.shape.iter().product::<usize>())
            .sum()
    }

    /// Input channels the model expects.
    pub fn in_channels(&self) -> usize {
        self.encoder.conv1.weight.dims()[1]
    }

    /// The same network reading `channels` input layers: the first `in_channels` through the
    /// stem convolution's weights as before, the new ones through zero weights, so for any
    /// values in them the output is the model's own. How a model of the paper's six layers
    /// starts a variant with more (its training then learns what the new layers are worth).
    /// `None` if `channels` is fewer than the model has. The widened weight is a new
    /// parameter (a leaf on an autodiff device, as the others are).
    pub fn widen_input(mut self, channels: usize) -> Option<Self> {
        let [out, have, kh, kw] = self.encoder.conv1.weight.dims();
        if channels < have {
            return None;
        }
        if channels > have {
            // Built from the values: a new leaf parameter (on an autodiff device an operation
            // on the old weight would not be one).
            let weight = self.encoder.conv1.weight.val();
            let device = weight.device();
            let old = weight.into_data().convert::<f32>().try_to_vec::<f32>().ok()?;
            let (kept, added) = (have * kh * kw, (channels - have) * kh * kw);
            let mut values = Vec::with_capacity(out * (kept + added));
            for filter in old.chunks(kept) {
                values.extend_from_slice(filter);
                values.resize(values.len() + added, 0.0);
            }
            let widened = Tensor::from_data(TensorData::new(values, [out, channels, kh, kw]), &device);
            self.encoder.conv1.weight = Param::from_tensor(widened);
        }
        Some(self)
    }

    /// The input channel a residual model corrects ([`UnetConfig::residual`]).
    pub fn residual(&self) -> Option<usize> {
        self.residual
    }

    /// The same network as a residual model of input channel `channel` that starts as that
    /// map: the segmentation head's weights and bias are set to 0, so the output is the map
    /// itself until training changes them; the encoder and decoder keep their weights. `None`
    /// if the model has no such input channel. (The correction is added to the map itself,
    /// not to its logit: a destination map is 1 on every unobserved cell, where a sigmoid's
    /// slope would leave the correction no gradient.)
    pub fn into_residual(mut self, channel: usize) -> Option<Self> {
        if channel >= self.in_channels() {
            return None;
        }
        for layer in &mut self.segmentation_head {
            if let SeqLayer::Conv(conv) = layer {
                let weight = conv.weight.val();
                let (dims, device) = (weight.dims(), weight.device());
                conv.weight = Param::from_tensor(Tensor::zeros(dims, &device));
                if let Some(bias) = &conv.bias {
                    let dims = bias.val().dims();
                    conv.bias = Some(Param::from_tensor(Tensor::zeros(dims, &device)));
                }
            }
        }
        self.residual = Some(channel);
        Some(self)
    }

    /// This residual model with its correction multiplied by `scale`: the segmentation
    /// head's weights and bias scaled, and the head being linear, the output becomes
    /// `clamp(map + scale * correction, 0, 1)`, a blend of the model (`scale` 1) and the map
    /// it corrects (0, the start of its training). `None` for a model that is not residual.
    pub fn scale_correction(mut self, scale: f32) -> Option<Self> {
        self.residual?;
        for layer in &mut self.segmentation_head {
            if let SeqLayer::Conv(conv) = layer {
                conv.weight = Param::from_tensor(conv.weight.val().mul_scalar(scale));
                if let Some(bias) = &conv.bias {
                    conv.bias = Some(Param::from_tensor(bias.val().mul_scalar(scale)));
                }
            }
        }
        Some(self)
    }

    /// The output before the final activation: `[B, C, H, W]` to `[B, classes, H, W]`; the
    /// head's logits (smp's model), or for a residual model the input map plus the head's
    /// correction, not yet clamped.
    pub fn forward_logits(&self, x: Tensor<4>) -> Tensor<4> {
        let run = || {
            let base = self.residual.map(|c| x.clone().narrow(1, c, 1));
            let features = self.encoder.forward(x);
            let logits = forward_seq(&self.segmentation_head, self.decoder.forward(features));
            let logits = with_plain_strides(logits);
            match base {
                Some(base) => logits + base,
                None => logits,
            }
        };
        match &self.filters {
            Some(cache) => cache.scope(run),
            None => run(),
        }
    }

    /// The prediction in `[0, 1]`: `[B, C, H, W]` to `[B, classes, H, W]`, the sigmoid of the
    /// logits (a residual model: its sum clamped). Panics on a wrong shape; use
    /// [`Unet::try_forward`] for input that may be wrong.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let out = self.forward_logits(x);
        match self.residual {
            Some(_) => out.clamp(0.0, 1.0),
            None => sigmoid(out),
        }
    }

    /// What a training loss compares with the label: [`Unet::forward`]'s prediction, but for a
    /// residual model the sum before its clamp. A cell of the input map at 1 (every unobserved
    /// cell of a destination map) sits on the clamp's edge: a correction that drifted above 0
    /// there would be cut off by the clamp, whose slope is 0, and never learn to come down.
    pub fn forward_train(&self, x: Tensor<4>) -> Tensor<4> {
        match self.residual {
            Some(_) => self.forward_logits(x),
            None => self.forward(x),
        }
    }

    /// The same eval-mode network with every BatchNorm folded into the convolution before it
    /// (`W' = s W`, `b' = s (b - mean) + beta`, `s = gamma / sqrt(var + eps)`): one pass
    /// fewer over the activations per BatchNorm. For inference only: a folded model has no
    /// batch statistics, cannot be trained, and is refused by the checkpoint and smp writers
    /// (its keys are no longer smp's). It keeps its convolutions' Winograd-transformed filters
    /// from its first forward pass on ([`FilterCache`]): its weights do not change.
    pub fn fold_batch_norm(self) -> Self {
        Self {
            encoder: self.encoder.fold_batch_norm(),
            decoder: self.decoder.fold_batch_norm(),
            segmentation_head: self.segmentation_head,
            residual: self.residual,
            filters: Some(FilterCache::new()),
        }
    }

    /// The transformed filters a folded model holds (`None` before folding): for reports of
    /// its memory ([`FilterCache::floats`]).
    pub fn filter_cache(&self) -> Option<&FilterCache> {
        self.filters.as_ref()
    }

    /// Whether [`Unet::fold_batch_norm`] has been applied.
    pub fn is_folded(&self) -> bool {
        self.encoder.bn1.is_none()
    }

    /// [`Unet::forward`] after checking the input shape.
    pub fn try_forward(&self, x: Tensor<4>) -> Result<Tensor<4>, UnetError> {
        self.check_input(x.dims())?;
        Ok(self.forward(x))
    }
}

/// `x` as a tensor of plain row-major strides, the same values.
///
/// burn 0.22.1's GPU fusion (burn-cubecl-fusion, measured on wgpu with Mesa's lavapipe)
/// computes wrong values, differently from run to run, in elementwise operations that take a
/// one-channel convolution's output in place: `(conv(x) - t)^2` came out off by up to 1e11,
/// so a loss on the network's output was wrong outside training (in training, autodiff keeps
/// the output alive and nothing is done in place). The convolution's output carries the
/// strides of its channels-last result; a reshape round trip gives it plain ones, after which
/// the same operations are right (`crates/unet/tests/parity.rs`, `gpu_eval_loss_...`). On the
/// CPU backends the output is already plain and this changes only the shape's metadata.
fn with_plain_strides(x: Tensor<4>) -> Tensor<4> {
    let [b, c, h, w] = x.dims();
    x.reshape([b, c * h, w]).reshape([b, c, h, w])
}

/// The loss of SPEC 8: RMSE between `prediction` and `target` over the cells where `mask`
/// is 1: `sqrt(sum(mask (p - t)^2) / sum(mask))`. All three are `[B, 1, H, W]`; returns `[1]`.
pub fn masked_rmse(prediction: Tensor<4>, target: Tensor<4>, mask: Tensor<4>) -> Tensor<1> {
    let diff = prediction - target;
    let sq = diff.clone() * diff * mask.clone();
    (sq.sum() / mask.sum()).sqrt()
}
