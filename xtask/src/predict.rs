//! `cargo xtask predict`: what the U-Net makes of one moment of an episode (Figs. 10-11) —
//! the input layers, the teacher's destination map `D'` and the prediction side by side. A
//! model of the paper's six layers is shown on a moment of weighted theta = 1's episode; a
//! model of the seven evidence layers on a moment of its own teacher's, `bayes:COST`.

use crate::util;
use anyhow::{Result, bail};
use gridnav_generator::GeneratorConfig;
use gridnav_policies::input::EVIDENCE_LAYER;
use gridnav_policies::{
    INPUT_LAYERS, InputLayers, InputWriter, MentalMap, Policy, Predictor, RunError, Runner, Teacher, Weighted,
};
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
    /// The step of the teacher's episode to show (weighted theta = 1's; for a model of the
    /// evidence layers, `bayes:COST`'s with the cost it was trained on).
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
    let layers = predictor.input_layers();
    let teacher = match layers {
        InputLayers::Paper => Box::new(Weighted::new(1.0)) as Box<dyn Teacher + Send>,
        // The label stream's own teacher, from the configuration its manifest records (an
        // evidence model's labels are `bayes:COST`'s; 3 where no cost is recorded).
        InputLayers::Evidence => {
            let mut generator: GeneratorConfig =
                serde_json::from_value(manifest.provenance.details["config"]["generator"].clone())
                    .unwrap_or_default();
            generator.bayes.get_or_insert(3.0);
            generator.teacher()
        }
    };
    let mut observed = Observed {
        teacher,
        writer: InputWriter::with_detection(layers, scenario.detection.clone()),
    };
    let mut runner = Runner::new(scenario)?;
    match runner.run_to(&mut observed, args.seed, args.step) {
        Err(RunError::Ended { steps, .. }) => bail!(
            "the episode of seed {} ends after {steps} steps; choose --step < {steps}",
            args.seed
        ),
        other => other?,
    }
    let map = runner.map();
    let n = rows * cols;
    // This moment's training sample (SPEC 8), made as the label stream makes it.
    observed.writer.observe(map);
    let mut sample = gridnav_generator::label(map, observed.teacher.as_mut(), predictor.input_scaling());
    gridnav_generator::write_layers(&observed.writer, map, &mut sample, predictor.input_scaling());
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
        .chain((layers == InputLayers::Evidence).then_some(&EVIDENCE_LAYER))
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

/// The teacher whose episode is shown, with the input writer taking in every step it sees
/// (the evidence layer accumulates over the episode, as in the label stream).
struct Observed {
    teacher: Box<dyn Teacher + Send>,
    writer: InputWriter,
}

impl Policy for Observed {
    fn name(&self) -> String {
        self.teacher.name()
    }

    fn reset(&mut self, episode_seed: u64) {
        self.teacher.reset(episode_seed);
        self.writer.reset();
    }

    fn act(&mut self, map: &MentalMap) -> gridnav_env::Action {
        self.writer.observe(map);
        self.teacher.act(map)
    }
}
