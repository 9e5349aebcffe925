//! The training configuration: every knob with a default a new user can run as is.

use crate::on_policy::OnPolicyConfig;
use gridnav_generator::GeneratorConfig;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// How the learning rate changes over the run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum LrSchedule {
    /// The same rate throughout.
    Constant,
    /// Linear warm-up over `warmup` steps, then cosine decay to `final_fraction` of the rate.
    Cosine {
        /// Warm-up steps.
        warmup: u64,
        /// Rate at the end, as a fraction of the peak.
        final_fraction: f64,
    },
}

impl LrSchedule {
    /// The rate at `step` (0-based) of `total`, for a peak rate `lr`.
    pub fn rate(&self, lr: f64, step: u64, total: u64) -> f64 {
        match *self {
            LrSchedule::Constant => lr,
            LrSchedule::Cosine {
                warmup,
                final_fraction,
            } => {
                if step < warmup {
                    lr * (step + 1) as f64 / warmup as f64
                } else {
                    let span = total.saturating_sub(warmup).max(1) as f64;
                    let t = ((step - warmup) as f64 / span).min(1.0);
                    let cos = 0.5 * (1.0 + (std::f64::consts::PI * t).cos());
                    lr * (final_fraction + (1.0 - final_fraction) * cos)
                }
            }
        }
    }
}

/// A training run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Optimiser steps in the whole run.
    pub steps: u64,
    /// Samples per step.
    pub batch: usize,
    /// Peak learning rate of Adam.
    pub lr: f64,
    /// Learning-rate schedule.
    pub schedule: LrSchedule,
    /// Steps between metric lines.
    pub log_every: u64,
    /// Steps between validation losses.
    pub validate_every: u64,
    /// Steps between checkpoints (one is always written at the end).
    pub checkpoint_every: u64,
    /// Validation samples, drawn deterministically from `validation_seeds`, an equal share
    /// from each episode.
    pub validation_samples: usize,
    /// Validation: within an episode, take one sample every this many steps of the teacher.
    pub validation_stride: usize,
    /// Episode seeds of the validation samples (default: the detection-val suite's).
    pub validation_seeds: Vec<u64>,
    /// The label stream.
    pub generator: GeneratorConfig,
    /// Seed of the model's initial weights (unused with `init`).
    pub init_seed: u64,
    /// Start from this U-Net checkpoint's weights instead of fresh ones (a fresh optimizer
    /// and this run's own schedule): how a run goes on from a shipped model when the run
    /// folder that made it is gone.
    pub init: Option<PathBuf>,
    /// Decay of the exponential moving average of the weights kept beside the trained ones
    /// (see [`crate::average`]): each step keeps this fraction of the average, so it spans
    /// about `1 / (1 - ema_decay)` steps. 0 makes the average the last weights.
    pub ema_decay: f64,
    /// Largest global L2 norm of a step's gradient: a larger one is scaled down to it before
    /// the Adam update (PyTorch's `clip_grad_norm_`). No clipping when absent.
    pub grad_clip: Option<f64>,
    /// On-policy (DAgger-style) data mixed into every batch: the NN policy's own states,
    /// labelled by the teacher (off by default).
    pub on_policy: OnPolicyConfig,
    /// Steps at which the weight average is also kept for good, each as a U-Net checkpoint
    /// folder of its own, `RUN/averages/STEP/` (validated at that step), so a model chosen
    /// later among several points of one run can be rebuilt by the run alone.
    pub keep_averages: Vec<u64>,
    /// Stop at this step with a checkpoint, keeping the learning-rate schedule of `steps`
    /// (a resume goes on as if never stopped). Run control, not part of the run: never saved.
    #[serde(skip)]
    pub stop_at: Option<u64>,
    /// Where and by what the run is made (commit, CPU), recorded in the manifests of its
    /// checkpoints. Run control, not part of the run: never saved in `train.json`.
    #[serde(skip)]
    pub made_by: MadeBy,
}

/// What made a run's weights, for the manifests' provenance: nothing machine-specific
/// beyond the CPU's name (no paths).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MadeBy {
    /// The source's commit (`git describe`), when known.
    pub commit: Option<String>,
    /// The CPU's model name and the threads used, when known.
    pub cpu: Option<String>,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            steps: 2000,
            batch: 32,
            lr: 1e-3,
            schedule: LrSchedule::Cosine {
                warmup: 50,
                final_fraction: 0.05,
            },
            log_every: 10,
            validate_every: 100,
            checkpoint_every: 50,
            validation_samples: 200,
            validation_stride: 15,
            validation_seeds: (9000..9100).collect(),
            generator: GeneratorConfig::default(),
            init_seed: 0,
            init: None,
            ema_decay: 0.999,
            grad_clip: None,
            on_policy: OnPolicyConfig::default(),
            keep_averages: Vec::new(),
            stop_at: None,
            made_by: MadeBy::default(),
        }
    }
}

impl TrainConfig {
    /// Checks every value; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("steps", self.steps),
            ("log_every", self.log_every),
            ("validate_every", self.validate_every),
            ("checkpoint_every", self.checkpoint_every),
            ("batch", self.batch as u64),
            ("validation_samples", self.validation_samples as u64),
            ("validation_stride", self.validation_stride as u64),
        ];
        for (field, v) in positive {
            if v == 0 {
                return Err(format!("`{field}` must be at least 1"));
            }
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return Err(format!("`lr` = {} must be a positive number", self.lr));
        }
        if let LrSchedule::Cosine { final_fraction, .. } = self.schedule
            && !(0.0..=1.0).contains(&final_fraction)
        {
            return Err(format!(
                "`schedule.final_fraction` = {final_fraction} must be in [0, 1]"
            ));
        }
        if !(0.0..1.0).contains(&self.ema_decay) {
            return Err(format!("`ema_decay` = {} must be in [0, 1)", self.ema_decay));
        }
        if let Some(c) = self.grad_clip
            && !(c.is_finite() && c > 0.0)
        {
            return Err(format!("`grad_clip` = {c} must be a positive number"));
        }
        for (field, v) in [
            ("generator.workers", self.generator.workers),
            ("generator.queue", self.generator.queue),
            ("generator.shuffle_buffer", self.generator.shuffle_buffer),
            ("generator.max_episode_steps", self.generator.max_episode_steps),
        ] {
            if v == 0 {
                return Err(format!("`{field}` must be at least 1"));
            }
        }
        self.on_policy.validate(self.checkpoint_every)?;
        if self.on_policy.enabled() && self.generator.belief.is_some() {
            return Err(
                "`on_policy` relabels the NN's states with weighted theta = 1; with `generator.belief` \
                 set it would mix two teachers: use one or the other"
                    .into(),
            );
        }
        if self.validation_seeds.is_empty() {
            return Err("`validation_seeds` must not be empty".into());
        }
        if let Some(&k) = self.keep_averages.iter().find(|&&k| k == 0 || k > self.steps) {
            return Err(format!(
                "`keep_averages` holds step {k}: each must be in 1..={} (`steps`)",
                self.steps
            ));
        }
        if let Some(s) = self.stop_at
            && (s == 0 || s > self.steps)
        {
            return Err(format!(
                "stop at step {s}: it must be in 1..={} (`steps`)",
                self.steps
            ));
        }
        Ok(())
    }

    /// Parses a TOML file's text (missing fields take their defaults).
    pub fn from_toml(text: &str) -> Result<Self, String> {
        let c: Self = toml::from_str(text).map_err(|e| e.message().to_owned())?;
        c.validate()?;
        Ok(c)
    }
}
