//! The U-Net as the NN policy's [`Predictor`]: eval mode, no autodiff, batched.

use gridnav_policies::{InputScaling, InputSpec, PredictError, Predictor};
use gridnav_unet::Unet;
use gridnav_unet::burn::prelude::*;
use gridnav_unet::burn::tensor::TensorData;
use gridnav_unet::checkpoint::{self, Manifest};
use std::path::Path;

/// The input a checkpoint's model was trained on: its manifest's `input` block, or for a
/// manifest written before that was recorded, the layers its input channels imply (6 the
/// paper's, 7 with `C_T` on the built-in detection curves) scaled by its `input_scaling`.
/// An error says why neither can be read.
pub fn input_spec(manifest: &Manifest) -> Result<InputSpec, String> {
    let spec = if manifest.input.is_null() {
        let scaling: InputScaling = serde_json::from_value(manifest.input_scaling.clone())
            .map_err(|e| format!("`input_scaling` is not {{\"path\", \"targets\"}}: {e}"))?;
        let channels = manifest.architecture.in_channels;
        InputSpec::for_channels(channels, scaling).ok_or_else(|| {
            format!("a model of {channels} input channels and no `input` block: 6 (the paper's layers) or 7 (with evidence)")
        })?
    } else {
        serde_json::from_value(manifest.input.clone()).map_err(|e| format!("`input`: {e}"))?
    };
    spec.check_level_gate()?;
    let channels = manifest.architecture.in_channels;
    if spec.channels() != channels {
        return Err(format!(
            "`input` has {} layers ({}) for a model of {channels} input channels",
            spec.channels(),
            spec.describe()
        ));
    }
    Ok(spec)
}

/// A trained U-Net answering prediction requests.
pub struct UnetPredictor {
    model: Unet,
    device: Device,
    input: InputSpec,
    name: String,
}

impl UnetPredictor {
    /// Loads a checkpoint folder onto `device` (a plain device: eval-mode BatchNorm), with
    /// the BatchNorms folded into the convolutions (`Unet::fold_batch_norm`: the same
    /// function, measured 6% faster per sample at batch 4 and no slower at 32).
    pub fn load(dir: &Path, device: &Device) -> Result<(Self, Manifest), gridnav_unet::UnetError> {
        let (model, manifest) = checkpoint::load(dir, device)?;
        let input = input_spec(&manifest).map_err(|reason| gridnav_unet::UnetError::Format {
            path: dir.join(checkpoint::MANIFEST_FILE).display().to_string(),
            reason,
        })?;
        let predictor =
            Self::from_model(model, input, device).map_err(|reason| gridnav_unet::UnetError::Format {
                path: dir.join(checkpoint::MANIFEST_FILE).display().to_string(),
                reason,
            })?;
        Ok((predictor, manifest))
    }

    /// The predictor of a model in memory (eval mode on the plain `device`, BatchNorm folded
    /// as in [`UnetPredictor::load`]) fed `input`: how the trainer rolls out the policy of the
    /// weights it is training. Refused where `input` has another number of layers than the
    /// model has input channels.
    pub fn from_model(model: Unet, input: InputSpec, device: &Device) -> Result<Self, String> {
        let channels = model.in_channels();
        if input.channels() != channels {
            return Err(format!(
                "a model of {channels} input channels fed {} layers ({})",
                input.channels(),
                input.describe()
            ));
        }
        Ok(Self {
            model: model.fold_batch_norm(),
            device: device.clone(),
            input,
            name: "nn".into(),
        })
    }
}

impl Predictor for UnetPredictor {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn input_spec(&self) -> InputSpec {
        self.input.clone()
    }

    fn predict(
        &mut self,
        inputs: &[f32],
        batch: usize,
        rows: usize,
        cols: usize,
        out: &mut [f32],
    ) -> Result<(), PredictError> {
        let shape = [batch, self.input.channels(), rows, cols];
        if inputs.len() != shape.iter().product::<usize>() {
            return Err(format!(
                "{} input values for a {batch} x {} x {rows} x {cols} batch (the model reads the {} layers)",
                inputs.len(),
                self.input.channels(),
                self.input.describe()
            )
            .into());
        }
        let x = Tensor::<4>::from_data(TensorData::new(inputs.to_vec(), shape), &self.device);
        let y = self.model.try_forward(x)?.into_data();
        let values = y
            .try_to_vec::<f32>()
            .map_err(|e| format!("cannot read the U-Net's output back: {e:?}"))?;
        if values.len() != out.len() {
            return Err(format!(
                "the U-Net returned {} values for a {batch} x {rows} x {cols} batch",
                values.len()
            )
            .into());
        }
        out.copy_from_slice(&values);
        Ok(())
    }
}
