//! The U-Net's files beyond training: importing an smp `state_dict`, exporting one, storing
//! a checkpoint in another precision, and running a checkpoint on a file of inputs (`cargo
//! xtask import | export | convert | infer`). Every file is written whole or not at all.

use gridnav_policies::InputSpec;
use gridnav_unet::burn::prelude::*;
use gridnav_unet::burn::tensor::TensorData;
use gridnav_unet::checkpoint::{self, Manifest, Precision, Provenance};
use gridnav_unet::weights::{self, F32Tensors};
use gridnav_unet::{UnetConfig, UnetError};
use std::collections::BTreeMap;
use std::path::Path;

/// The PyTorch model an exported file of a model with `in_channels` input layers loads into,
/// recorded in its metadata (6 for the paper's layers). A residual model (`residual`: the
/// input channel its output corrects) is smp's network without the sigmoid, its output added
/// to that channel and clamped to `[0, 1]`, as `Unet::forward` computes it.
pub fn smp_model(in_channels: usize, residual: Option<usize>) -> String {
    match residual {
        None => format!(
            "smp.Unet(encoder_name='resnet34', encoder_weights=None, in_channels={in_channels}, classes=1, activation='sigmoid')"
        ),
        Some(c) => format!(
            "net = smp.Unet(encoder_name='resnet34', encoder_weights=None, in_channels={in_channels}, classes=1, activation=None); \
             prediction = (x[:, {c}:{next}] + net(x)).clamp(0, 1)",
            next = c + 1
        ),
    }
}

/// Imports the smp `state_dict` file `smp` (`safetensors.torch.save_file(model.state_dict(),
/// path)`) as the checkpoint folder `out`, raw input scaling. Returns its manifest and the
/// model's parameter count.
pub fn import_smp(smp: &Path, out: &Path) -> Result<(Manifest, usize), UnetError> {
    let device = Device::flex();
    let config = UnetConfig::new();
    let (model, batches_tracked) = weights::load_smp_counted(config.init(&device), smp)?;
    let provenance = Provenance {
        source: format!("import {}", smp.display()),
        steps: 0,
        details: serde_json::Value::Null,
        batches_tracked,
    };
    let manifest = checkpoint::save(&model, &config, &InputSpec::default(), provenance, out)?;
    Ok((manifest, model.parameter_count()))
}

/// Exports the checkpoint folder `dir` as an smp `state_dict` safetensors file `out`
/// (loadable with `model.load_state_dict(load_file(out), strict=True)`), with PyTorch's
/// BatchNorm batch counts. Its metadata names the model it loads into ([`smp_model`]), and a
/// residual model's `residual`, the input channel its output corrects.
pub fn export_smp(dir: &Path, out: &Path) -> Result<(), UnetError> {
    let (model, manifest) = checkpoint::load(dir, &Device::flex())?;
    let mut meta = BTreeMap::from([
        (
            "model".to_string(),
            smp_model(model.in_channels(), model.residual()),
        ),
        ("source".to_string(), manifest.provenance.source.clone()),
    ]);
    if let Some(channel) = model.residual() {
        meta.insert("residual".to_string(), channel.to_string());
    }
    let names = weights::batch_count_names(&model);
    let counts = manifest
        .provenance
        .batches_tracked_after(names.iter().map(String::as_str));
    write_file(out, &weights::smp_bytes(&model, &counts, meta)?)
}

/// Stores the checkpoint folder `dir` again as `out` (another folder) in `precision`, with
/// the same architecture, input scaling and provenance. Returns the new manifest and the
/// weights file's size in bytes.
pub fn convert(
    dir: &Path,
    precision: Precision,
    correction_scale: Option<f32>,
    out: &Path,
) -> Result<(Manifest, u64), UnetError> {
    if let (Ok(a), Ok(b)) = (dir.canonicalize(), out.canonicalize())
        && a == b
    {
        return Err(UnetError::Io {
            path: out.display().to_string(),
            reason: "is the checkpoint being converted: write to another folder".into(),
        });
    }
    let (mut model, mut manifest) = checkpoint::load(dir, &Device::flex())?;
    if let Some(scale) = correction_scale {
        let format = |reason: String| UnetError::Format {
            path: dir.display().to_string(),
            reason,
        };
        if !scale.is_finite() {
            return Err(format(format!(
                "a correction scale of {scale} is not a finite number"
            )));
        }
        model = model
            .scale_correction(scale)
            .ok_or_else(|| format("is not a residual model: it has no correction to scale".into()))?;
        let p = &mut manifest.provenance;
        p.source = format!("{}, correction scaled by {scale}", p.source);
        if !p.details.is_object() {
            p.details = serde_json::json!({ "earlier": p.details.take() });
        }
        p.details["correction_scale"] = scale.into();
    }
    // An older manifest's input is written as the typed block it implies.
    let input = crate::predictor::input_spec(&manifest).map_err(|reason| UnetError::Format {
        path: dir.join(checkpoint::MANIFEST_FILE).display().to_string(),
        reason,
    })?;
    let written = checkpoint::save_as(
        &model,
        &manifest.architecture,
        &input,
        manifest.provenance,
        precision,
        out,
    )?;
    let size = std::fs::metadata(out.join(checkpoint::WEIGHTS_FILE)).map_or(0, |m| m.len());
    Ok((written, size))
}

/// Runs the checkpoint folder `dir` (eval mode, BatchNorm folded) on `device` over the f32
/// tensor `input` `[B, C, H, W]` (C the model's input layers, 6 or 7) of the safetensors file `input`, writing `output`
/// `[B, 1, H, W]` to the safetensors file `out`. Returns the output's shape.
pub fn infer_file(dir: &Path, input: &Path, out: &Path, device: &Device) -> Result<Vec<usize>, UnetError> {
    let (model, _) = checkpoint::load(dir, device)?;
    let model = model.fold_batch_norm();
    let tensors = weights::read_f32_tensors(input)?;
    let format = |reason: String| UnetError::Format {
        path: input.display().to_string(),
        reason,
    };
    let (shape, values) = tensors
        .get("input")
        .ok_or_else(|| format("no f32 tensor named `input`".into()))?;
    let dims: [usize; 4] = shape
        .as_slice()
        .try_into()
        .map_err(|_| format(format!("`input` has shape {shape:?}, expected [B, C, H, W]")))?;
    let x = Tensor::<4>::from_data(TensorData::new(values.clone(), dims), device);
    let y = model.try_forward(x)?;
    let shape = y.dims().to_vec();
    let values = y.into_data().try_to_vec::<f32>().map_err(|e| UnetError::Format {
        path: out.display().to_string(),
        reason: format!("cannot read the output back: {e:?}"),
    })?;
    let mut tensors = F32Tensors::new();
    tensors.insert("output".into(), (shape.clone(), values));
    write_file(out, &weights::f32_tensors_bytes(&tensors)?)?;
    Ok(shape)
}

/// Writes `bytes` to `out` whole or not at all, creating its folder if needed.
pub(crate) fn write_file(out: &Path, bytes: &[u8]) -> Result<(), UnetError> {
    Ok(gridnav_files::write_atomic(out, bytes)?)
}
