//! A run folder's files: their names, the checkpoint (written through a new folder that
//! replaces the old one only once complete, and recovered after a crash), the kept weight
//! averages, the portable provenance in their manifests, the run's configuration, and the
//! CSV logs (appended to, cut back to a checkpoint on resume).

use crate::config::TrainConfig;
use crate::error::{TrainError, io_err};
use crate::state::TrainState;
use gridnav_unet::checkpoint::{self, Provenance};
use gridnav_unet::{Unet, UnetConfig};
use serde::Serialize;
use std::io::Write as _;
use std::path::Path;

/// File names inside a run folder.
pub mod files {
    /// The run's configuration.
    pub const CONFIG: &str = "train.json";
    /// Metrics, one line per logged step.
    pub const METRICS: &str = "metrics.csv";
    /// The latest checkpoint (a U-Net checkpoint folder plus optimizer and stream state).
    pub const CHECKPOINT: &str = "checkpoint";
    /// Adam's state inside the checkpoint.
    pub const OPTIMIZER: &str = "optimizer.bpk";
    /// Step and stream position inside the checkpoint.
    pub const STATE: &str = "state.json";
    /// The weight average inside the checkpoint: a U-Net checkpoint folder of its own, the
    /// model to validate, select and ship.
    pub const AVERAGE: &str = "average";
    /// The weights of the latest on-policy rollout inside the checkpoint (a U-Net checkpoint
    /// folder; only with on-policy data), so a resumed run collects the same states again.
    pub const ROLLOUT: &str = "rollout";
    /// On-policy rollouts, one line each (only with on-policy data).
    pub const ROLLOUTS: &str = "rollouts.csv";
    /// The weight averages kept at `keep_averages` steps, one U-Net checkpoint folder each
    /// (`averages/STEP/`), beside the checkpoint.
    pub const AVERAGES: &str = "averages";
    /// A reinforcement-learning run's configuration (`cargo xtask rl`; its checkpoint is
    /// [`CHECKPOINT`]: the weights, [`OPTIMIZER`] and [`STATE`]).
    pub const RL_CONFIG: &str = "rl.json";
    /// A reinforcement-learning run's metrics, one line per update.
    pub const RL_METRICS: &str = "rl_metrics.csv";
    /// The weights a reinforcement-learning run keeps for good every `keep_every` updates
    /// (`updates/UPDATE/`).
    pub const RL_KEPT: &str = "updates";
}

/// What a training command asks for: a new run into `out` (from `config_file`, or the
/// defaults) or the continuation of the run in `resume`, with command-line `overrides`.
#[derive(Clone, Debug, Default)]
pub struct RunRequest {
    /// A TOML training config for a new run.
    pub config_file: Option<std::path::PathBuf>,
    /// The folder of a new run.
    pub out: std::path::PathBuf,
    /// The folder of a run to continue (its saved config; `config_file` and `out` unused).
    pub resume: Option<std::path::PathBuf>,
    /// Settings over the config (a resumed run takes only its length, stop and kept
    /// averages).
    pub overrides: crate::config::Overrides,
    /// Who makes the weights, for the manifests.
    pub made_by: crate::config::MadeBy,
}

/// How a run is opened: in a folder of its own from the start, or continued from the
/// checkpoint saved in its folder (same config, step, stream position, weights and
/// optimiser state).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Opening {
    /// A new run.
    Fresh,
    /// The run saved in the folder, continued.
    Resume,
}

impl Opening {
    /// Whether the run continues a saved one.
    pub fn resumes(self) -> bool {
        self == Opening::Resume
    }
}

/// The run a [`RunRequest`] names: its config (the file's or the saved one, overrides
/// applied, validated), its folder, and whether it resumes. A new run refuses a folder that
/// already holds a checkpoint (continue it with `resume` instead) and an `init` that is not
/// a U-Net checkpoint.
pub fn prepare_run(request: &RunRequest) -> Result<(TrainConfig, std::path::PathBuf, Opening), TrainError> {
    let (config, dir, opening) = match &request.resume {
        Some(dir) => (read_config(dir)?, dir.clone(), Opening::Resume),
        None => {
            let config = match &request.config_file {
                Some(p) => TrainConfig::from_file(p).map_err(TrainError::Config)?,
                None => TrainConfig::default(),
            };
            if request.out.join(files::CHECKPOINT).exists() {
                return Err(TrainError::Request(format!(
                    "{} already holds a run: continue it with --resume {}, or choose another --out",
                    request.out.display(),
                    request.out.display()
                )));
            }
            (config, request.out.clone(), Opening::Fresh)
        }
    };
    if let Some(init) = &request.overrides.init {
        checkpoint::read_manifest(init).map_err(|e| {
            TrainError::Request(format!(
                "--init {} is not a U-Net checkpoint: {e}",
                init.display()
            ))
        })?;
    }
    let mut config = config
        .with_overrides(&request.overrides, opening)
        .map_err(TrainError::Config)?;
    config.made_by = request.made_by.clone();
    Ok((config, dir, opening))
}

