//! The NN policy's part of an evaluation: a trained checkpoint driving every episode of one or
//! more controllers in one lockstep run (one U-Net batch per step), timed by batch size. The
//! rest of an evaluation is `gridnav_policies::evaluation`, which needs no model.

use crate::predictor::UnetPredictor;
use gridnav_env::Scenario;
use gridnav_policies::lockstep::run_lockstep_controllers;
use gridnav_policies::timed::TimedPredictor;
use gridnav_policies::{EpisodeRecord, RunError, ValueMapConfig};
use gridnav_unet::UnetError;
use gridnav_unet::burn::prelude::Device;
use gridnav_unet::checkpoint::Manifest;
use std::path::Path;

/// Why the NN policy could not be evaluated.
#[derive(Debug, thiserror::Error)]
pub enum NnEvalError {
    /// The checkpoint cannot be loaded.
    #[error(transparent)]
    Model(#[from] UnetError),
    /// An episode failed (the model failed to predict).
    #[error(transparent)]
    Run(#[from] RunError),
}

/// The NN policy's runs of one evaluation.
#[derive(Debug)]
pub struct NnRuns {
    /// Per controller, the records in seed order.
    pub records: Vec<Vec<EpisodeRecord>>,
    /// The checkpoint's manifest (what model it was).
    pub manifest: Manifest,
    /// Where the U-Net's time went, by batch size ([`TimedPredictor::report`]).
    pub timing: String,
}

/// The NN policy with the checkpoint in `dir` on `device` under each of `controllers`, on
/// `seeds` of `scenario`: every episode of every controller in one lockstep run.
/// `on_step(live)` is called after each lockstep step with the episodes still running.
pub fn run_nn(
    dir: &Path,
    controllers: &[ValueMapConfig],
    scenario: &Scenario,
    seeds: &[u64],
    device: &Device,
    on_step: impl FnMut(usize),
) -> Result<NnRuns, NnEvalError> {
    let (mut predictor, manifest) = UnetPredictor::load(dir, device)?;
    let mut timed = TimedPredictor::new(&mut predictor);
    let records = run_lockstep_controllers(scenario, seeds, &mut timed, controllers, on_step)?;
    Ok(NnRuns {
        records,
        manifest,
        timing: timed.report(),
    })
}
