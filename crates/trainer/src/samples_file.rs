//! A fixed set of labelled samples as one safetensors file (`cargo xtask generate`), for
//! inspecting the label stream or training elsewhere: `input [N, C, H, W]` (`C` = 6, 7
//! with `input_layers = "standing"`, one more with an `input_teacher`), `target
//! [N, 1, H, W]` (`D'`, Eq. 7) and `mask [N, 1, H, W]`, all f32.

use crate::TrainError;
use gridnav_generator::{Generator, GeneratorConfig};
use gridnav_unet::weights::{F32Tensors, f32_tensors_bytes};
use std::path::Path;

/// Writes the first `n` samples of the label stream `config` to `out` (whole or not at all).
/// Returns the stream's rate in samples per second.
pub fn write_samples(config: &GeneratorConfig, n: usize, out: &Path) -> Result<f64, TrainError> {
    if n == 0 {
        return Err(TrainError::Request(
            "a sample file needs at least 1 sample".into(),
        ));
    }
    let (rows, cols) = (config.scenario.rows, config.scenario.cols);
    let mut generator = Generator::start(config)?;
    let (mut input, mut target, mut mask) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..n {
        let s = generator.next_sample()?;
        input.extend(s.input);
        target.extend(s.target);
        mask.extend(s.mask);
    }
    let mut tensors = F32Tensors::new();
    let channels = config.input_spec().channels();
    tensors.insert("input".into(), (vec![n, channels, rows, cols], input));
    tensors.insert("target".into(), (vec![n, 1, rows, cols], target));
    tensors.insert("mask".into(), (vec![n, 1, rows, cols], mask));
    crate::model_files::write_file(out, &f32_tensors_bytes(&tensors)?)?;
    Ok(generator.throughput())
}
