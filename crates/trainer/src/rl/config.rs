//! The configuration of a reinforcement-learning run (SPEC 11), read from TOML
//! (`configs/rl.toml`); every field has a default, and [`RlConfig::validate`] refuses what
//! cannot run with one line.

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A reinforcement-learning run: fine-tune a student on episode length.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RlConfig {
    /// The student to start from (a U-Net checkpoint folder whose manifest names its input);
    /// also the starting policy of the KL term.
    pub init: Option<PathBuf>,
    /// Updates in the run.
    pub updates: u64,
    /// The seed of the run's maps and draws.
    pub seed: u64,
    /// Checkpoint every this many updates (and at the end).
    pub checkpoint_every: u64,
    /// Keep the weights at every multiple of this many updates for good
    /// (`RUN/updates/UPDATE/`), to select among by episodes; 0: none.
    pub keep_every: u64,
    /// The episodes each update rolls out.
    pub rollout: RolloutConfig,
    /// The weights of the objective's terms.
    pub objective: ObjectiveConfig,
    /// The optimiser.
    pub optimizer: RlOptimizerConfig,
    /// The deterministic policy's episodes on a fixed set of maps, every so often.
    pub validation: RlValidationConfig,
}

impl Default for RlConfig {
    fn default() -> Self {
        Self {
            init: None,
            updates: 200,
            seed: 1,
            checkpoint_every: 5,
            keep_every: 25,
            rollout: RolloutConfig::default(),
            objective: ObjectiveConfig::default(),
            optimizer: RlOptimizerConfig::default(),
            validation: RlValidationConfig::default(),
        }
    }
}

/// The episodes of one update.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RolloutConfig {
    /// The scenario (a built-in name or a file).
    pub scenario: String,
    /// Fresh maps per update.
    pub maps: usize,
    /// Rollouts of each map (the leave-one-out baseline needs at least 2).
    pub rollouts: usize,
    /// The policy's temperature, in steps of the distance the prediction encodes.
    pub temperature: f32,
    /// Decisions kept per episode for the gradient (a uniform subsample). With
    /// `kept_exploring_per_episode`, of the decisions that drew the most likely move.
    pub kept_per_episode: usize,
    /// Decisions that drew another move than the most likely one ("exploring") kept per
    /// episode besides `kept_per_episode` of the modal ones: a stratified subsample, each
    /// stratum uniform and weighted by its own size, so the few decisions whose gradient is
    /// large are kept whenever they occur. 0: one uniform subsample of all decisions.
    pub kept_exploring_per_episode: usize,
}

impl Default for RolloutConfig {
    fn default() -> Self {
        Self {
            scenario: "detection".into(),
            maps: 8,
            rollouts: 4,
            temperature: 0.5,
            kept_per_episode: 8,
            kept_exploring_per_episode: 0,
        }
    }
}

/// The weights of the objective's terms besides the policy gradient.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObjectiveConfig {
    /// `beta`, the weight of the KL to the starting policy.
    pub kl: f64,
    /// The weight of the entropy bonus.
    pub entropy: f64,
}

impl Default for ObjectiveConfig {
    fn default() -> Self {
        Self {
            kl: 0.1,
            entropy: 0.0,
        }
    }
}

/// Adam's settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RlOptimizerConfig {
    /// The learning rate (constant).
    pub lr: f64,
    /// The global L2 norm the gradient is clipped to; none if absent.
    pub grad_clip: Option<f64>,
    /// Kept decisions per forward and backward pass (the gradient is accumulated over the
    /// update's passes).
    pub batch: usize,
}

impl Default for RlOptimizerConfig {
    fn default() -> Self {
        Self {
            lr: 1e-5,
            grad_clip: Some(1.0),
            batch: 32,
        }
    }
}

/// The fixed maps on which the deterministic policy is measured during the run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RlValidationConfig {
    /// A suite file.
    pub suite: PathBuf,
    /// Its first this many maps.
    pub maps: usize,
    /// Every this many updates (and at the start); 0: never.
    pub every: u64,
}

impl Default for RlValidationConfig {
    fn default() -> Self {
        Self {
            suite: PathBuf::from("datasets/detection-val.json"),
            maps: 50,
            every: 10,
        }
    }
}

/// What the `rl` command asks for: a new run into `out` from `config_file` (or the defaults)
/// with `init`, `updates` and `seed` over it, or the continuation of the run in `resume` (its
/// saved config, `updates` may extend it).
#[derive(Clone, Debug, Default)]
pub struct RlRequest {
    /// A TOML config for a new run.
    pub config_file: Option<PathBuf>,
    /// The folder of a new run.
    pub out: PathBuf,
    /// The folder of a run to continue.
    pub resume: Option<PathBuf>,
    /// The student to start from, over the config's.
    pub init: Option<PathBuf>,
    /// Updates in the run, over the config's.
    pub updates: Option<u64>,
    /// The seed, over the config's (a new run only).
    pub seed: Option<u64>,
}

