//! `cargo xtask predict`: what the U-Net makes of one moment of an episode (Figs. 10-11) —
//! the input layers, the teacher's destination map `D'` and the prediction side by side, on
//! a moment of the episode of the teacher whose labels the model learned.

use crate::util;
use anyhow::Result;
use gridnav_render::{PredictionView, prediction_picture};
use gridnav_trainer::{MomentError, moment};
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
    /// The step of the teacher's episode to show (weighted theta = 1's; for a model of the
    /// standing layers, `bayes:COST`'s with the cost it was trained on).
    #[arg(long, default_value_t = 20)]
    step: usize,
    /// Output PNG.
    #[arg(long, default_value = "results/predict/pred.png")]
    out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    util::require_extension(&args.out, &["png"])?;
    let scenario = util::scenario(&args.scenario)?;
    let m =
        moment(&args.checkpoint, scenario, args.seed, args.step, &Device::flex()).map_err(|e| match e {
            MomentError::Ended { .. } => anyhow::anyhow!("--step {}: {e}", args.step),
            e => e.into(),
        })?;
    let (rows, cols) = m.grid;
    let n = rows * cols;
    let input = &m.sample.input;
    let names = m.input.layer_names();
    let inputs: Vec<(&str, &[f32])> = names
        .iter()
        .enumerate()
        .map(|(k, name)| (name.as_str(), &input[k * n..(k + 1) * n]))
        .collect();
    let title = format!(
        "seed {} step {} · checkpoint {} ({} training steps) · masked RMSE {:.4}",
        args.seed,
        args.step,
        args.checkpoint.display(),
        m.manifest.provenance.steps,
        m.rmse
    );
    // Where the input is settled (the level gate), the NN policy acts on the teacher layer.
    let p_title = match m.input.settled(input) {
        Some(_) => "U-Net P (settled: the policy uses the teacher layer)",
        None => "U-Net prediction P",
    };
    let view = PredictionView {
        title: &title,
        rows,
        cols,
        inputs: &inputs,
        maps: &[
            ("teacher's D' (Eq. 7)", &m.sample.target),
            (p_title, &m.prediction),
            ("|P - D'| on the mask", &m.error),
        ],
        agent: m.agent,
    };
    prediction_picture(&args.out, &view)?;
    println!("wrote {} (masked RMSE {:.4})", args.out.display(), m.rmse);
    Ok(())
}
