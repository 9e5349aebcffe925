//! Native checkpoints: a folder holding `model.bpk` (burnpack weights) and `manifest.json`
//! (architecture, input scaling, provenance, the SHA-256 of the weights). Both are written
//! to temporary names and renamed into place; loading checks the hash first.

use crate::error::UnetError;
use crate::model::{Unet, UnetConfig};
use burn::prelude::*;
use burn_store::burn_pack::Bytes;
use burn_store::{BurnpackStore, FloatCastAdapter, HalfPrecisionAdapter, ModuleSnapshot};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::Path;

/// File name of the weights inside a checkpoint folder.
pub const WEIGHTS_FILE: &str = "model.bpk";
/// File name of the manifest inside a checkpoint folder.
pub const MANIFEST_FILE: &str = "manifest.json";
/// Version tag of the manifest format.
pub const FORMAT: &str = "gridnav-unet-checkpoint/1";

/// What produced the weights.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// How the weights came to be: `init`, `import <file>`, `train <run>`.
    pub source: String,
    /// Optimiser steps taken (0 for imported or fresh weights).
    pub steps: u64,
    /// Free-form details (training configuration, data), as JSON.
    #[serde(default)]
    pub details: serde_json::Value,
    /// PyTorch's `num_batches_tracked` of each BatchNorm (full tensor name) before the
    /// `steps` above: the counts of an imported file, or of the model a run started from.
    /// Export writes each as this count plus `steps` (one training-mode forward per step, as
    /// PyTorch counts); a BatchNorm left out counts from 0.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub batches_tracked: BTreeMap<String, i64>,
}

impl Provenance {
    /// Each BatchNorm's `num_batches_tracked` after this provenance's steps, for the
    /// BatchNorms named in `names` (full `...num_batches_tracked` tensor names).
    pub fn batches_tracked_after<'a>(
        &self,
        names: impl IntoIterator<Item = &'a str>,
    ) -> BTreeMap<String, i64> {
        names
            .into_iter()
            .map(|n| {
                let before = self.batches_tracked.get(n).copied().unwrap_or(0);
                (n.to_owned(), before.saturating_add(self.steps as i64))
            })
            .collect()
    }
}

/// How the weights are stored in `model.bpk`. Loading always gives an `f32` model.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// Every tensor in `f32`, as trained.
    #[default]
    F32,
    /// Convolution weights and biases in `f16` (half the file), BatchNorm in `f32` (its
    /// running variance underflows in `f16`): burn-store's `HalfPrecisionAdapter`.
    F16,
}

impl Precision {
    fn is_f32(&self) -> bool {
        *self == Precision::F32
    }
}

impl std::fmt::Display for Precision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Precision::F32 => "f32",
            Precision::F16 => "f16",
        })
    }
}

impl std::str::FromStr for Precision {
    type Err = String;

    /// `f32` or `f16`.
    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "f32" => Ok(Precision::F32),
            "f16" => Ok(Precision::F16),
            other => Err(format!("precision `{other}`: expected f32 or f16")),
        }
    }
}

/// The manifest of a checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Always [`FORMAT`].
    pub format: String,
    /// The architecture (rebuilds the model before loading weights).
    pub architecture: UnetConfig,
    /// The model's input as whoever feeds it records it (in gridnav the typed
    /// `gridnav_policies::InputSpec`: layers, scaling of `M_P` and `M_T`, what the computed
    /// layers are computed with). The model knows nothing of grids and does not read it.
    /// Absent in manifests written before it was recorded (then `input_scaling` is there).
    #[serde(default, skip_serializing_if = "serde_json::Value::is_null")]
    pub input: serde_json::Value,
    /// The older manifests' record of the input: the scaling of `M_P` and `M_T` alone
    /// (`{"path", "targets"}`); the layers then follow from `in_channels`. Not written any
    /// more.
    #[serde(default, skip_serializing_if = "serde_json::Value::is_null")]
    pub input_scaling: serde_json::Value,
    /// Where the weights came from.
    pub provenance: Provenance,
    /// Hex SHA-256 of `model.bpk`.
    pub weights_sha256: String,
    /// How `model.bpk` stores the weights (absent: `f32`).
    #[serde(default, skip_serializing_if = "Precision::is_f32")]
    pub precision: Precision,
}

