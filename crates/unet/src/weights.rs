//! PyTorch-compatible weights: reading and writing smp `state_dict` safetensors files.
//!
//! Parameter names come from the module tree itself (see [`crate::layers::SeqLayer`]);
//! burn-store's PyTorch adapters rename BatchNorm `weight`/`bias` to `gamma`/`beta` and
//! back. Every tensor is checked before anything is applied, so a wrong file leaves the model
//! untouched and the error names the first offending tensor.

use crate::error::UnetError;
use crate::model::Unet;
use burn_store::burn_pack::{Bytes, DType, Tensor as PackTensor};
use burn_store::{BurnToPyTorchAdapter, ModuleSnapshot, PyTorchToBurnAdapter};
use safetensors::{Dtype, SafeTensors, View};
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;

/// Suffix of the BatchNorm step counters PyTorch keeps (int64 scalars, no burn counterpart).
pub const NUM_BATCHES_TRACKED: &str = "num_batches_tracked";

/// One named tensor as little-endian bytes: `(name, shape, bytes)`.
pub type NamedBytes = (String, Vec<usize>, Vec<u8>);

/// PyTorch's BatchNorm step counters by full tensor name (`...bn1.num_batches_tracked`).
pub type BatchCounts = BTreeMap<String, i64>;

/// f32 tensors by name: `name -> (shape, values)`.
pub type F32Tensors = BTreeMap<String, (Vec<usize>, Vec<f32>)>;

/// Name, shape and little-endian f32 bytes of every parameter and buffer of `model`, with
/// smp's names.
pub fn state_dict(model: &Unet) -> Result<Vec<NamedBytes>, UnetError> {
    if model.is_folded() {
        return Err(UnetError::Folded);
    }
    model
        .collect(None, Some(Box::new(BurnToPyTorchAdapter)), true)
        .into_iter()
        .map(|t| {
            let bytes = t.to_bytes().map_err(|e| UnetError::Weights {
                path: "<model>".into(),
                tensor: t.name.clone(),
                reason: format!("cannot read back: {e}"),
            })?;
            Ok((t.name.clone(), t.shape.to_vec(), bytes.to_vec()))
        })
        .collect()
}

/// Name and shape of every parameter and buffer of `model`, with smp's names (no data copied).
pub fn state_dict_shapes(model: &Unet) -> Vec<(String, Vec<usize>)> {
    model
        .collect(None, Some(Box::new(BurnToPyTorchAdapter)), true)
        .into_iter()
        .map(|t| (t.name.clone(), t.shape.to_vec()))
        .collect()
}

/// Reads a safetensors file, mapping failures to one clear error.
fn read_file(path: &Path) -> Result<Vec<u8>, UnetError> {
    std::fs::read(path).map_err(|e| UnetError::Io {
        path: path.display().to_string(),
        reason: e.to_string(),
    })
}

fn parse<'a>(path: &Path, bytes: &'a [u8]) -> Result<SafeTensors<'a>, UnetError> {
    SafeTensors::deserialize(bytes).map_err(|e| UnetError::Format {
        path: path.display().to_string(),
        reason: format!("not a readable safetensors file (truncated?): {e}"),
    })
}

/// Loads an smp `state_dict` into `model`. Every tensor of the model must be in the file with
/// the same shape as f32; the file may add `num_batches_tracked` counters and nothing else.
pub fn load_smp(model: Unet, path: &Path) -> Result<Unet, UnetError> {
    load_smp_counted(model, path).map(|(model, _)| model)
}

/// [`load_smp`], also returning the file's `num_batches_tracked` counters (int64 scalars of
/// the model's BatchNorms), so that an export can write them back unchanged.
pub fn load_smp_counted(model: Unet, path: &Path) -> Result<(Unet, BatchCounts), UnetError> {
    let bytes = read_file(path)?;
    let mut model = model;
    let counts = load_smp_into(&mut model, &bytes, &path.display().to_string())?;
    Ok((model, counts))
}

