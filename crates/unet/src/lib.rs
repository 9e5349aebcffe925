//! # gridnav-unet
//!
//! The U-Net of the paper's Section IV-A, written natively in burn: exactly
//! `segmentation_models_pytorch.Unet(encoder_name="resnet34", in_channels=6, classes=1,
//! activation="sigmoid")`, 24,445,777 parameters, whose module names follow smp's
//! `state_dict` keys so that weights move both ways between burn and PyTorch
//! ([`weights`]). It knows nothing of grids: input `[B, C, H, W]` (C = 6 by default, 7 for
//! a model of the standing layer `C_T`, 8 with a teacher layer), output `[B, 1, H, W]`; a residual
//! model ([`UnetConfig::residual`]) corrects one of its input maps.

mod backend;
pub mod checkpoint;
mod decoder;
mod encoder;
mod error;
mod flex_data;
mod fused_norm;
mod gemm_conv;
mod layers;
mod model;
mod resample;
// The seeded weights of the PyTorch parity fixture, for this project's tests (`crates/unet/
// tests`, `xtask/tests/cli.rs`): not part of the model's API.
#[doc(hidden)]
pub mod seeded;
pub mod weights;

// The model and its parts (their field names are smp's `state_dict` keys).
pub use decoder::{DECODER_CHANNELS, DecoderBlock, UnetDecoder};
pub use encoder::{BasicBlock, RESNET_CHANNELS, RESNET34_BLOCKS, ResNet34Encoder, STEM_CHANNELS};
pub use error::UnetError;
pub use layers::SeqLayer;
pub use model::{SIZE_MULTIPLE, Unet, UnetConfig, masked_rmse};

// Where it runs, and the CPU convolutions' knobs (for the speed measurements).
pub use backend::{BACKENDS, BackendKind, is_cpu_device, is_flex_device, parse_devices};
pub use burn;
pub use gemm_conv::{
    FilterCache, InferencePath, WinogradTiles, inference_path, set_inference_path, set_winograd_tiles,
    simd_level,
};
