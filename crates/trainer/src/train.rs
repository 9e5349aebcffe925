//! The training loop.
//!
//! A custom loop rather than burn-train's `SupervisedTraining`/`Learner`: the data is an
//! endless, deterministic stream whose position must be saved and restored exactly for
//! bit-identical resumes, and the Learner's epoch/dataloader model (a dataset of known
//! length, its own checkpointing of model and optimizer but not of an external stream's
//! position) would have to be worked around at every one of those points. The loop is short:
//! batch, forward, masked RMSE, backward, Adam, and every so often metrics, validation and an
//! atomic checkpoint.

use crate::average::WeightAverage;
use crate::batch::Batch;
use crate::config::TrainConfig;
use crate::on_policy::{OnPolicyBuffer, ROLLOUTS_HEADER, Rollout};
use crate::parallel::{TrainOptimizer, forward_backward};
use gridnav_generator::{Generator, GeneratorError, LabelSource, Sample};
use gridnav_unet::burn::module::{ModuleVisitor, Param};
use gridnav_unet::burn::prelude::*;
use gridnav_unet::burn::tensor::Bytes;
use gridnav_unet::checkpoint::{self, Provenance};
use gridnav_unet::{BackendKind, Unet, UnetConfig, UnetError, masked_rmse};
use serde::{Deserialize, Serialize};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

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
}

