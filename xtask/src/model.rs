//! `cargo xtask import | export | convert | infer`: moving U-Net weights between gridnav and
//! PyTorch, between storage precisions, and running the model on a batch of inputs.

use crate::util;
use anyhow::{Context, Result, bail};
use gridnav_trainer::model_files;
use gridnav_unet::checkpoint::Precision;
use std::path::PathBuf;

/// Arguments of `import`.
#[derive(clap::Args)]
pub struct ImportArgs {
    /// An smp `state_dict` saved with `safetensors.torch.save_file(model.state_dict(), path)`.
    #[arg(long)]
    smp: PathBuf,
    /// The checkpoint folder to write (model.bpk + manifest.json).
    #[arg(long)]
    out: PathBuf,
}

/// Arguments of `export`.
#[derive(clap::Args)]
pub struct ExportArgs {
    /// A checkpoint folder.
    #[arg(long)]
    checkpoint: PathBuf,
    /// Output format (only smp-compatible safetensors for now).
    #[arg(long, default_value = "safetensors")]
    format: String,
    /// Output file, loadable with `model.load_state_dict(load_file(path), strict=True)`.
    #[arg(long)]
    out: PathBuf,
}

/// Arguments of `convert`.
#[derive(clap::Args)]
pub struct ConvertArgs {
    /// A checkpoint folder.
    #[arg(long)]
    checkpoint: PathBuf,
    /// How to store the weights: `f16` (convolutions in half precision, BatchNorm in f32:
    /// half the file) or `f32`.
    #[arg(long)]
    precision: Precision,
    /// A residual model's correction multiplied by this (its head scaled): `0.5` blends the
    /// model half and half with the teacher map it corrects; recorded in the manifest's
    /// provenance.
    #[arg(long)]
    correction_scale: Option<f32>,
    /// The checkpoint folder to write (not the input folder).
    #[arg(long)]
    out: PathBuf,
}

/// Arguments of `infer`.
#[derive(clap::Args)]
pub struct InferArgs {
    /// A checkpoint folder.
    #[arg(long)]
    checkpoint: PathBuf,
    /// A safetensors file with an f32 tensor `input` of shape [B, C, H, W], C the model's
    /// input layers (6; 7 with the standing layer `C_T`; 8 with a teacher layer).
    #[arg(long)]
    input: PathBuf,
    /// Output safetensors file: `output` [B, 1, H, W], the model in eval mode.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    backend: crate::backend::BackendArgs,
}

pub fn import(args: ImportArgs) -> Result<()> {
    let (m, parameters) = model_files::import_smp(&args.smp, &args.out)?;
    println!(
        "wrote {} ({parameters} parameters, weights sha256 {})",
        args.out.display(),
        &m.weights_sha256[..16]
    );
    Ok(())
}

pub fn convert(args: ConvertArgs) -> Result<()> {
    let (m, size) = model_files::convert(&args.checkpoint, args.precision, args.correction_scale, &args.out)
        .with_context(|| format!("cannot convert {}", args.checkpoint.display()))?;
    println!(
        "wrote {} ({} weights, {:.1} MB, sha256 {})",
        args.out.display(),
        m.precision,
        size as f64 / 1e6,
        &m.weights_sha256[..16]
    );
    Ok(())
}

pub fn export(args: ExportArgs) -> Result<()> {
    if args.format != "safetensors" {
        bail!(
            "unknown --format `{}`: only `safetensors` (smp state_dict) is supported",
            args.format
        );
    }
    util::require_extension(&args.out, &["safetensors"])?;
    model_files::export_smp(&args.checkpoint, &args.out)?;
    println!("wrote {}", args.out.display());
    Ok(())
}

pub fn infer(args: InferArgs) -> Result<()> {
    let device = args.backend.device("infer")?;
    let shape = model_files::infer_file(&args.checkpoint, &args.input, &args.out, &device)?;
    println!("wrote {} (output {shape:?})", args.out.display());
    Ok(())
}
