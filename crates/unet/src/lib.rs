//! # gridnav-unet
//!
//! The U-Net of the paper's Section IV-A, written natively in burn: exactly
//! `segmentation_models_pytorch.Unet(encoder_name="resnet34", in_channels=6, classes=1,
//! activation="sigmoid")`, 24,445,777 parameters, whose module names follow smp's
//! `state_dict` keys so that weights move both ways between burn and PyTorch
//! ([`weights`]). It knows nothing of grids: input `[B, C, H, W]` (C = 6 by default, 7 for
//! a model of the evidence layer), output `[B, 1, H, W]`.

pub mod backend;
pub mod checkpoint;
pub mod decoder;
pub mod encoder;
pub mod error;
mod flex_data;
pub mod fused_norm;
pub mod gemm_conv;
pub mod layers;
pub mod model;
pub mod resample;
pub mod seeded;
pub mod weights;

pub use backend::{BackendKind, is_cpu_device, is_flex_device, parse_devices};
pub use burn;
pub use error::UnetError;
pub use model::{SIZE_MULTIPLE, Unet, UnetConfig, masked_rmse};
