//! The NN policy's part of an evaluation: a trained checkpoint driving every episode of one or
//! more controllers in one lockstep run (one U-Net batch per step), timed by batch size. The
//! rest of an evaluation is `gridnav_policies::EvalPlan`, which needs no model.

use crate::predictor::UnetPredictor;
use gridnav_env::Scenario;
use gridnav_policies::TimedPredictor;
use gridnav_policies::run_lockstep_controllers;
use gridnav_policies::{EpisodeRecord, RunError, ValueMapConfig};
use gridnav_unet::UnetError;
use gridnav_unet::burn::prelude::Device;
use gridnav_unet::checkpoint::Manifest;
use std::path::{Path, PathBuf};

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

/// The folder of the shipped model, relative to the project root.
pub const SHIPPED_CHECKPOINT: &str = "checkpoints/unet";

/// The model `nn` evaluates when none is named, under the project root `root`:
/// [`SHIPPED_CHECKPOINT`] if it holds a model (else `None`), and every other model folder in
/// `checkpoints/` (relative paths, sorted), which is never chosen.
pub fn default_checkpoint(root: &Path) -> (Option<PathBuf>, Vec<String>) {
    let shipped = root.join(SHIPPED_CHECKPOINT);
    let mut others: Vec<String> = std::fs::read_dir(root.join("checkpoints"))
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| *p != shipped && p.join("manifest.json").exists())
        .filter_map(|p| p.strip_prefix(root).ok().map(|p| p.display().to_string()))
        .collect();
    others.sort();
    (shipped.join("manifest.json").exists().then_some(shipped), others)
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

/// What `eval` says when `checkpoints/` holds models beside the one chosen (`others`, from
/// [`default_checkpoint`]), so that nobody takes one of them for the model evaluated.
pub fn other_models_note(chosen: Option<&Path>, others: &[String]) -> Option<String> {
    (!others.is_empty()).then(|| {
        format!(
            "note: {} also holds a model; `nn` evaluates {} unless --checkpoint names another",
            others.join(", "),
            if chosen.is_some() {
                SHIPPED_CHECKPOINT
            } else {
                "none"
            }
        )
    })
}

impl NnRuns {
    /// Which model ran under `controllers` (named `nn@CONTROLLER`), from the folder `dir`: its
    /// source and training steps, then the timing by batch size.
    pub fn describe(&self, dir: &Path, controllers: &[ValueMapConfig]) -> String {
        let names: Vec<String> = controllers.iter().map(|c| format!("nn@{c}")).collect();
        format!(
            "{}: {} ({}, {} training steps)\n{}",
            names.join(", "),
            dir.display(),
            self.manifest.provenance.source,
            self.manifest.provenance.steps,
            self.timing
        )
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A second model folder beside the shipped one, whatever the directory order, is never
    /// the one `nn` evaluates; without the shipped one, none is.
    #[test]
    fn the_default_model_is_checkpoints_unet_and_nothing_else() {
        let root = std::env::temp_dir().join(format!("gridnav-default-ck-{}", std::process::id()));
        for name in ["aaa-imported", "unet", "zzz-imported"] {
            let dir = root.join("checkpoints").join(name);
            std::fs::create_dir_all(&dir).unwrap();
            std::fs::write(dir.join("manifest.json"), "{}").unwrap();
        }
        std::fs::create_dir_all(root.join("checkpoints/not-a-model")).unwrap();
        let (chosen, others) = default_checkpoint(&root);
        assert_eq!(chosen, Some(root.join("checkpoints/unet")));
        assert_eq!(others, ["checkpoints/aaa-imported", "checkpoints/zzz-imported"]);
        std::fs::remove_dir_all(root.join("checkpoints/unet")).unwrap();
        let (chosen, others) = default_checkpoint(&root);
        assert_eq!(chosen, None);
        assert_eq!(others.len(), 2);
        std::fs::remove_dir_all(&root).unwrap();
    }
}