/// The U-Net of a run: the SPEC's, with one input channel per layer of its samples; a
/// residual student's corrects its teacher layer.
pub(crate) fn architecture(config: &TrainConfig) -> UnetConfig {
    let input = config.generator.input_spec();
    UnetConfig::new()
        .with_in_channels(input.channels())
        .with_residual(input.teacher_channel())
}

pub(crate) fn write_json(path: &Path, value: &impl Serialize) -> Result<(), TrainError> {
    let text = serde_json::to_string_pretty(value).expect("serialisable");
    gridnav_files::write_atomic(path, text.as_bytes()).map_err(TrainError::from)
}

/// A path as a manifest may record it: a relative one as given, an absolute one by its last
/// `keep` names (`RUN/checkpoint/average`), so no manifest names a machine's folders.
fn portable_path(path: &Path, keep: usize) -> String {
    if path.is_relative() {
        return path.display().to_string();
    }
    let names: Vec<String> = path
        .components()
        .filter_map(|c| match c {
            std::path::Component::Normal(n) => Some(n.to_string_lossy().into_owned()),
            _ => None,
        })
        .collect();
    names[names.len().saturating_sub(keep)..].join("/")
}

/// The provenance of this run's weights at `state` (`what` says which weights): the config,
/// its seeds, steps and samples, the commit and CPU that made them, the validation loss, and
/// the run and `init` folders by name alone (no machine paths).
fn provenance(
    dir: &Path,
    config: &TrainConfig,
    state: &TrainState,
    what: &str,
    val_loss: Option<f64>,
) -> Provenance {
    let mut config_json = serde_json::to_value(config).expect("a config is serialisable");
    if let Some(init) = &config.init {
        config_json["init"] = serde_json::json!(portable_path(init, 3));
    }
    Provenance {
        source: format!("train {}{what}", portable_path(dir, 1)),
        steps: state.step,
        details: serde_json::json!({
            "config": config_json,
            "samples": state.samples,
            "samples_total": state.samples_total(),
            "val_loss": val_loss,
            "init_weights_sha256": state.init_weights_sha256,
            "commit": config.made_by.commit,
            "cpu": config.made_by.cpu,
        }),
        batches_tracked: state.init_batches_tracked.clone(),
    }
}

/// Keeps the weight average at `state.step` for good as the U-Net checkpoint folder
/// `dir/averages/STEP` (written beside it, then renamed into place).
pub(crate) fn keep_average(
    dir: &Path,
    config: &TrainConfig,
    average: &Unet,
    state: &TrainState,
) -> Result<(), TrainError> {
    let folder = dir.join(files::AVERAGES);
    std::fs::create_dir_all(&folder).map_err(|e| io_err(&folder, e))?;
    let target = folder.join(state.step.to_string());
    let fresh = folder.join(format!("{}.new", state.step));
    let _ = std::fs::remove_dir_all(&fresh);
    checkpoint::save(
        average,
        &architecture(config),
        &config.generator.input_spec(),
        provenance(
            dir,
            config,
            state,
            &format!(
                " (weight average, decay {}, kept at step {})",
                config.ema_decay, state.step
            ),
            state.val_loss_average,
        ),
        &fresh,
    )?;
    if target.exists() {
        // A resumed run passing this step again writes the same weights again.
        std::fs::remove_dir_all(&target).map_err(|e| io_err(&target, e))?;
    }
    std::fs::rename(&fresh, &target).map_err(|e| io_err(&fresh, e))
}

/// Writes the checkpoint of `state` into `dir/checkpoint`, through a new folder that replaces
/// the old one only once complete.
pub(crate) fn save_checkpoint(
    dir: &Path,
    config: &TrainConfig,
    model: &Unet,
    average: &Unet,
    rollout: Option<&Unet>,
    optim_bytes: &[u8],
    state: &TrainState,
) -> Result<(), TrainError> {
    let fresh = dir.join(format!("{}.new", files::CHECKPOINT));
    let _ = std::fs::remove_dir_all(&fresh);
    let provenance = |what: &str, val_loss: Option<f64>| provenance(dir, config, state, what, val_loss);
    let input = &config.generator.input_spec();
    checkpoint::save(
        model,
        &architecture(config),
        input,
        provenance("", state.val_loss),
        &fresh,
    )?;
    checkpoint::save(
        average,
        &architecture(config),
        input,
        provenance(
            &format!(" (weight average, decay {})", config.ema_decay),
            state.val_loss_average,
        ),
        &fresh.join(files::AVERAGE),
    )?;
    if let Some(rollout) = rollout {
        checkpoint::save(
            rollout,
            &architecture(config),
            input,
            provenance(
                &format!(
                    " (weights of the on-policy rollout at step {})",
                    config.on_policy.rollout_step(state.step)
                ),
                None,
            ),
            &fresh.join(files::ROLLOUT),
        )?;
    }
    gridnav_files::write_atomic(&fresh.join(files::OPTIMIZER), optim_bytes)?;
    write_json(&fresh.join(files::STATE), state)?;
    swap_in_checkpoint(dir, &fresh)
}