fn io(path: &Path, e: impl std::fmt::Display) -> UnetError {
    UnetError::Io {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// Hex SHA-256 of some bytes.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// Saves `model` into the folder `dir` (created if needed), in `f32`. Returns the manifest
/// written.
pub fn save(
    model: &Unet,
    architecture: &UnetConfig,
    input: &impl Serialize,
    provenance: Provenance,
    dir: &Path,
) -> Result<Manifest, UnetError> {
    save_as(model, architecture, input, provenance, Precision::F32, dir)
}

/// Saves `model` into the folder `dir` (created if needed) with the weights stored in
/// `precision`. Returns the manifest written.
pub fn save_as(
    model: &Unet,
    architecture: &UnetConfig,
    input: &impl Serialize,
    provenance: Provenance,
    precision: Precision,
    dir: &Path,
) -> Result<Manifest, UnetError> {
    if model.is_folded() {
        return Err(UnetError::Folded);
    }
    // Through text rather than `to_value`, which widens an `f32` to its exact `f64`
    // (0.1 -> 0.10000000149011612): the manifest keeps the shortest form.
    let input = serde_json::to_string(input)
        .and_then(|text| serde_json::from_str::<serde_json::Value>(&text))
        .map_err(|e| UnetError::Format {
            path: dir.display().to_string(),
            reason: format!("cannot encode the model's input: {e}"),
        })?;
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let mut store = BurnpackStore::from_bytes(None);
    if precision == Precision::F16 {
        store = store.with_to_adapter(HalfPrecisionAdapter::new());
    }
    model.save_into(&mut store).map_err(|e| UnetError::Format {
        path: dir.display().to_string(),
        reason: format!("cannot encode the weights: {e}"),
    })?;
    let bytes = store.get_bytes().map_err(|e| UnetError::Format {
        path: dir.display().to_string(),
        reason: format!("cannot encode the weights: {e}"),
    })?;
    let manifest = Manifest {
        format: FORMAT.into(),
        architecture: architecture.clone(),
        input,
        input_scaling: serde_json::Value::Null,
        provenance,
        weights_sha256: sha256_hex(&bytes),
        precision,
    };
    gridnav_files::write_atomic(&dir.join(WEIGHTS_FILE), &bytes)?;
    let json = serde_json::to_string_pretty(&manifest).expect("a manifest serialises");
    gridnav_files::write_atomic(&dir.join(MANIFEST_FILE), json.as_bytes())?;
    Ok(manifest)
}

/// The largest `in_channels` and `classes` a manifest may ask for: far above the six input
/// layers and one output of this project, far below what would exhaust memory when the
/// model is built (a hostile or damaged manifest must not allocate gigabytes).
pub const MAX_CHANNELS: usize = 256;

/// Reads the manifest of a checkpoint folder.
pub fn read_manifest(dir: &Path) -> Result<Manifest, UnetError> {
    let path = dir.join(MANIFEST_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| io(&path, e))?;
    parse_manifest(&text, &path.display().to_string())
}

/// Parses and checks a manifest's JSON text; `origin` names it in errors.
pub fn parse_manifest(text: &str, origin: &str) -> Result<Manifest, UnetError> {
    let bad = |reason: String| UnetError::Format {
        path: origin.to_owned(),
        reason,
    };
    let manifest: Manifest =
        serde_json::from_str(text).map_err(|e| bad(format!("not a gridnav checkpoint manifest: {e}")))?;
    if manifest.format != FORMAT {
        return Err(bad(format!("format `{}`, expected `{FORMAT}`", manifest.format)));
    }
    let a = &manifest.architecture;
    for (field, value) in [("in_channels", a.in_channels), ("classes", a.classes)] {
        if !(1..=MAX_CHANNELS).contains(&value) {
            return Err(bad(format!(
                "architecture.{field} = {value} is outside 1..={MAX_CHANNELS}"
            )));
        }
    }
    if let Some(c) = a.residual.filter(|&c| c >= a.in_channels) {
        return Err(bad(format!(
            "architecture.residual = {c} names no input channel (in_channels {})",
            a.in_channels
        )));
    }
    Ok(manifest)
}

/// Loads a checkpoint folder onto `device`: the manifest, a hash check of the weights, the
/// model built from the manifest's architecture, then every tensor.
pub fn load(dir: &Path, device: &Device) -> Result<(Unet, Manifest), UnetError> {
    let manifest = read_manifest(dir)?;
    let path = dir.join(WEIGHTS_FILE);
    let bytes = std::fs::read(&path).map_err(|e| io(&path, e))?;
    let hash = sha256_hex(&bytes);
    if hash != manifest.weights_sha256 {
        return Err(UnetError::Format {
            path: path.display().to_string(),
            reason: format!(
                "SHA-256 {hash} does not match the manifest's {} (corrupt or replaced file)",
                manifest.weights_sha256
            ),
        });
    }
    let mut model = manifest.architecture.init(device);
    decode_into(&mut model, bytes, &path.display().to_string())?;
    Ok((model, manifest))
}

/// Decodes burnpack weight bytes (a checkpoint's `model.bpk`, `f32` or [`Precision::F16`])
/// into `model`, whose architecture must match them; `origin` names them in errors.
pub fn decode_into(model: &mut Unet, bytes: Vec<u8>, origin: &str) -> Result<(), UnetError> {
    let mut store = BurnpackStore::from_bytes(Some(Bytes::from_bytes_vec(bytes)))
        .with_from_adapter(FloatCastAdapter::to(burn::tensor::DType::F32));
    let result = model.load_from(&mut store).map_err(|e| UnetError::Format {
        path: origin.to_owned(),
        reason: format!("cannot decode the weights: {e}"),
    })?;
    if let Some(e) = result.errors.first() {
        return Err(UnetError::Weights {
            path: origin.to_owned(),
            tensor: "?".into(),
            reason: e.to_string(),
        });
    }
    if let Some((name, _)) = result.missing.first() {
        return Err(UnetError::Weights {
            path: origin.to_owned(),
            tensor: name.clone(),
            reason: "is missing".into(),
        });
    }
    Ok(())
}
