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
    /// (see [`crate::WeightAverage`]): each step keeps this fraction of the average, so it spans
    /// about `1 / (1 - ema_decay)` steps. 0 makes the average the last weights.
    pub ema_decay: f64,
    /// The loss minimised and reported by validation: SPEC 8's masked RMSE (the default) or
    /// the masked RMSE of the logarithms (`[loss] kind = "log-rmse"`, `floor = ...`).
    pub loss: crate::TrainLoss,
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

impl MadeBy {
    /// This process: the commit of the git checkout at `source` (`git describe --always
    /// --dirty`, absent without git or a checkout) and this CPU with the compute threads.
    pub fn here(source: &std::path::Path) -> Self {
        let commit = std::process::Command::new("git")
            .arg("-C")
            .arg(source)
            .args(["describe", "--always", "--dirty", "--abbrev=7"])
            .output()
            .ok()
            .filter(|out| out.status.success())
            .and_then(|out| String::from_utf8(out.stdout).ok())
            .map(|text| text.trim().to_owned())
            .filter(|text| !text.is_empty());
        Self {
            commit,
            cpu: Some(format!(
                "{}, {} threads",
                crate::speed::cpu_model(),
                rayon::current_num_threads()
            )),
        }
    }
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
            loss: crate::TrainLoss::Rmse,
            grad_clip: None,
            on_policy: OnPolicyConfig::default(),
            keep_averages: Vec::new(),
            stop_at: None,
            made_by: MadeBy::default(),
        }
    }
}