/// [`load_smp_counted`] on a file's bytes (`origin` names it in errors), into `model`; a
/// file that fails any check leaves `model` untouched.
pub fn load_smp_into(model: &mut Unet, bytes: &[u8], origin: &str) -> Result<BatchCounts, UnetError> {
    let file = parse(Path::new(origin), bytes)?;
    let p = origin.to_owned();
    let bad = |tensor: &str, reason: String| UnetError::Weights {
        path: p.clone(),
        tensor: tensor.to_owned(),
        reason,
    };
    let expected: BTreeMap<String, Vec<usize>> = state_dict_shapes(model).into_iter().collect();
    let mut names: Vec<String> = file.names().into_iter().map(str::to_owned).collect();
    names.sort();
    let mut counts = BatchCounts::new();
    for name in &names {
        if let Some(prefix) = name.strip_suffix(NUM_BATCHES_TRACKED) {
            if !expected.contains_key(&format!("{prefix}running_mean")) {
                return Err(bad(name, "counts a BatchNorm this model does not have".into()));
            }
            let view = file
                .tensor(name)
                .map_err(|e| bad(name, format!("cannot be read: {e}")))?;
            let value = match (view.dtype(), view.data()) {
                (Dtype::I64, data) if data.len() == 8 && view.shape().iter().product::<usize>() == 1 => {
                    i64::from_le_bytes(data.try_into().expect("8 bytes"))
                }
                (dtype, _) => {
                    return Err(bad(
                        name,
                        format!(
                            "is {dtype:?} of shape {:?}, an int64 scalar expected",
                            view.shape()
                        ),
                    ));
                }
            };
            counts.insert(name.clone(), value);
        } else if !expected.contains_key(name) {
            return Err(bad(
                name,
                "is not a tensor of this model (another architecture?)".into(),
            ));
        }
    }
    let mut tensors = Vec::with_capacity(expected.len());
    for (name, shape) in &expected {
        let view = file
            .tensor(name)
            .map_err(|_| bad(name, "is missing from the file".into()))?;
        if view.dtype() != Dtype::F32 {
            return Err(bad(
                name,
                format!("is {:?} in the file, f32 expected", view.dtype()),
            ));
        }
        if view.shape() != shape.as_slice() {
            return Err(bad(
                name,
                format!("has shape {:?} in the file, {:?} expected", view.shape(), shape),
            ));
        }
        tensors.push(PackTensor::new(
            name.clone(),
            DType::F32,
            shape.clone(),
            None,
            Bytes::from_bytes_vec(view.data().to_vec()),
        ));
    }
    let result = model.apply(tensors, None, Some(Box::new(PyTorchToBurnAdapter)), true);
    if let Some(e) = result.errors.first() {
        return Err(bad("?", format!("could not be applied: {e}")));
    }
    if let Some((name, _)) = result.missing.first() {
        return Err(bad(name, "was not found when applying the file".into()));
    }
    Ok(counts)
}

/// A tensor for the safetensors writer.
pub(crate) struct Raw {
    pub(crate) dtype: Dtype,
    pub(crate) shape: Vec<usize>,
    pub(crate) data: Vec<u8>,
}

impl View for &Raw {
    fn dtype(&self) -> Dtype {
        self.dtype
    }
    fn shape(&self) -> &[usize] {
        &self.shape
    }
    fn data(&self) -> Cow<'_, [u8]> {
        Cow::Borrowed(&self.data)
    }
    fn data_len(&self) -> usize {
        self.data.len()
    }
}

/// The `num_batches_tracked` tensor names of the model's BatchNorms, in smp's naming.
pub fn batch_count_names(model: &Unet) -> Vec<String> {
    state_dict_shapes(model)
        .into_iter()
        .filter_map(|(name, _)| {
            name.strip_suffix("running_mean")
                .map(|prefix| format!("{prefix}{NUM_BATCHES_TRACKED}"))
        })
        .collect()
}

