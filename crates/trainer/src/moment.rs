//! One moment of a teacher's episode as a trained model sees it (paper Figs. 10-11): the
//! input layers, the teacher's destination map `D'` and the model's prediction, made as the
//! label stream makes its samples: a moment of the episode of the teacher whose labels the
//! model learned (its manifest's `generator.teacher`; weighted theta = 1 where none is
//! recorded), with the input the model reads (its manifest's input spec).

use crate::loss::sample_rmse;
use crate::predictor::UnetPredictor;
use gridnav_env::{Pos, Scenario};
use gridnav_generator::{GeneratorConfig, Sample};
use gridnav_policies::{
    InputSpec, InputWriter, MentalMap, Policy, Predictor, RunError, Runner, Teacher, TeacherSpec,
};
use gridnav_unet::burn::prelude::Device;
use gridnav_unet::checkpoint::Manifest;
use std::path::Path;

/// Why a moment cannot be shown.
#[derive(Debug, thiserror::Error)]
pub enum MomentError {
    /// The checkpoint does not load.
    #[error(transparent)]
    Model(#[from] gridnav_unet::UnetError),
    /// The episode ends before the step asked for.
    #[error("the episode of seed {seed} ends after {steps} steps; choose a step below {steps}")]
    Ended {
        /// The episode.
        seed: u64,
        /// Its length.
        steps: usize,
    },
    /// The episode cannot be run (a bad scenario).
    #[error(transparent)]
    Run(RunError),
    /// The model failed to predict.
    #[error("the U-Net failed: {0}")]
    Predict(gridnav_policies::PredictError),
}

/// A moment of an episode, a model's view of it and its error.
pub struct Moment {
    /// The grid's rows and columns.
    pub grid: (usize, usize),
    /// The model's input.
    pub input: InputSpec,
    /// The training sample of this moment: input `[C, rows, cols]`, `D'` and the loss mask,
    /// each `[rows, cols]`.
    pub sample: Sample,
    /// The model's prediction, `[rows, cols]`.
    pub prediction: Vec<f32>,
    /// `|P - D'|` on the observed cells, 0 elsewhere, `[rows, cols]`.
    pub error: Vec<f32>,
    /// The masked RMSE of the prediction (the training loss of this sample).
    pub rmse: f32,
    /// The agent's cell.
    pub agent: Pos,
    /// The checkpoint's manifest (its training steps, for a title).
    pub manifest: Manifest,
}

/// The moment after `step` steps of the teacher's episode `seed` on `scenario`, seen by the
/// model in the checkpoint folder `checkpoint` on `device`.
pub fn moment(
    checkpoint: &Path,
    scenario: Scenario,
    seed: u64,
    step: usize,
    device: &Device,
) -> Result<Moment, MomentError> {
    let grid = (scenario.rows, scenario.cols);
    let (mut predictor, manifest) = UnetPredictor::load(checkpoint, device)?;
    let input = predictor.input_spec();
    // The teacher of the model's labels, as the configuration its manifest records names it
    // (the paper's where none is recorded).
    let generator: Option<GeneratorConfig> =
        serde_json::from_value(manifest.provenance.details["config"]["generator"].clone()).ok();
    let teacher = generator
        .map_or_else(TeacherSpec::default, |g| g.teacher)
        .build(&scenario.detection);
    let mut observed = Observed {
        teacher,
        writer: InputWriter::of(&input),
    };
    let mut runner = Runner::new(scenario).map_err(|e| MomentError::Run(e.into()))?;
    match runner.run_to(&mut observed, seed, step) {
        Err(RunError::Ended { steps, .. }) => return Err(MomentError::Ended { seed, steps }),
        other => other.map_err(MomentError::Run)?,
    }
    let map = runner.map();
    // This moment's training sample (SPEC 8), made as the label stream makes it.
    observed.writer.observe(map);
    let mut sample = gridnav_generator::label(map, observed.teacher.as_mut(), input.scaling);
    gridnav_generator::write_layers(&mut observed.writer, map, &mut sample);
    let mut prediction = vec![0.0; grid.0 * grid.1];
    predictor
        .predict(&sample.input, 1, grid.0, grid.1, &mut prediction)
        .map_err(MomentError::Predict)?;
    let rmse = sample_rmse(&prediction, &sample, grid.0, grid.1);
    let error = (prediction.iter().zip(&sample.target).zip(map.occupancy()))
        .map(|((p, t), &observed)| if observed != 0.0 { (p - t).abs() } else { 0.0 })
        .collect();
    Ok(Moment {
        grid,
        input,
        agent: map.agent(),
        sample,
        prediction,
        error,
        rmse,
        manifest,
    })
}

/// The teacher whose episode is shown, with the input writer taking in every step it sees
/// (the standing layer `C_T` accumulates over the episode, as in the label stream).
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
        self.writer.reset(episode_seed);
    }

    fn act(&mut self, map: &MentalMap) -> gridnav_env::Action {
        self.writer.observe(map);
        self.teacher.act(map)
    }
}