impl RlRequest {
    /// The config, the folder and how the run opens, validated.
    pub fn prepare(&self) -> Result<(RlConfig, PathBuf, crate::Opening), String> {
        let (mut config, dir, opening) = match &self.resume {
            Some(dir) => {
                if self.config_file.is_some() || self.init.is_some() || self.seed.is_some() {
                    return Err(
                        "--resume continues a run with its own config: give only --updates beside it".into(),
                    );
                }
                let path = dir.join(crate::run_folder::files::RL_CONFIG);
                let text = std::fs::read_to_string(&path).map_err(|e| {
                    format!(
                        "{}: {e} (not a reinforcement-learning run folder)",
                        path.display()
                    )
                })?;
                let config: RlConfig =
                    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
                (config, dir.clone(), crate::Opening::Resume)
            }
            None => {
                let config = match &self.config_file {
                    Some(path) => {
                        let text =
                            std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
                        Self::from_toml_in(&text, path)?
                    }
                    None => RlConfig::default(),
                };
                (config, self.out.clone(), crate::Opening::Fresh)
            }
        };
        if let Some(init) = &self.init {
            config.init = Some(init.clone());
        }
        if let Some(updates) = self.updates {
            config.updates = updates;
        }
        if let Some(seed) = self.seed {
            config.seed = seed;
        }
        config.validate()?;
        Ok((config, dir, opening))
    }

    fn from_toml_in(text: &str, path: &std::path::Path) -> Result<RlConfig, String> {
        RlConfig::from_toml(text).map_err(|e| format!("{}: {e}", path.display()))
    }
}

impl RlConfig {
    /// Whether the file `path` is a reinforcement-learning config rather than a training
    /// one: the repository keeps them beside the training configs as `configs/rl*.toml`.
    pub fn is_config_file(path: &std::path::Path) -> bool {
        path.file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with("rl"))
    }

    /// Reads a TOML config.
    pub fn from_toml(text: &str) -> Result<Self, String> {
        toml::from_str(text).map_err(|e: toml::de::Error| e.message().to_owned())
    }

    /// Refuses settings that cannot run, with one line.
    pub fn validate(&self) -> Result<(), String> {
        let r = &self.rollout;
        if self.init.is_none() {
            return Err("`init` is missing: reinforcement learning fine-tunes a trained student (e.g. --init checkpoints/unet)".into());
        }
        if self.updates == 0 {
            return Err("`updates` is 0: nothing to do".into());
        }
        if self.checkpoint_every == 0 {
            return Err("`checkpoint_every` is 0: give the updates between checkpoints".into());
        }
        if r.maps == 0 {
            return Err("`rollout.maps` is 0: an update needs at least one map".into());
        }
        if r.rollouts < 2 {
            return Err(format!(
                "`rollout.rollouts` is {}: the leave-one-out baseline needs at least 2 rollouts of each map",
                r.rollouts
            ));
        }
        if !(r.temperature.is_finite() && r.temperature >= 0.01) {
            return Err(format!(
                "`rollout.temperature` is {}: give a finite temperature of at least 0.01 (steps of encoded distance)",
                r.temperature
            ));
        }
        if r.kept_per_episode == 0 {
            return Err("`rollout.kept_per_episode` is 0: the gradient needs decisions".into());
        }
        let o = &self.objective;
        if !(o.kl.is_finite() && o.kl >= 0.0 && o.entropy.is_finite() && o.entropy >= 0.0) {
            return Err(format!(
                "`objective.kl` ({}) and `objective.entropy` ({}) must be finite and not negative",
                o.kl, o.entropy
            ));
        }
        let p = &self.optimizer;
        if !(p.lr.is_finite() && p.lr > 0.0) {
            return Err(format!(
                "`optimizer.lr` is {}: give a positive learning rate",
                p.lr
            ));
        }
        if p.grad_clip.is_some_and(|c| !(c.is_finite() && c > 0.0)) {
            return Err("`optimizer.grad_clip` must be positive".into());
        }
        if p.batch == 0 {
            return Err("`optimizer.batch` is 0".into());
        }
        if self.validation.every > 0 && self.validation.maps == 0 {
            return Err("`validation.maps` is 0 while `validation.every` asks for validation".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refused(text: &str) -> String {
        let config = RlConfig::from_toml(text).expect("parses");
        let e = config.validate().expect_err("refused");
        assert!(!e.contains('\n'), "one line: {e}");
        e
    }

    #[test]
    fn the_defaults_with_a_student_run() {
        RlConfig::from_toml("init = \"checkpoints/unet\"")
            .unwrap()
            .validate()
            .unwrap();
    }

    #[test]
    fn configs_that_cannot_run_are_refused_with_one_line() {
        let with = |extra: &str| format!("init = \"checkpoints/unet\"\n{extra}");
        assert!(refused("").contains("`init` is missing"));
        assert!(refused(&with("updates = 0")).contains("updates"));
        assert!(refused(&with("[rollout]\nrollouts = 1")).contains("at least 2 rollouts"));
        assert!(refused(&with("[rollout]\nmaps = 0")).contains("rollout.maps"));
        assert!(refused(&with("[rollout]\ntemperature = 0.0")).contains("temperature"));
        assert!(refused(&with("[rollout]\nkept_per_episode = 0")).contains("kept_per_episode"));
        assert!(refused(&with("[objective]\nkl = -1.0")).contains("objective.kl"));
        assert!(refused(&with("[optimizer]\nlr = 0.0")).contains("optimizer.lr"));
        assert!(refused(&with("[optimizer]\nbatch = 0")).contains("optimizer.batch"));
        assert!(refused(&with("checkpoint_every = 0")).contains("checkpoint_every"));
        assert!(refused(&with("[validation]\nmaps = 0")).contains("validation.maps"));
    }

    #[test]
    fn unknown_fields_are_refused_by_name() {
        let e = RlConfig::from_toml("[rollout]\ntemprature = 1.0").unwrap_err();
        assert!(e.contains("temprature") && !e.contains('\n'), "{e}");
    }
}
