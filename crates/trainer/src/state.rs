//! Where a run stands (saved in every checkpoint) and how it ended.

use serde::{Deserialize, Serialize};

/// Where a run stands, saved in every checkpoint.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    /// Optimiser steps done.
    pub step: u64,
    /// Samples drawn from the label stream (its position).
    pub samples: u64,
    /// Samples drawn from on-policy rollouts (beside the stream's).
    #[serde(default)]
    pub on_policy_samples: u64,
    /// Last validation loss.
    pub val_loss: Option<f64>,
    /// Last validation loss of the weight average.
    #[serde(default)]
    pub val_loss_average: Option<f64>,
    /// Updates of the weight average so far.
    #[serde(default)]
    pub average_updates: u64,
    /// Training samples behind the `init` checkpoint the run started from (0 for fresh
    /// weights): `samples + init_samples` is what the model has seen in all.
    #[serde(default)]
    pub init_samples: u64,
    /// PyTorch's `num_batches_tracked` of each BatchNorm of the `init` checkpoint (its own
    /// counts plus its steps); this run's steps are added on export. Empty for fresh weights.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub init_batches_tracked: std::collections::BTreeMap<String, i64>,
    /// The SHA-256 of the `init` checkpoint's weights (none for fresh weights).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_weights_sha256: Option<String>,
}

impl TrainState {
    /// Samples behind the current weights: the stream's, the rollouts' and those of the
    /// `init` checkpoint.
    pub fn samples_total(&self) -> u64 {
        self.samples + self.on_policy_samples + self.init_samples
    }
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// The final state.
    pub state: TrainState,
    /// Whether it stopped before `steps`: on request (Ctrl-C) or at `stop_at`.
    pub interrupted: bool,
}