/// The model as smp `state_dict` safetensors bytes, with each BatchNorm's
/// `num_batches_tracked` taken from `batches_tracked` (0 for one it does not name), so that
/// PyTorch loads it with `load_state_dict(..., strict=True)`.
pub fn smp_bytes(
    model: &Unet,
    batches_tracked: &BatchCounts,
    metadata: BTreeMap<String, String>,
) -> Result<Vec<u8>, UnetError> {
    let mut raw: BTreeMap<String, Raw> = BTreeMap::new();
    for (name, shape, data) in state_dict(model)? {
        if let Some(prefix) = name.strip_suffix("running_mean") {
            let counter = format!("{prefix}{NUM_BATCHES_TRACKED}");
            let count = batches_tracked.get(&counter).copied().unwrap_or(0);
            raw.insert(
                counter,
                Raw {
                    dtype: Dtype::I64,
                    shape: vec![],
                    data: count.to_le_bytes().to_vec(),
                },
            );
        }
        raw.insert(
            name,
            Raw {
                dtype: Dtype::F32,
                shape,
                data,
            },
        );
    }
    let metadata = if metadata.is_empty() {
        None
    } else {
        Some(metadata.into_iter().collect())
    };
    let format = |reason: String| UnetError::Format {
        path: "<model>".into(),
        reason,
    };
    let bytes = safetensors::serialize(raw.iter().map(|(k, v)| (k.as_str(), v)), metadata)
        .map_err(|e| format(format!("cannot serialise: {e}")))?;
    sorted_header(bytes).map_err(format)
}

/// Safetensors bytes with the JSON header's keys in sorted order: `safetensors` writes the
/// metadata from a `HashMap`, whose order changes from process to process, so the same model
/// would give different files. The data, and so every offset, stays as it is; the header is
/// padded with spaces to a multiple of 8 bytes, as the format asks.
fn sorted_header(bytes: Vec<u8>) -> Result<Vec<u8>, String> {
    let n = bytes
        .get(..8)
        .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")) as usize)
        .filter(|&n| bytes.len() >= 8 + n)
        .ok_or("a truncated safetensors header")?;
    let bad = |e: serde_json::Error| format!("a bad safetensors header: {e}");
    let mut header: BTreeMap<String, serde_json::Value> =
        serde_json::from_slice(&bytes[8..8 + n]).map_err(bad)?;
    if let Some(meta) = header.get_mut("__metadata__") {
        let sorted: BTreeMap<String, String> = serde_json::from_value(meta.take()).map_err(bad)?;
        *meta = serde_json::to_value(sorted).map_err(bad)?;
    }
    let mut text = serde_json::to_vec(&header).map_err(bad)?;
    text.resize(text.len().next_multiple_of(8), b' ');
    let mut out = Vec::with_capacity(8 + text.len() + bytes.len() - 8 - n);
    out.extend_from_slice(&(text.len() as u64).to_le_bytes());
    out.extend_from_slice(&text);
    out.extend_from_slice(&bytes[8 + n..]);
    Ok(out)
}

/// Reads every f32 tensor of a safetensors file: name to (shape, values).
pub fn read_f32_tensors(path: &Path) -> Result<F32Tensors, UnetError> {
    let bytes = read_file(path)?;
    let file = parse(path, &bytes)?;
    let mut out = BTreeMap::new();
    for (name, view) in file.tensors() {
        if view.dtype() != Dtype::F32 {
            continue;
        }
        let values = view
            .data()
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        out.insert(name, (view.shape().to_vec(), values));
    }
    Ok(out)
}

/// Serialises f32 tensors (name to shape and values) as safetensors bytes.
pub fn f32_tensors_bytes(tensors: &F32Tensors) -> Result<Vec<u8>, UnetError> {
    let raw: BTreeMap<&str, Raw> = tensors
        .iter()
        .map(|(k, (shape, values))| {
            (
                k.as_str(),
                Raw {
                    dtype: Dtype::F32,
                    shape: shape.clone(),
                    data: values.iter().flat_map(|v| v.to_le_bytes()).collect(),
                },
            )
        })
        .collect();
    safetensors::serialize(raw.iter().map(|(k, v)| (*k, v)), None).map_err(|e| UnetError::Format {
        path: "<tensors>".into(),
        reason: format!("cannot serialise: {e}"),
    })
}
