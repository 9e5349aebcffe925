//! The ResNet-34 encoder (torchvision's `resnet34` as smp uses it, without the classifier).

use crate::layers::{
    SeqLayer, batch_norm, conv, conv_norm_relu, fold_optional, fold_seq, forward_seq, resnet_init,
};
use burn::nn::BatchNorm;
use burn::nn::PaddingConfig2d;
use burn::nn::conv::Conv2d;
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::prelude::*;

/// BasicBlocks per stage of ResNet-34.
pub const RESNET34_BLOCKS: [usize; 4] = [3, 4, 6, 3];
/// Output channels per stage.
pub const RESNET_CHANNELS: [usize; 4] = [64, 128, 256, 512];
/// Channels of the stem (`conv1`).
pub const STEM_CHANNELS: usize = 64;

/// The residual block of ResNet-18/34: two 3x3 convolutions and a shortcut.
#[derive(Module, Debug)]
pub struct BasicBlock {
    /// 3x3, stride 1 or 2.
    pub conv1: Conv2d,
    /// BatchNorm after `conv1` (`None` once folded into it, for inference).
    pub bn1: Option<BatchNorm>,
    /// 3x3, stride 1.
    pub conv2: Conv2d,
    /// BatchNorm after `conv2` (`None` once folded into it).
    pub bn2: Option<BatchNorm>,
    /// 1x1 convolution + BatchNorm on the shortcut where the shape changes.
    pub downsample: Option<Vec<SeqLayer>>,
}

impl BasicBlock {
    /// A block from `channels_in` to `channels_out` with the given stride.
    pub fn new(channels_in: usize, channels_out: usize, stride: usize, device: &Device) -> Self {
        let downsample = (stride != 1 || channels_in != channels_out).then(|| {
            vec![
                SeqLayer::Conv(conv(channels_in, channels_out, 1, stride, resnet_init(), device)),
                SeqLayer::Norm(batch_norm(channels_out, device)),
            ]
        });
        Self {
            conv1: conv(channels_in, channels_out, 3, stride, resnet_init(), device),
            bn1: Some(batch_norm(channels_out, device)),
            conv2: conv(channels_out, channels_out, 3, 1, resnet_init(), device),
            bn2: Some(batch_norm(channels_out, device)),
            downsample,
        }
    }

    /// `[B, C_in, H, W]` to `[B, C_out, H / stride, W / stride]`.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let identity = match &self.downsample {
            Some(d) => forward_seq(d, x.clone()),
            None => x.clone(),
        };
        let out = conv_norm_relu(&self.conv1, &self.bn1, x, None);
        conv_norm_relu(&self.conv2, &self.bn2, out, Some(identity))
    }

    /// The block with every BatchNorm folded into its convolution (`W' = s W`, as
    /// [`crate::Unet::fold_batch_norm`] says); the same eval-mode function, for inference only.
    pub fn fold_batch_norm(self) -> Self {
        Self {
            conv1: fold_optional(self.conv1, self.bn1),
            bn1: None,
            conv2: fold_optional(self.conv2, self.bn2),
            bn2: None,
            downsample: self.downsample.as_deref().map(fold_seq),
        }
    }
}

/// ResNet-34 without its pooling head, returning the six feature maps smp's U-Net uses.
#[derive(Module, Debug)]
pub struct ResNet34Encoder {
    /// 7x7 stride-2 stem convolution.
    pub conv1: Conv2d,
    /// Stem BatchNorm (`None` once folded into `conv1`, for inference).
    pub bn1: Option<BatchNorm>,
    /// 3x3 stride-2 max pooling after the stem.
    pub maxpool: MaxPool2d,
    /// Stage 1: 3 blocks, 64 channels.
    pub layer1: Vec<BasicBlock>,
    /// Stage 2: 4 blocks, 128 channels, stride 2.
    pub layer2: Vec<BasicBlock>,
    /// Stage 3: 6 blocks, 256 channels, stride 2.
    pub layer3: Vec<BasicBlock>,
    /// Stage 4: 3 blocks, 512 channels, stride 2.
    pub layer4: Vec<BasicBlock>,
}

impl ResNet34Encoder {
    /// An encoder for `in_channels` input layers.
    pub fn new(in_channels: usize, device: &Device) -> Self {
        let stage = |k: usize| {
            let ch_in = if k == 0 {
                STEM_CHANNELS
            } else {
                RESNET_CHANNELS[k - 1]
            };
            let ch = RESNET_CHANNELS[k];
            let stride = if k == 0 { 1 } else { 2 };
            (0..RESNET34_BLOCKS[k])
                .map(|b| {
                    if b == 0 {
                        BasicBlock::new(ch_in, ch, stride, device)
                    } else {
                        BasicBlock::new(ch, ch, 1, device)
                    }
                })
                .collect::<Vec<_>>()
        };
        Self {
            conv1: conv(in_channels, STEM_CHANNELS, 7, 2, resnet_init(), device),
            bn1: Some(batch_norm(STEM_CHANNELS, device)),
            maxpool: MaxPool2dConfig::new([3, 3])
                .with_strides([2, 2])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(),
            layer1: stage(0),
            layer2: stage(1),
            layer3: stage(2),
            layer4: stage(3),
        }
    }

    /// The feature pyramid for an input `[B, C, H, W]`: the input itself, then
    /// `[B, 64, H/2]`, `[B, 64, H/4]`, `[B, 128, H/8]`, `[B, 256, H/16]`, `[B, 512, H/32]`.
    pub fn forward(&self, x: Tensor<4>) -> Vec<Tensor<4>> {
        let f1 = conv_norm_relu(&self.conv1, &self.bn1, x.clone(), None);
        let run = |blocks: &[BasicBlock], x: Tensor<4>| blocks.iter().fold(x, |x, b| b.forward(x));
        let f2 = run(&self.layer1, crate::resample::max_pool(&self.maxpool, f1.clone()));
        let f3 = run(&self.layer2, f2.clone());
        let f4 = run(&self.layer3, f3.clone());
        let f5 = run(&self.layer4, f4.clone());
        vec![x, f1, f2, f3, f4, f5]
    }

    /// The encoder with every BatchNorm folded into its convolution, for inference only.
    pub fn fold_batch_norm(self) -> Self {
        let fold_all =
            |blocks: Vec<BasicBlock>| blocks.into_iter().map(BasicBlock::fold_batch_norm).collect();
        Self {
            conv1: fold_optional(self.conv1, self.bn1),
            bn1: None,
            maxpool: self.maxpool,
            layer1: fold_all(self.layer1),
            layer2: fold_all(self.layer2),
            layer3: fold_all(self.layer3),
            layer4: fold_all(self.layer4),
        }
    }
}
