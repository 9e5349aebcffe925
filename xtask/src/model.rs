//! `cargo xtask import | export | convert | infer`: moving U-Net weights between gridnav and
//! PyTorch, between storage precisions, and running the model on a batch of inputs.

use crate::util;
use anyhow::{Context, Result, bail};
use gridnav_policies::InputScaling;
use gridnav_unet::UnetConfig;
use gridnav_unet::burn::prelude::*;
use gridnav_unet::burn::tensor::TensorData;
use gridnav_unet::checkpoint::{self, Precision, Provenance};
use gridnav_unet::weights::{self, F32Tensors};
use std::collections::BTreeMap;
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
    /// A safetensors file with an f32 tensor `input` of shape [B, 6, H, W].
    #[arg(long)]
    input: PathBuf,
    /// Output safetensors file: `output` [B, 1, H, W], the model in eval mode.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    backend: crate::backend::BackendArgs,
}

pub fn import(args: ImportArgs) -> Result<()> {
    let device = Device::flex();
    let config = UnetConfig::new();
    let (model, batches_tracked) = weights::load_smp_counted(config.init(&device), &args.smp)?;
    let provenance = Provenance {
        source: format!("import {}", args.smp.display()),
        steps: 0,
        details: serde_json::Value::Null,
        batches_tracked,
    };
    let m = checkpoint::save(&model, &config, &InputScaling::RAW, provenance, &args.out)?;
    println!(
        "wrote {} ({} parameters, weights sha256 {})",
        args.out.display(),
        model.parameter_count(),
        &m.weights_sha256[..16]
    );
    Ok(())
}

pub fn convert(args: ConvertArgs) -> Result<()> {
    let same = |a: &PathBuf, b: &PathBuf| match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if same(&args.checkpoint, &args.out) {
        bail!(
            "--out must be another folder than --checkpoint {}",
            args.checkpoint.display()
        );
    }
    let device = Device::flex();
    let (model, manifest) = checkpoint::load(&args.checkpoint, &device)
        .with_context(|| format!("cannot load {}", args.checkpoint.display()))?;
    let m = checkpoint::save_as(
        &model,
        &manifest.architecture,
        &manifest.input_scaling,
        manifest.provenance,
        args.precision,
        &args.out,
    )?;
    let size = std::fs::metadata(args.out.join(checkpoint::WEIGHTS_FILE))
        .map(|m| m.len())
        .unwrap_or(0);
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
    let (model, manifest) = checkpoint::load(&args.checkpoint, &Device::flex())?;
    let mut meta = BTreeMap::new();
    meta.insert(
        "model".to_string(),
        "smp.Unet(encoder_name='resnet34', encoder_weights=None, in_channels=6, classes=1, activation='sigmoid')"
            .to_string(),
    );
    meta.insert("source".to_string(), manifest.provenance.source.clone());
    let names = weights::batch_count_names(&model);
    let counts = manifest
        .provenance
        .batches_tracked_after(names.iter().map(String::as_str));
    let bytes = weights::smp_bytes(&model, &counts, meta)?;
    util::ensure_parent(&args.out)?;
    util::write_atomic(&args.out, &bytes)?;
    println!("wrote {}", args.out.display());
    Ok(())
}

pub fn infer(args: InferArgs) -> Result<()> {
    let device = args.backend.device("infer")?;
    let (model, _) = checkpoint::load(&args.checkpoint, &device)?;
    let model = model.fold_batch_norm();
    let tensors = weights::read_f32_tensors(&args.input)?;
    let Some((shape, values)) = tensors.get("input") else {
        bail!("{}: no f32 tensor named `input`", args.input.display());
    };
    let dims: [usize; 4] = shape.as_slice().try_into().with_context(|| {
        format!(
            "{}: `input` has shape {shape:?}, expected [B, 6, H, W]",
            args.input.display()
        )
    })?;
    let x = Tensor::<4>::from_data(TensorData::new(values.clone(), dims), &device);
    let y = model.try_forward(x)?;
    let out_shape = y.dims().to_vec();
    let out_values = y
        .into_data()
        .try_to_vec::<f32>()
        .map_err(|e| anyhow::anyhow!("cannot read the output back: {e:?}"))?;
    let mut out = F32Tensors::new();
    out.insert("output".into(), (out_shape.clone(), out_values));
    util::ensure_parent(&args.out)?;
    util::write_atomic(&args.out, &weights::f32_tensors_bytes(&out)?)?;
    println!("wrote {} (output {out_shape:?})", args.out.display());
    Ok(())
}
