//! smp's U-Net decoder: five blocks of nearest x2 upsampling, concatenation with the skip
//! connection, and two 3x3 convolution-BatchNorm-ReLU layers.

use crate::layers::{SeqLayer, batch_norm, conv, decoder_init, fold_seq, forward_seq_relu};
use burn::prelude::*;

/// Output channels of the five decoder blocks (smp's default `decoder_channels`).
pub const DECODER_CHANNELS: [usize; 5] = [256, 128, 64, 32, 16];

/// One decoder block: upsample, concatenate the skip, conv-BN-ReLU twice.
#[derive(Module, Debug)]
pub struct DecoderBlock {
    /// `[conv 3x3, BatchNorm]` on the concatenation (smp's `Conv2dReLU`).
    pub conv1: Vec<SeqLayer>,
    /// `[conv 3x3, BatchNorm]`.
    pub conv2: Vec<SeqLayer>,
}

impl DecoderBlock {
    /// A block taking `channels_in + skip_channels` channels to `channels_out`.
    pub fn new(channels_in: usize, skip_channels: usize, channels_out: usize, device: &Device) -> Self {
        let conv_bn = |i, o| {
            vec![
                SeqLayer::Conv(conv(i, o, 3, 1, decoder_init(), device)),
                SeqLayer::Norm(batch_norm(o, device)),
            ]
        };
        Self {
            conv1: conv_bn(channels_in + skip_channels, channels_out),
            conv2: conv_bn(channels_out, channels_out),
        }
    }

    /// `[B, C_in, h, w]` (and a skip `[B, C_skip, 2h, 2w]`) to `[B, C_out, 2h, 2w]`.
    pub fn forward(&self, x: Tensor<4>, skip: Option<Tensor<4>>) -> Tensor<4> {
        let x = forward_seq_relu(&self.conv1, crate::resample::upsample_cat(x, skip));
        forward_seq_relu(&self.conv2, x)
    }

    /// The block with its BatchNorms folded into the convolutions, for inference only.
    pub fn fold_batch_norm(self) -> Self {
        Self {
            conv1: fold_seq(&self.conv1),
            conv2: fold_seq(&self.conv2),
        }
    }
}

/// The decoder: from the deepest feature map back to the input resolution.
#[derive(Module, Debug)]
pub struct UnetDecoder {
    /// The five blocks, deepest first.
    pub blocks: Vec<DecoderBlock>,
}

impl UnetDecoder {
    /// The decoder for ResNet-34's feature channels.
    pub fn new(device: &Device) -> Self {
        // Input of each block: the deepest features, then the previous block's output.
        let ins = [512, 256, 128, 64, 32];
        // Skips: layer3, layer2, layer1, the stem, none.
        let skips = [256, 128, 64, 64, 0];
        let blocks = (0..5)
            .map(|k| DecoderBlock::new(ins[k], skips[k], DECODER_CHANNELS[k], device))
            .collect();
        Self { blocks }
    }

    /// The encoder's six features (input first) to `[B, 16, H, W]`.
    pub fn forward(&self, features: Vec<Tensor<4>>) -> Tensor<4> {
        // Drop the input itself; the deepest map is the head, the rest are skips.
        let mut features: Vec<Tensor<4>> = features.into_iter().skip(1).collect();
        let mut x = features.pop().expect("five encoder features");
        for block in &self.blocks {
            let skip = features.pop();
            x = block.forward(x, skip);
        }
        x
    }

    /// The decoder with its BatchNorms folded into the convolutions, for inference only.
    pub fn fold_batch_norm(self) -> Self {
        Self {
            blocks: self
                .blocks
                .into_iter()
                .map(DecoderBlock::fold_batch_norm)
                .collect(),
        }
    }
}