/// Puts the complete checkpoint folder `fresh` in the place of `dir/checkpoint`: the old one
/// is renamed aside first and removed last, so that [`recover_checkpoint`] finds a complete
/// checkpoint wherever a process dies.
pub(crate) fn swap_in_checkpoint(dir: &Path, fresh: &Path) -> Result<(), TrainError> {
    let current = dir.join(files::CHECKPOINT);
    let old = dir.join(format!("{}.old", files::CHECKPOINT));
    let _ = std::fs::remove_dir_all(&old);
    if current.exists() {
        std::fs::rename(&current, &old).map_err(|e| io_err(&current, e))?;
    }
    std::fs::rename(fresh, &current).map_err(|e| io_err(fresh, e))?;
    let _ = std::fs::remove_dir_all(&old);
    Ok(())
}

/// Leaves `dir` with one complete checkpoint after a process died while
/// `save_checkpoint` replaced it: during the writes of `checkpoint.new` (the old
/// `checkpoint` is intact: the partial new one is dropped), or between its two renames (no
/// `checkpoint`: the complete `checkpoint.new` takes its place, else `checkpoint.old`).
pub fn recover_checkpoint(dir: &Path) -> Result<(), TrainError> {
    let current = dir.join(files::CHECKPOINT);
    let fresh = dir.join(format!("{}.new", files::CHECKPOINT));
    let old = dir.join(format!("{}.old", files::CHECKPOINT));
    if !current.exists() {
        // The renames start only once `checkpoint.new` is complete.
        let replacement = if fresh.exists() && old.exists() {
            &fresh
        } else {
            &old
        };
        if replacement.exists() {
            std::fs::rename(replacement, &current).map_err(|e| io_err(replacement, e))?;
        }
    }
    for leftover in [&fresh, &old] {
        if leftover.exists() && current.exists() {
            std::fs::remove_dir_all(leftover).map_err(|e| io_err(leftover, e))?;
        }
    }
    Ok(())
}

/// Drops the lines of a CSV whose first column (a step) fails `keep` (written after the
/// checkpoint a resumed run starts from, by a process that then died), so the resumed run
/// writes each step once.
pub(crate) fn truncate_csv(path: &Path, keep: impl Fn(u64) -> bool) -> Result<(), TrainError> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(()); // no metrics yet: nothing to drop
    };
    let mut kept = String::with_capacity(text.len());
    for (k, line) in text.lines().enumerate() {
        let row_step = line.split(',').next().and_then(|f| f.parse::<u64>().ok());
        if k == 0 || row_step.is_some_and(&keep) {
            kept.push_str(line);
            kept.push('\n');
        }
    }
    if kept.len() != text.len() {
        gridnav_files::write_atomic(path, kept.as_bytes())?;
    }
    Ok(())
}

/// Opens a run's CSV file for appending, writing `header` first into a new or empty one.
pub(crate) fn open_csv(path: &Path, header: &str) -> Result<std::fs::File, TrainError> {
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| io_err(path, e))?;
    if file.metadata().map(|m| m.len() == 0).unwrap_or(true) {
        writeln!(file, "{header}").map_err(|e| io_err(path, e))?;
    }
    Ok(file)
}

/// The samples behind a checkpoint, as its manifest records them (`samples_total` of a
/// checkpoint written by [`crate::train()`]; 0 for imported or fresh weights).
pub fn checkpoint_samples(manifest: &checkpoint::Manifest) -> u64 {
    manifest.provenance.details["samples_total"].as_u64().unwrap_or(0)
}

/// Reads a run's configuration.
pub fn read_config(dir: &Path) -> Result<TrainConfig, TrainError> {
    let path = dir.join(files::CONFIG);
    let text = std::fs::read_to_string(&path).map_err(|e| io_err(&path, e))?;
    serde_json::from_str(&text).map_err(|e| {
        let hint = if e.to_string().contains("path_scale") || e.to_string().contains("target_scale") {
            " (written by an older gridnav: `generator.path_scale` and `target_scale` are now \
             `generator.input_scaling.path` and `.targets`)"
        } else {
            ""
        };
        io_err(&path, format!("not a training config: {e}{hint}"))
    })
}

impl crate::state::Outcome {
    /// What `train` prints at the end of a run in the folder `dir` kept at `keep_averages`:
    /// how it ended, its samples and validation losses, and where its checkpoints are.
    pub fn report(&self, dir: &Path, keep_averages: &[u64]) -> String {
        let s = &self.state;
        let loss = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.4}"));
        let mut out = format!(
            "{} at step {} ({} samples{}), validation loss {} (weight average {}); checkpoint in {}, \
             the weight average in {}",
            if self.interrupted { "stopped" } else { "finished" },
            s.step,
            s.samples + s.on_policy_samples,
            if s.on_policy_samples > 0 {
                format!(", {} of them on-policy", s.on_policy_samples)
            } else {
                String::new()
            },
            loss(s.val_loss),
            loss(s.val_loss_average),
            dir.join(files::CHECKPOINT).display(),
            dir.join(files::CHECKPOINT).join(files::AVERAGE).display()
        );
        if !keep_averages.is_empty() {
            out += &format!(
                "\nweight averages kept at steps {keep_averages:?} in {}",
                dir.join(files::AVERAGES).display()
            );
        }
        out
    }
}