impl TrainConfig {
    /// What `train` says when it starts the run in `dir` on the device described by `device`
    /// (`opening`: a new run or a saved one continued): the steps, batch, rate, label workers, device,
    /// on-policy settings, and where it stops if `stop_at` is set.
    pub fn describe(&self, dir: &std::path::Path, device: &str, opening: crate::Opening) -> String {
        let mut out = format!(
            "training into {} ({} steps of {} samples, lr {}, {} label workers, on {device}{}){}",
            dir.display(),
            self.steps,
            self.batch,
            self.lr,
            self.generator.workers,
            if self.on_policy.enabled() {
                format!(
                    ", on-policy fraction {} from {} episodes every {} steps",
                    self.on_policy.fraction, self.on_policy.episodes, self.on_policy.every
                )
            } else {
                String::new()
            },
            if opening.resumes() { ", resumed" } else { "" }
        );
        if let Some(at) = self.stop_at {
            out += &format!(
                "\nstopping at step {at} of {} (the schedule stays that of all {} steps)",
                self.steps, self.steps
            );
        }
        out
    }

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
        self.loss.validate()?;
        if let Some(c) = self.grad_clip
            && !(c.is_finite() && c > 0.0)
        {
            return Err(format!("`grad_clip` = {c} must be a positive number"));
        }
        // The generator's own checks, the one place they are written.
        self.generator.validate().map_err(|e| match e {
            gridnav_generator::GeneratorError::Invalid { field, reason } => {
                format!("`generator.{field}` {reason}")
            }
            other => other.to_string(),
        })?;
        self.on_policy.validate(self.checkpoint_every)?;
        if self.on_policy.enabled() && self.generator.belief_filter {
            return Err(
                "`on_policy` rolls the NN out with the default controller, which does not filter the mental map: \
                 its states would not be inputs of a `generator.belief_filter` model"
                    .into(),
            );
        }
        if self.on_policy.enabled() && self.generator.skip_settled {
            return Err(
                "`generator.skip_settled` leaves the settled states out of the teacher's stream only: \
                 the on-policy rollouts would still bring them in (`on_policy` off, or skip_settled off)"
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

/// Settings given beside a config (the command line's flags), and which of them a resumed
/// run may change: `steps`, `stop_at` and `keep_averages` only; the rest is the run's
/// configuration, fixed when it started.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Overrides {
    /// Optimiser steps in the run (a resumed run may be extended).
    pub steps: Option<u64>,
    /// Stop at this step with a checkpoint (for this invocation only; `None` clears it).
    pub stop_at: Option<u64>,
    /// Steps whose weight average is kept.
    pub keep_averages: Option<Vec<u64>>,
    /// Samples per step (a new run only).
    pub batch: Option<usize>,
    /// Peak learning rate (a new run only).
    pub lr: Option<f64>,
    /// Label worker threads (a new run only).
    pub workers: Option<usize>,
    /// The on-policy fraction of every batch (a new run only).
    pub on_policy: Option<f64>,
    /// Seed of the label stream and of the initial weights (a new run only).
    pub seed: Option<u64>,
    /// The checkpoint a new run starts from.
    pub init: Option<PathBuf>,
}

impl Overrides {
    /// The names of the settings given that a resumed run may not change.
    fn frozen_given(&self) -> Vec<&'static str> {
        [
            ("batch", self.batch.is_some()),
            ("lr", self.lr.is_some()),
            ("workers", self.workers.is_some()),
            ("on-policy", self.on_policy.is_some()),
            ("seed", self.seed.is_some()),
            ("init", self.init.is_some()),
        ]
        .into_iter()
        .filter_map(|(name, given)| given.then_some(name))
        .collect()
    }
}

impl TrainConfig {
    /// Reads a TOML config file (missing fields take their defaults); errors name the file.
    pub fn from_file(path: &std::path::Path) -> Result<Self, String> {
        let text =
            std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        Self::from_toml(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// This config with `overrides` applied, for a new run or ([`crate::Opening::Resume`]) the run saved with
    /// it: a resumed run takes only `steps`, `stop_at` and `keep_averages` and refuses the
    /// others, naming them. The result is validated.
    pub fn with_overrides(mut self, overrides: &Overrides, opening: crate::Opening) -> Result<Self, String> {
        if opening.resumes() {
            let frozen = overrides.frozen_given();
            if !frozen.is_empty() {
                return Err(format!(
                    "--resume continues the saved configuration; only --steps, --stop-at and \
                     --keep-averages may change (not --{})",
                    frozen.join(", --")
                ));
            }
        }
        if let Some(s) = overrides.steps {
            self.steps = s;
        }
        if let Some(k) = &overrides.keep_averages {
            self.keep_averages.clone_from(k);
        }
        self.stop_at = overrides.stop_at;
        if let Some(b) = overrides.batch {
            self.batch = b;
        }
        if let Some(lr) = overrides.lr {
            self.lr = lr;
        }
        if let Some(w) = overrides.workers {
            self.generator.workers = w;
        }
        if let Some(f) = overrides.on_policy {
            self.on_policy.fraction = f;
        }
        if let Some(s) = overrides.seed {
            self.generator.seed = s;
            self.init_seed = s;
        }
        if let Some(init) = &overrides.init {
            self.init = Some(init.clone());
        }
        self.validate()?;
        Ok(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every training config the repository ships (`configs/*.toml`) parses and is valid;
    /// the log-loss one sets its loss.
    #[test]
    fn the_shipped_configs_parse() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
        let mut seen = 0;
        for entry in std::fs::read_dir(&dir).expect("configs/") {
            let path = entry.expect("an entry").path();
            if crate::RlConfig::is_config_file(&path) {
                // The reinforcement-learning runs' configs (`cargo xtask rl`).
                let text = std::fs::read_to_string(&path).expect("readable");
                let rl = crate::RlConfig::from_toml(&text).unwrap_or_else(|e| panic!("rl.toml: {e}"));
                rl.validate().unwrap_or_else(|e| panic!("rl.toml: {e}"));
                continue;
            }
            if path.extension().is_some_and(|e| e == "toml") {
                let config = TrainConfig::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
                config
                    .validate()
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                if path.ends_with("log-loss.toml") {
                    assert!(matches!(config.loss, crate::TrainLoss::LogRmse { .. }));
                }
                seen += 1;
            }
        }
        assert!(seen >= 7, "only {seen} configs found");
    }

    /// On-policy rollouts bring in the settled states that `skip_settled` leaves out of the
    /// teacher's stream: the two together are refused by name.
    #[test]
    fn on_policy_labels_with_skip_settled_are_refused() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/residual-gated.toml");
        let mut config = TrainConfig::from_file(&path).unwrap();
        assert!(config.generator.skip_settled);
        config.validate().unwrap();
        config.on_policy.fraction = 0.25;
        let e = config.validate().unwrap_err();
        assert!(
            e.contains("skip_settled") && e.contains("on_policy") && !e.contains('\n'),
            "{e}"
        );
    }

    #[test]
    fn a_new_run_takes_every_override() {
        let o = Overrides {
            steps: Some(10),
            batch: Some(4),
            lr: Some(1e-4),
            workers: Some(3),
            seed: Some(7),
            keep_averages: Some(vec![5]),
            stop_at: Some(5),
            ..Overrides::default()
        };
        let c = TrainConfig::default()
            .with_overrides(&o, crate::Opening::Fresh)
            .unwrap();
        assert_eq!((c.steps, c.batch, c.lr, c.generator.workers), (10, 4, 1e-4, 3));
        assert_eq!((c.generator.seed, c.init_seed, c.stop_at), (7, 7, Some(5)));
        assert_eq!(c.keep_averages, [5]);
    }

    /// A resumed run may be extended, stopped elsewhere and keep other averages; anything
    /// else would make it another run, and is refused by name.
    #[test]
    fn a_resumed_run_changes_only_its_length_stop_and_kept_averages() {
        let saved = TrainConfig {
            stop_at: Some(3),
            ..TrainConfig::default()
        };
        let longer = Overrides {
            steps: Some(5000),
            ..Overrides::default()
        };
        let c = saved
            .clone()
            .with_overrides(&longer, crate::Opening::Resume)
            .unwrap();
        assert_eq!((c.steps, c.stop_at, c.batch), (5000, None, saved.batch));
        let other = Overrides {
            lr: Some(0.1),
            seed: Some(1),
            ..Overrides::default()
        };
        let e = saved
            .clone()
            .with_overrides(&other, crate::Opening::Resume)
            .unwrap_err();
        assert!(e.contains("--lr, --seed"), "{e}");
        let bad = Overrides {
            stop_at: Some(10_000),
            ..Overrides::default()
        };
        assert!(
            saved
                .with_overrides(&bad, crate::Opening::Resume)
                .unwrap_err()
                .contains("stop at step")
        );
    }
}
