//! `cargo xtask predict`: what the U-Net makes of one moment of an episode (Figs. 10-11) —
//! the six input layers, the teacher's destination map `D'` and the prediction side by side.

use crate::util;
use anyhow::{Result, bail};
use gridnav_policies::{INPUT_LAYERS, InputLayers, Predictor, RunError, Runner, Weighted};
use gridnav_render::prediction::{PredictionView, prediction_picture};
use gridnav_trainer::UnetPredictor;
use gridnav_trainer::loss::sample_rmse;
use gridnav_unet::burn::prelude::*;
use std::path::PathBuf;

/// Arguments of `predict`.
#[derive(clap::Args)]
pub struct Args {
    /// A U-Net checkpoint folder.
    #[arg(long)]
    checkpoint: PathBuf,
    /// Built-in scenario or a scenario file.
    #[arg(long, default_value = "detection")]
    scenario: String,
    /// Episode seed.
    #[arg(long, default_value_t = 2000)]
    seed: u64,
    /// The step of the teacher's (weighted theta = 1) episode to show.
    #[arg(long, default_value_t = 20)]
    step: usize,
    /// Output PNG.
    #[arg(long, default_value = "results/predict/pred.png")]
    out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    util::require_extension(&args.out, &["png"])?;
    let scenario = util::scenario(&args.scenario)?;
    let (rows, cols) = (scenario.rows, scenario.cols);
    let (mut predictor, manifest) = UnetPredictor::load(&args.checkpoint, &Device::flex())?;
    if predictor.input_layers() != InputLayers::Paper {
        bail!(
            "{} reads the {} input layers; `predict` shows theta = 1's samples of the paper's six (run it with `eval` or `run`)",
            args.checkpoint.display(),
            predictor.input_layers()
        );
    }
    let mut runner = Runner::new(scenario)?;
    let mut teacher = Weighted::new(1.0);
    match runner.run_to(&mut teacher, args.seed, args.step) {
        Err(RunError::Ended { steps, .. }) => bail!(
            "the episode of seed {} ends after {steps} steps; choose --step < {steps}",
            args.seed
        ),
        other => other?,
    }
    let map = runner.map();
    let n = rows * cols;
    // This moment's training sample (SPEC 8), made as the label stream makes it.
    let sample = gridnav_generator::label(map, &mut teacher, predictor.input_scaling());
    let mut prediction = vec![0.0; n];
    predictor
        .predict(&sample.input, 1, rows, cols, &mut prediction)
        .map_err(|e| anyhow::anyhow!("the U-Net failed: {e}"))?;
    let rmse = sample_rmse(&prediction, &sample, rows, cols);
    let (input, target) = (&sample.input, &sample.target);
    let diff: Vec<f32> = (0..n)
        .map(|i| {
            if map.occupancy()[i] != 0.0 {
                (prediction[i] - target[i]).abs()
            } else {
                0.0
            }
        })
        .collect();
    let inputs: Vec<(&str, &[f32])> = INPUT_LAYERS
        .iter()
        .enumerate()
        .map(|(k, name)| (*name, &input[k * n..(k + 1) * n]))
        .collect();
    let title = format!(
        "seed {} step {} · checkpoint {} ({} training steps) · masked RMSE {rmse:.4}",
        args.seed,
        args.step,
        args.checkpoint.display(),
        manifest.provenance.steps
    );
    let view = PredictionView {
        title: &title,
        rows,
        cols,
        inputs: &inputs,
        maps: &[
            ("teacher's D' (Eq. 7)", target),
            ("U-Net prediction P", &prediction),
            ("|P - D'| on the mask", &diff),
        ],
        agent: map.agent(),
    };
    prediction_picture(&args.out, &view)?;
    println!("wrote {} (masked RMSE {rmse:.4})", args.out.display());
    Ok(())
}