/// Errors of a training run.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The configuration is invalid.
    #[error("invalid training config: {0}")]
    Config(String),
    /// The label stream failed.
    #[error(transparent)]
    Generator(#[from] GeneratorError),
    /// Reading or writing the model failed.
    #[error(transparent)]
    Model(#[from] UnetError),
    /// A file of the run could not be read or written.
    #[error("{path}: {reason}")]
    Io {
        /// The file.
        path: String,
        /// What happened.
        reason: String,
    },
    /// An on-policy rollout of the NN policy failed.
    #[error("on-policy rollout: {0}")]
    Rollout(#[from] gridnav_policies::RunError),
    /// The loss became NaN or infinite.
    #[error("the training loss is {loss} at step {step}; stopped, keeping the last checkpoint (step {kept})")]
    NonFinite {
        /// The step.
        step: u64,
        /// The value.
        loss: f64,
        /// The step of the checkpoint kept.
        kept: u64,
    },
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> TrainError {
    TrainError::Io {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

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

/// A metrics line.
#[derive(Clone, Debug, PartialEq)]
pub struct Progress {
    /// Steps done.
    pub step: u64,
    /// Steps in the run.
    pub total: u64,
    /// Masked RMSE of the last batch.
    pub train_loss: f64,
    /// Validation loss, when computed at this step.
    pub val_loss: Option<f64>,
    /// Validation loss of the weight average, when computed at this step.
    pub val_loss_average: Option<f64>,
    /// Training samples per second since the last line.
    pub samples_per_second: f64,
    /// Fraction of the time since the last line spent waiting for data.
    pub data_wait_fraction: f64,
    /// Learning rate of the step.
    pub lr: f64,
    /// Global L2 norm of the step's gradient, before clipping.
    pub grad_norm: f64,
    /// The on-policy rollout made since the last line, if any.
    pub rollout: Option<Rollout>,
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// The final state.
    pub state: TrainState,
    /// Whether it stopped before `steps`: on request (Ctrl-C) or at `stop_at`.
    pub interrupted: bool,
}

/// A deterministic validation set of up to `validation_samples` samples spread over the
/// validation episodes: from each seed once, the teacher's steps `stride, 2 stride, ...` (as
/// many as that seed's share, fewer if its episode is shorter), so early and late moments of
/// many maps are represented.
pub fn validation_set(config: &TrainConfig) -> Result<Vec<Sample>, TrainError> {
    let seeds = &config.validation_seeds;
    let share = config.validation_samples.div_ceil(seeds.len()).max(1);
    let mut out = Vec::with_capacity(config.validation_samples);
    for &seed in seeds {
        if out.len() >= config.validation_samples {
            break;
        }
        let mut source = LabelSource::on_seeds(&config.generator, vec![seed])?;
        let mut taken = 0;
        let mut step = 0usize;
        // `episodes()` is 1 while the first episode runs; it grows when the episode ends.
        while taken < share && out.len() < config.validation_samples && source.episodes() == 1 {
            let s = source.next_sample()?;
            step += 1;
            if step.is_multiple_of(config.validation_stride) {
                out.push(s);
                taken += 1;
            }
        }
    }
    Ok(out)
}

/// Mean masked RMSE of `model` in eval mode (BatchNorm on its running statistics), on the
/// plain `device`, over `samples` in batches of `batch`. `model` may be the one in training,
/// on an autodiff device: it is left as it was (its running statistics included).
pub fn validation_loss(
    model: &Unet,
    samples: &[Sample],
    batch: usize,
    rows: usize,
    cols: usize,
    device: &Device,
) -> f64 {
    let device = device.clone();
    // `valid()`, not `to_device` alone: moving an autodiff model to the plain device keeps its
    // parameters autodiff tensors, so BatchNorm would run in training mode (normalising by
    // each validation batch's own statistics) and fold those batches into the model's running
    // statistics. `valid()` gives plain tensors and turns training mode off.
    let model = model.valid().to_device(&device);
    let mut total = 0.0;
    let mut count = 0;
    for chunk in samples.chunks(batch.max(1)) {
        let b = Batch::from_samples(chunk, rows, cols, &device);
        let loss = masked_rmse(model.forward(b.input), b.target, b.mask);
        let v = loss
            .into_data()
            .try_to_vec::<f32>()
            .map_or(f64::NAN, |v| v[0] as f64);
        total += v * chunk.len() as f64;
        count += chunk.len();
    }
    total / count.max(1) as f64
}

fn write_json(path: &Path, value: &impl Serialize) -> Result<(), TrainError> {
    let text = serde_json::to_string_pretty(value).expect("serialisable");
    checkpoint::write_atomic(path, text.as_bytes()).map_err(TrainError::from)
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
fn keep_average(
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
        &UnetConfig::new(),
        &config.generator.input_scaling,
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
fn save_checkpoint(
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
    let scaling = &config.generator.input_scaling;
    checkpoint::save(
        model,
        &UnetConfig::new(),
        scaling,
        provenance("", state.val_loss),
        &fresh,
    )?;
    checkpoint::save(
        average,
        &UnetConfig::new(),
        scaling,
        provenance(
            &format!(" (weight average, decay {})", config.ema_decay),
            state.val_loss_average,
        ),
        &fresh.join(files::AVERAGE),
    )?;
    if let Some(rollout) = rollout {
        checkpoint::save(
            rollout,
            &UnetConfig::new(),
            scaling,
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
    checkpoint::write_atomic(&fresh.join(files::OPTIMIZER), optim_bytes)?;
    write_json(&fresh.join(files::STATE), state)?;
    let current = dir.join(files::CHECKPOINT);
    let old = dir.join(format!("{}.old", files::CHECKPOINT));
    let _ = std::fs::remove_dir_all(&old);
    if current.exists() {
        std::fs::rename(&current, &old).map_err(|e| io_err(&current, e))?;
    }
    std::fs::rename(&fresh, &current).map_err(|e| io_err(&fresh, e))?;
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

/// burn draws initial weights from the device's RNG, which is shared by the whole process:
/// seeding it and building the model must not interleave with another thread doing the same.
pub(crate) static INIT_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// A fresh model on `device` whose initial weights depend only on `seed` (within this
/// process, as long as nothing else draws from the device RNG at the same time; see
/// `INIT_LOCK`). The weights are always drawn on the CPU (burn-flex's RNG) and then moved,
/// so a seed gives the same model on every backend: each backend's RNG draws other numbers.
pub fn seeded_init(device: &Device, seed: u64) -> Unet {
    let cpu = if device.is_autodiff() {
        Device::flex().autodiff()
    } else {
        Device::flex()
    };
    let model = {
        let _guard = INIT_LOCK
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        cpu.seed(seed);
        let model = UnetConfig::new().init(&cpu);
        // burn initialises parameters lazily, at their first use, from the RNG of the device
        // they are on by then: draw them all now, here, while the seeded RNG is ours.
        model.visit(&mut Materialize);
        model
    };
    if *device == cpu {
        model
    } else if device.is_autodiff() {
        // `fork`, not `to_device`: a move on an autodiff device would be a differentiable
        // operation, leaving the parameters as non-leaf nodes that gather no gradients.
        model.fork(device)
    } else {
        model.to_device(device)
    }
}

/// Reads every float parameter once, which makes burn draw the lazily initialised ones.
struct Materialize;

impl ModuleVisitor for Materialize {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let _ = param.val();
    }
}

/// Drops the lines of a CSV whose first column (a step) fails `keep` (written after the
/// checkpoint a resumed run starts from, by a process that then died), so the resumed run
/// writes each step once.
fn truncate_csv(path: &Path, keep: impl Fn(u64) -> bool) -> Result<(), TrainError> {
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
        checkpoint::write_atomic(path, kept.as_bytes())?;
    }
    Ok(())
}

/// The on-policy rollout of `policy` at `step`, logged as a line of `rollouts.csv` (`file`,
/// at `path`).
fn roll_out(
    config: &TrainConfig,
    policy: &Unet,
    step: u64,
    plain: &Device,
    file: &mut std::fs::File,
    path: &Path,
) -> Result<(OnPolicyBuffer, Rollout), TrainError> {
    let (buffer, rollout) =
        OnPolicyBuffer::collect(&config.on_policy, &config.generator, policy, step, plain)?;
    writeln!(file, "{}", rollout.csv_line()).map_err(|e| io_err(path, e))?;
    file.flush().map_err(|e| io_err(path, e))?;
    Ok((buffer, rollout))
}

/// Opens a run's CSV file for appending, writing `header` first into a new or empty one.
fn open_csv(path: &Path, header: &str) -> Result<std::fs::File, TrainError> {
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
/// checkpoint written by [`train`]; 0 for imported or fresh weights).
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

/// Trains into the run folder `dir` on `backend`'s default device. With `resume`, continues
/// the run saved there (same configuration, step, stream position, weights and optimizer
/// state). `stop` ends the run early with a checkpoint.
pub fn train(
    config: &TrainConfig,
    dir: &Path,
    resume: bool,
    backend: BackendKind,
    stop: &AtomicBool,
    on_progress: impl FnMut(&Progress),
) -> Result<Outcome, TrainError> {
    let devices = backend.devices(None).map_err(TrainError::Config)?;
    train_on(config, dir, resume, &devices, stop, on_progress)
}

/// [`train`] on the given plain devices of one backend: the model, validation and rollouts
/// on the first; every batch split over all of them where there are several
/// ([`crate::parallel`]: data parallel, burn's multi-device gradients). A run may resume on
/// other devices than it started on.
pub fn train_on(
    config: &TrainConfig,
    dir: &Path,
    resume: bool,
    devices: &[Device],
    stop: &AtomicBool,
    mut on_progress: impl FnMut(&Progress),
) -> Result<Outcome, TrainError> {
    config.validate().map_err(TrainError::Config)?;
    let Some(plain) = devices.first().cloned() else {
        return Err(TrainError::Config("no device to train on".into()));
    };
    if devices.len() > config.batch {
        return Err(TrainError::Config(format!(
            "{} devices for a batch of {}: each device needs at least one sample",
            devices.len(),
            config.batch
        )));
    }
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    let device = plain.clone().autodiff();
    let replicas: Vec<Device> = devices.iter().map(|d| d.clone().autodiff()).collect();
    let (rows, cols) = (config.generator.scenario.rows, config.generator.scenario.cols);
    let mut optim = TrainOptimizer::new(&plain);
    let (mut model, mut state, mut average) = if resume {
        recover_checkpoint(dir)?;
        let ck = dir.join(files::CHECKPOINT);
        let (model, _) = checkpoint::load(&ck, &device)?;
        let opt_path = ck.join(files::OPTIMIZER);
        let bytes = std::fs::read(&opt_path).map_err(|e| io_err(&opt_path, e))?;
        optim = optim
            .with_state(Bytes::from_bytes_vec(bytes))
            .map_err(|e| io_err(&opt_path, format!("cannot read the optimizer state: {e}")))?;
        let state_path = ck.join(files::STATE);
        let text = std::fs::read_to_string(&state_path).map_err(|e| io_err(&state_path, e))?;
        let state: TrainState = serde_json::from_str(&text).map_err(|e| io_err(&state_path, e))?;
        let average_dir = ck.join(files::AVERAGE);
        let average = if average_dir.exists() {
            let (average, _) = checkpoint::load(&average_dir, &plain)?;
            WeightAverage::resume(&average, config.ema_decay, state.average_updates)
        } else {
            WeightAverage::resume(&model, config.ema_decay, state.average_updates)
        };
        (model, state, average)
    } else {
        let (model, init_samples, init_batches_tracked, init_weights_sha256) = match &config.init {
            Some(path) => {
                let (model, manifest) = checkpoint::load(path, &device)?;
                let names = gridnav_unet::weights::batch_count_names(&model);
                let counts = manifest
                    .provenance
                    .batches_tracked_after(names.iter().map(String::as_str));
                let samples = checkpoint_samples(&manifest);
                (model, samples, counts, Some(manifest.weights_sha256))
            }
            None => (
                seeded_init(&device, config.init_seed),
                0,
                Default::default(),
                None,
            ),
        };
        let average = WeightAverage::new(&model, config.ema_decay);
        let state = TrainState {
            init_samples,
            init_batches_tracked,
            init_weights_sha256,
            ..TrainState::default()
        };
        (model, state, average)
    };
    if let Some(at) = config.stop_at
        && at <= state.step
    {
        return Err(TrainError::Config(format!(
            "the run is at step {} already: nothing to do before stopping at step {at}",
            state.step
        )));
    }
    write_json(&dir.join(files::CONFIG), config)?;
    let metrics_path: PathBuf = dir.join(files::METRICS);
    if resume {
        truncate_csv(&metrics_path, |s| s <= state.step)?;
    }
    let mut metrics = open_csv(&metrics_path, crate::metrics::HEADER)?;
    let validation = validation_set(config)?;
    let mut generator = Generator::start(&config.generator)?;
    generator.skip(state.samples)?;
    let on_policy = &config.on_policy;
    let per_batch = on_policy.per_batch(config.batch);
    let mut buffer = OnPolicyBuffer::default();
    let mut rollout_policy: Option<Unet> = None;
    let mut pending_rollout: Option<Rollout> = None;
    let rollouts_path = dir.join(files::ROLLOUTS);
    let mut rollouts = None;
    if per_batch > 0 {
        let last = on_policy.rollout_step(state.step);
        if resume {
            // The rollout at `last` is made again (below or at the loop's first step).
            truncate_csv(&rollouts_path, |s| s < last)?;
        }
        let mut file = open_csv(&rollouts_path, ROLLOUTS_HEADER)?;
        if resume && last < state.step {
            // Mid-way between rollouts: the states of the last one, from its saved weights.
            let (policy, _) = checkpoint::load(&dir.join(files::CHECKPOINT).join(files::ROLLOUT), &plain)?;
            let (b, rollout) = roll_out(config, &policy, last, &plain, &mut file, &rollouts_path)?;
            (buffer, rollout_policy, pending_rollout) = (b, Some(policy), Some(rollout));
        }
        rollouts = Some(file);
    }
    let mut kept = state.step;
    let mut window_start = Instant::now();
    let mut window_wait = generator.waited();
    let mut window_samples = 0usize;
    let mut interrupted = false;
    while state.step < config.steps {
        let lr = config.schedule.rate(config.lr, state.step, config.steps);
        if let Some(file) = rollouts.as_mut()
            && state.step.is_multiple_of(on_policy.every)
        {
            let policy = average.model(&plain);
            let (b, rollout) = roll_out(config, &policy, state.step, &plain, file, &rollouts_path)?;
            (buffer, rollout_policy, pending_rollout) = (b, Some(policy), Some(rollout));
        }
        let mut samples: Vec<Sample> = (0..config.batch - per_batch)
            .map(|_| generator.next_sample())
            .collect::<Result<_, _>>()?;
        state.samples += samples.len() as u64;
        let drawn = buffer.draw(config.generator.seed, state.step, per_batch);
        state.on_policy_samples += drawn.len() as u64;
        samples.extend(drawn);
        window_samples += samples.len();
        let step = forward_backward(&model, &samples, rows, cols, &replicas);
        let loss_value = step.loss;
        if !loss_value.is_finite() {
            return Err(TrainError::NonFinite {
                step: state.step,
                loss: loss_value,
                kept,
            });
        }
        let grad_norm;
        (model, grad_norm) = optim.step(lr, model, step, config.grad_clip);
        // burn's BatchNorm keeps its newest running statistics in a per-thread slot and
        // publishes them only at its next training forward pass (or on a sync); whatever
        // reads them in between (the checkpoint, the weight average, eval-mode validation)
        // would get the step before's. `valid()` syncs every running state in place.
        let _ = model.valid();
        average.update(&model);
        state.step += 1;
        state.average_updates = average.updates();
        let keep = config.keep_averages.contains(&state.step);
        let validate = state.step.is_multiple_of(config.validate_every) || state.step == config.steps || keep;
        let stop_now = stop.load(Ordering::Relaxed) || config.stop_at == Some(state.step);
        let save =
            state.step.is_multiple_of(config.checkpoint_every) || state.step == config.steps || stop_now;
        let averaged = (validate || save).then(|| average.model(&plain));
        if validate {
            state.val_loss = Some(validation_loss(
                &model,
                &validation,
                config.batch,
                rows,
                cols,
                &plain,
            ));
            let averaged = averaged.as_ref().expect("built for validation");
            state.val_loss_average = Some(validation_loss(
                averaged,
                &validation,
                config.batch,
                rows,
                cols,
                &plain,
            ));
        }
        if state.step.is_multiple_of(config.log_every) || validate || state.step == config.steps || stop_now {
            let elapsed = window_start.elapsed().as_secs_f64().max(1e-9);
            let waited: Duration = generator.waited() - window_wait;
            let p = Progress {
                step: state.step,
                total: config.steps,
                train_loss: loss_value,
                val_loss: if validate { state.val_loss } else { None },
                val_loss_average: if validate { state.val_loss_average } else { None },
                samples_per_second: window_samples as f64 / elapsed,
                data_wait_fraction: (waited.as_secs_f64() / elapsed).min(1.0),
                lr,
                grad_norm,
                rollout: pending_rollout.take(),
            };
            writeln!(metrics, "{}", crate::metrics::line(&p)).map_err(|e| io_err(&metrics_path, e))?;
            metrics.flush().map_err(|e| io_err(&metrics_path, e))?;
            on_progress(&p);
            window_start = Instant::now();
            window_wait = generator.waited();
            window_samples = 0;
        }
        if keep {
            let averaged = averaged.as_ref().expect("built for validation");
            keep_average(dir, config, averaged, &state)?;
        }
        if save {
            let bytes = optim
                .state_bytes()
                .map_err(|e| io_err(dir, format!("cannot encode the optimizer state: {e}")))?;
            let averaged = averaged.as_ref().expect("built for the checkpoint");
            save_checkpoint(
                dir,
                config,
                &model,
                averaged,
                rollout_policy.as_ref(),
                &bytes,
                &state,
            )?;
            kept = state.step;
        }
        if stop_now {
            interrupted = true;
            break;
        }
    }
    Ok(Outcome { state, interrupted })
}
