//! The U-Net as the NN policy's [`Predictor`]: eval mode, no autodiff, batched.

use gridnav_policies::{InputLayers, InputScaling, PredictError, Predictor};
use gridnav_unet::Unet;
use gridnav_unet::burn::prelude::*;
use gridnav_unet::burn::tensor::TensorData;
use gridnav_unet::checkpoint::{self, Manifest};
use std::path::Path;

/// The input scaling a checkpoint's model was trained with (its manifest's
/// `input_scaling`), or why it cannot be read.
pub fn input_scaling(manifest: &Manifest) -> Result<InputScaling, String> {
    serde_json::from_value(manifest.input_scaling.clone())
        .map_err(|e| format!("`input_scaling` is not {{\"path\", \"targets\"}}: {e}"))
}

/// A trained U-Net answering prediction requests.
pub struct UnetPredictor {
    model: Unet,
    device: Device,
    scaling: InputScaling,
    layers: InputLayers,
    name: String,
}

impl UnetPredictor {
    /// Loads a checkpoint folder onto `device` (a plain device: eval-mode BatchNorm), with
    /// the BatchNorms folded into the convolutions (`Unet::fold_batch_norm`: the same
    /// function, measured 6% faster per sample at batch 4 and no slower at 32).
    pub fn load(dir: &Path, device: &Device) -> Result<(Self, Manifest), gridnav_unet::UnetError> {
        let (model, manifest) = checkpoint::load(dir, device)?;
        let scaling = input_scaling(&manifest).map_err(|reason| gridnav_unet::UnetError::Format {
            path: dir.join(checkpoint::MANIFEST_FILE).display().to_string(),
            reason,
        })?;
        let predictor =
            Self::from_model(model, scaling, device).map_err(|reason| gridnav_unet::UnetError::Format {
                path: dir.join(checkpoint::MANIFEST_FILE).display().to_string(),
                reason,
            })?;
        Ok((predictor, manifest))
    }

    /// The predictor of a model in memory (eval mode on the plain `device`, BatchNorm folded
    /// as in [`UnetPredictor::load`]) that expects inputs scaled by `scaling`: how the trainer
    /// rolls out the policy of the weights it is training. Its input layers follow from the
    /// model's input channels (6 the paper's, 7 with evidence); others are refused.
    pub fn from_model(model: Unet, scaling: InputScaling, device: &Device) -> Result<Self, String> {
        let channels = model.in_channels();
        let layers = InputLayers::for_channels(channels).ok_or_else(|| {
            format!("a model of {channels} input channels: gridnav feeds 6 (the paper's layers) or 7 (with evidence)")
        })?;
        Ok(Self {
            model: model.fold_batch_norm(),
            device: device.clone(),
            scaling,
            layers,
            name: "nn".into(),
        })
    }
}

impl Predictor for UnetPredictor {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn input_scaling(&self) -> InputScaling {
        self.scaling
    }

    fn input_layers(&self) -> InputLayers {
        self.layers
    }

    fn predict(
        &mut self,
        inputs: &[f32],
        batch: usize,
        rows: usize,
        cols: usize,
        out: &mut [f32],
    ) -> Result<(), PredictError> {
        let shape = [batch, self.layers.channels(), rows, cols];
        if inputs.len() != shape.iter().product::<usize>() {
            return Err(format!(
                "{} input values for a {batch} x {} x {rows} x {cols} batch (the model reads the {} layers)",
                inputs.len(),
                self.layers.channels(),
                self.layers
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
